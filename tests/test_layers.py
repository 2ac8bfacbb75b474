"""The layers of DESIGN.md, checked on the imports of every module (ast, not runtime)."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def files(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


PURE = ["model.py", "exosystem.py", "integrators.py", "params.py", "_validation.py"]


@pytest.mark.parametrize("name", PURE)
def test_pure_numerics_import_no_gym_and_no_upper_layer(name):
    mods = imported_modules(ROOT / "pendubot_env" / name)
    bad = {
        m
        for m in mods
        if m.split(".")[0] in {"gymnasium", "controllers", "agents", "torch", "stable_baselines3"}
    }
    bad |= {m for m in mods if m == "pendubot_env.env" or m.startswith("pendubot_env.env.")}
    assert not bad, bad


def test_env_layer_does_not_import_controllers_or_agents():
    for path in files("pendubot_env"):
        mods = imported_modules(path)
        assert not {m for m in mods if m.split(".")[0] in {"controllers", "agents"}}, path


def test_controllers_never_import_gymnasium_or_the_env():
    paths = files("controllers")
    for path in paths:
        mods = imported_modules(path)
        bad = {
            m
            for m in mods
            if m.split(".")[0] in {"gymnasium", "gym", "agents", "stable_baselines3", "torch"}
        }
        bad |= {m for m in mods if m.startswith("pendubot_env.env") or m == "pendubot_env"}
        assert not bad, (path, bad)

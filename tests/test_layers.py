"""The package's layers (``docs/architecture.md``), checked on the imports of every module
(ast) and, for the controllers, at run time."""

import ast
import subprocess
import sys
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


PURE = [
    "model.py",
    "exosystem.py",
    "integrators.py",
    "params.py",
    "validation.py",
    "config.py",
    "reference.py",
    "batch.py",
]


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


def _private_imports(path: Path) -> list[str]:
    """``from X import _name`` with X another module, and imports of another package's
    private module (``pendubot_env._kernels`` outside ``pendubot_env``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = path.relative_to(ROOT).parts[0]
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            bad += [f"{node.module}.{a.name}" for a in node.names if a.name.startswith("_")]
            mods = [node.module]
        elif isinstance(node, ast.Import):
            mods = [a.name for a in node.names]
        else:
            continue
        for mod in mods:
            parts = mod.split(".")
            if parts[0] != package and any(p.startswith("_") for p in parts[1:]):
                bad.append(mod)
    return bad


@pytest.mark.parametrize("package", ["pendubot_env", "controllers", "agents", "benchmarks"])
def test_no_private_name_is_imported_from_another_module(package):
    """A name with a leading underscore is private to its module, and a private module
    (``pendubot_env._kernels``) to its package: the package code never reaches into either
    (the tests may test a private module of the package they test, not import private
    names from it)."""
    found = {str(p.relative_to(ROOT)): _private_imports(p) for p in files(package)}
    assert not {k: v for k, v in found.items() if v}


def test_tests_import_no_private_names():
    found = {}
    for p in files("tests"):
        tree = ast.parse(p.read_text(), filename=str(p))
        names = [
            f"{n.module}.{a.name}"
            for n in ast.walk(tree)
            if isinstance(n, ast.ImportFrom) and n.module
            for a in n.names
            if a.name.startswith("_")
        ]
        if names:
            found[p.name] = names
    assert not found


def test_importing_controllers_does_not_import_gymnasium():
    """The controllers need the model, not the env: at run time no gymnasium, no SB3, no
    torch and no compiled task kernel come with them (a fresh interpreter, checked on
    ``sys.modules``; numba comes with the model's fused multiply-add)."""
    code = (
        "import sys, controllers, controllers.policy, controllers.baselines\n"
        "import pendubot_env.model, pendubot_env.params\n"
        "bad = [m for m in ('gymnasium', 'stable_baselines3', 'torch', 'pendubot_env.env',"
        " 'pendubot_env._kernels.task') if m in sys.modules]\n"
        "print(bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_importing_pendubot_env_registers_the_env_with_gymnasium_before_or_after():
    for order in ("import gymnasium as gym, pendubot_env", "import pendubot_env, gymnasium as gym"):
        code = f"{order}\nprint(gym.spec('PendubotTrack-v0').entry_point)"
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
        assert out.stdout.strip() == "pendubot_env.env:PendubotTrackEnv", order

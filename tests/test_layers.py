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
    ``sys.modules``; numba comes with the model's fused multiply-add). Nor python-control
    (scipy.signal, scipy.stats, pyplot: most of a second), which only computed gains need,
    not the regulators' LQR gain (``lqr_gain``, scipy's Riccati solver)."""
    code = (
        "import sys, controllers, controllers.policy, controllers.baselines\n"
        "import pendubot_env.model, pendubot_env.params\n"
        "controllers.baselines.NonlinearRegulator(alpha=0.3)\n"
        "bad = [m for m in ('gymnasium', 'stable_baselines3', 'torch', 'pendubot_env.env',"
        " 'pendubot_env._kernels.task', 'control') if m in sys.modules]\n"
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


# --- agents/: wings, layers and cycles --------------------------------------------------------

#: agents' wings from the top down: a module may import its own wing and the wings below it
#: (training evaluates on the suite; evaluation never imports training); the top-level modules
#: (run directories, the algorithm registry, the RL Zoo's formats) import no other agents module.
WING_ORDER = ("cli", "rl", "evaluation", "policies", "top")
TOP_MODULES = {"agents.outputs", "agents.algos", "agents.zoo"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def all_imports(path: Path) -> set[str]:
    """Every module an import statement of ``path`` names, at any depth (function-level
    imports included), with ``from PKG import SUBMODULE`` resolved to the submodule."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            subs = {f"{node.module}.{a.name}" for a in node.names}
            subs = {s for s in subs if _is_module(s)}
            # ``from PKG import SUB`` imports SUB; ``from MOD import NAME`` imports MOD
            out |= subs if len(subs) == len(node.names) else subs | {node.module}
    return out


def _is_module(name: str) -> bool:
    path = ROOT / name.replace(".", "/")
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def wing(module: str) -> str:
    parts = module.split(".")
    if module in TOP_MODULES or len(parts) == 1:
        return "top"
    return parts[1]


def test_agents_has_its_four_wings_and_at_most_eight_top_level_modules():
    wings = {p.name for p in (ROOT / "agents").iterdir() if (p / "__init__.py").exists()}
    assert wings == {"cli", "rl", "evaluation", "policies"}
    top = sorted(p.name for p in (ROOT / "agents").glob("*.py"))
    assert len(top) <= 8, top


@pytest.mark.parametrize("path", files("agents"), ids=lambda p: str(p.relative_to(ROOT)))
def test_each_agents_module_imports_only_its_wing_and_the_wings_below(path):
    me = module_name(path)
    if me == "agents":  # the lazy public API names modules as strings, not imports
        return
    mine = WING_ORDER.index(wing(me))
    bad = []
    for mod in all_imports(path):
        if mod.split(".")[0] != "agents" or mod == "agents":
            continue
        theirs = WING_ORDER.index(wing(mod))
        if wing(me) == "top" or theirs < mine:
            bad.append(mod)
    assert not bad, (me, bad)


def _cycles(package_roots: list[str]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), over every import."""
    mods = {module_name(p): p for pkg in package_roots for p in files(pkg)}
    graph = {m: sorted(i for i in all_imports(p) if i in mods and i != m) for m, p in mods.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for m in graph:
        if m not in index:
            visit(m)
    return out


def test_the_cycle_finder_finds_a_cycle(tmp_path, monkeypatch):
    """The check below can fail: two modules that import each other are one cycle."""
    pkg = tmp_path / "cyc"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from cyc.b import x\n")
    (pkg / "b.py").write_text("def f():\n    from cyc.a import y\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert _cycles(["cyc"]) == [["cyc.a", "cyc.b"]]


def test_no_import_cycle_between_modules():
    """No two modules reach each other through imports, function-level imports included."""
    assert _cycles(["pendubot_env", "controllers", "agents", "benchmarks"]) == []


def test_importing_agents_is_cheap():
    """``import agents`` loads no torch, SB3, gymnasium or numba kernels: the public API is
    re-exported lazily, and a name loads its wing on first use."""
    code = (
        "import sys, agents\n"
        "heavy = [m for m in ('torch', 'stable_baselines3', 'gymnasium', 'numba')"
        " if m in sys.modules]\n"
        "assert callable(agents.make_expert) and callable(agents.rollout)\n"
        "missing = [n for n in agents.__all__ if getattr(agents, n, None) is None]\n"
        "print(heavy, sorted(set(agents.__all__) - set(dir(agents))), missing)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[] [] []", out.stdout + out.stderr


def test_benchmarks_provenance_is_a_leaf():
    """``benchmarks.provenance`` (the stamp and the atomic writes every benchmark uses)
    imports no other module of the repository: the benchmarks and the table modules import
    it, it imports none of them."""
    mods = all_imports(ROOT / "benchmarks" / "provenance.py")
    ours = {"benchmarks", "agents", "controllers", "pendubot_env"}
    assert not {m for m in mods if m.split(".")[0] in ours}, mods

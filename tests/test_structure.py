"""Functions a reader can hold: no function body of the package code is over
:data:`MAX_BODY_LINES` lines, its docstring aside (ruff's C90 keeps each function's mccabe
complexity at most 15: ``[tool.ruff.lint.mccabe]`` in ``pyproject.toml``).

A body is measured from its first statement after the docstring to its last line, blank lines
and comments included; the signature, the decorators and the docstring are not counted, so a
long docstring never needs shortening. Methods and nested functions are measured too (a nested
function's lines also count in the function around it).
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: The longest function body allowed, in lines, docstring aside.
MAX_BODY_LINES = 60

#: The packages measured.
PACKAGES = ["pendubot_env", "controllers", "agents", "benchmarks"]


def body_lines(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """The lines of ``fn``'s body without its docstring (0 for a docstring alone)."""
    body = fn.body
    first = body[0]
    if (
        isinstance(first, ast.Expr)
        and isinstance(first.value, ast.Constant)
        and isinstance(first.value.value, str)
    ):
        body = body[1:]
    if not body:
        return 0
    assert fn.end_lineno is not None
    return fn.end_lineno - body[0].lineno + 1


def long_bodies(path: Path, limit: int = MAX_BODY_LINES) -> dict[str, int]:
    """``"path:line name" -> body lines`` of every function of ``path`` whose body is over
    ``limit`` lines."""
    tree = ast.parse(path.read_text(), filename=str(path))
    return {
        f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}:{n.lineno} {n.name}": (
            body_lines(n)
        )
        for n in ast.walk(tree)
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and body_lines(n) > limit
    }


def test_the_measure_counts_a_long_body_and_not_its_docstring(tmp_path):
    """The check below can fail: a 61-line body is too long, a 60-line one with a 100-line
    docstring is not, and a nested function or a method is measured as well."""

    def function(name: str, docstring: int, body: int, indent: str = "") -> str:
        doc = [f'{indent}    """{name}'] + [f"{indent}    more" for _ in range(docstring)]
        lines = [f"{indent}def {name}():", *doc, f'{indent}    """']
        lines += [f"{indent}    x{i} = {i}" for i in range(body - 1)] + [f"{indent}    return 0"]
        return "\n".join(lines) + "\n"

    src = tmp_path / "m.py"
    src.write_text(
        function("short", 100, 60)
        + function("long", 0, 61)
        + "class C:\n"
        + function("method", 5, 61, indent="    ")
        + "def outer():\n"
        + function("inner", 1, 61, indent="    ")
    )
    found = {key.split()[-1]: n for key, n in long_bodies(src).items()}
    assert found == {"long": 61, "method": 61, "inner": 61, "outer": 65}
    tree = ast.parse(src.read_text())
    short = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef))
    assert short.name == "short" and body_lines(short) == 60
    assert body_lines(ast.parse('def f():\n    """only a docstring"""\n').body[0]) == 0


@pytest.mark.parametrize("package", PACKAGES)
def test_no_function_body_is_over_60_lines(package):
    """Split a longer function into named steps; never shorten its docstring to get here."""
    found: dict[str, int] = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        found.update(long_bodies(path))
    assert not found, found

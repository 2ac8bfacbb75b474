"""The notebooks of ``notebooks/`` run without error in their small-budget mode, and are
committed without outputs.

Each notebook is executed top to bottom by nbclient in a fresh ``python3`` kernel (jupyter_client
launches it with the interpreter running the tests), with ``PENDUBOT_NOTEBOOK_QUICK=1`` (the
notebooks' documented small-budget switch, see ``docs/notebooks.md``) and a temporary working
directory. A cell that raises fails the test with the cell's traceback.
"""

from __future__ import annotations

import os
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
#: The shipped notebooks; a missing one is a failure, not a silently shorter test run.
EXPECTED = {"01_environment.ipynb", "02_paper_reproduction.ipynb", "03_rl_vs_expert.ipynb"}
#: Seconds a single cell may take before nbclient gives up (quick mode needs a few seconds;
#: this only guards against a hang on a loaded machine).
CELL_TIMEOUT = 600


def test_the_notebooks_are_there() -> None:
    assert {p.name for p in NOTEBOOKS} >= EXPECTED


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_committed_without_outputs(path: Path) -> None:
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert nb.metadata["kernelspec"]["name"] == "python3"
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, "a notebook without code cells"
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        assert cell.outputs == [], f"cell {i} has outputs: clear them before committing"
        assert cell.execution_count is None, f"cell {i} has an execution count"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_runs_in_quick_mode(path: Path, tmp_path: Path) -> None:
    nb = nbformat.read(path, as_version=4)
    # the switch must be documented where a reader starts: the first cell
    assert "PENDUBOT_NOTEBOOK_QUICK" in nb.cells[0].source
    before = sorted(p.name for p in NOTEBOOK_DIR.iterdir())
    env = dict(os.environ, PENDUBOT_NOTEBOOK_QUICK="1", SDL_VIDEODRIVER="dummy")
    client = NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute(env=env)  # raises CellExecutionError, with the traceback, if a cell fails
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert not [o for c in code for o in c.outputs if o.output_type == "error"]
    # the first code cell prints the mode: the switch reached the kernel
    assert any("quick mode" in o.get("text", "") for o in code[0].outputs)
    # every cell that shows a figure has an image among its outputs (a plotting helper that
    # switches matplotlib to Agg would otherwise make later figures vanish silently)
    for i, cell in enumerate(code):
        if "plt.show()" in cell.source or "display(Image(" in cell.source:
            images = [o for o in cell.outputs if "image/png" in o.get("data", {})]
            assert images, f"code cell {i} shows a figure but has no image output"
    assert sorted(p.name for p in NOTEBOOK_DIR.iterdir()) == before, "wrote into notebooks/"

"""``benchmarks/regenerate_docs.py``: the generated tables of the docs match the code, and
``--check`` fails on a stale one.

Runs the script twice on the cheapest table (the discretisation benchmark, 15 closed loops
of 30 s); CI runs ``--check`` on all of them.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "regenerate_docs.py"
NAME = "expert-discretisation"


def _check(root: Path) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, str(SCRIPT), "--check", "--only", NAME, "--root", str(root)]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)


def test_check_fails_on_a_deliberately_stale_table_and_a_rewrite_gives_the_docs(tmp_path):
    """A copy of docs/expert.md with one wrong row: --check exits 1 naming the table; the
    rewrite restores exactly the committed file (so the committed table matches the code)."""
    (tmp_path / "docs").mkdir()
    doc = tmp_path / "docs" / "expert.md"
    shutil.copy(ROOT / "docs" / "expert.md", doc)
    text = doc.read_text()
    begin = text.index(f"<!-- BEGIN GENERATED {NAME}")
    row = text.index("| 0.01 | super-twisting | implicit |", begin)
    end = text.index("\n", row)
    doc.write_text(text[:row] + "| 0.01 | super-twisting | implicit | 9.999e-09 |" + text[end:])
    stale = _check(tmp_path)
    assert stale.returncode == 1
    assert NAME in stale.stderr
    before = doc.read_text()
    fixed = subprocess.run(
        [sys.executable, str(SCRIPT), "--only", NAME, "--root", str(tmp_path)],
        capture_output=True, text=True, cwd=ROOT, check=True,
    )  # fmt: skip
    assert "rewrote 1 of 1" in fixed.stdout
    assert doc.read_text() == (ROOT / "docs" / "expert.md").read_text() != before


def test_missing_markers_are_a_one_line_error_before_any_work(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "expert.md").write_text("# no markers here\n")
    out = _check(tmp_path)
    assert out.returncode == 2
    assert "expected one pair of markers, found 0" in out.stderr
    assert "Traceback" not in out.stderr

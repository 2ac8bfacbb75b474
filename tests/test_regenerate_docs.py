"""``python -m benchmarks.regenerate_docs``: the generated tables of the docs match the code, and
``--check`` fails on a stale one.

Runs the script twice on the cheapest table (the discretisation benchmark, 15 closed loops
of 30 s); CI runs ``--check`` on all of them.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import regenerate_docs as rd
from benchmarks.tables.common import PROVENANCE, provenance_line

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = [sys.executable, "-m", "benchmarks.regenerate_docs"]
NAME = "expert-discretisation"


def _check(root: Path) -> subprocess.CompletedProcess[str]:
    cmd = [*SCRIPT, "--check", "--only", NAME, "--root", str(root)]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)


@pytest.mark.slow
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
        [*SCRIPT, "--only", NAME, "--root", str(tmp_path)],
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


# ------------------------------------------------------------------------- slow tables
SLOW = "readme-rl"  # rendered from benchmarks/results/rl_comparison_v2 (committed), no measuring


def _slow_root(tmp_path: Path) -> Path:
    """A copy of the README and the results the slow table ``readme-rl`` is rendered from."""
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    res = tmp_path / "benchmarks" / "results" / "rl_comparison_v2"
    res.mkdir(parents=True)
    for name in ("results.json", "provenance.json"):
        shutil.copy(ROOT / "benchmarks" / "results" / "rl_comparison_v2" / name, res / name)
    return tmp_path


def _run(root: Path, *args: str) -> subprocess.CompletedProcess[str]:
    cmd = [*SCRIPT, *args, "--only", SLOW, "--root", str(root)]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)


def test_slow_table_is_checked_against_its_results_without_measuring(tmp_path):
    """The committed block is the rendering of the committed results (--check passes); a
    hand edit of one of its numbers is stale; a rewrite restores it from the results."""
    root = _slow_root(tmp_path)
    assert _run(root, "--check").returncode == 0
    readme = root / "README.md"
    text = readme.read_text()
    row = text.index("| BC + DAgger | ")
    end = text.index("\n", row)
    readme.write_text(text[:row] + "| BC + DAgger | 96k | 0.99 | 1e-3 | 0.99 |" + text[end:])
    stale = _run(root, "--check")
    assert stale.returncode == 1 and SLOW in stale.stderr and "stale" in stale.stderr
    fixed = _run(root)
    assert fixed.returncode == 0
    assert readme.read_text() == (ROOT / "README.md").read_text()


def test_slow_table_needs_a_well_formed_provenance_line(tmp_path):
    """The block's first line must give the date, the commit and the command."""
    root = _slow_root(tmp_path)
    readme = root / "README.md"
    text = readme.read_text()
    begin = text.index(f"<!-- BEGIN GENERATED {SLOW}")
    line = text.index("\n", begin) + 1
    first_end = text.index("\n", line)
    assert text[line:first_end].startswith("*Measured 20")
    bad = text[:line] + "*Measured recently by hand.*" + text[first_end:]
    readme.write_text(bad)
    out = _run(root, "--check")
    assert out.returncode == 1 and "malformed provenance" in out.stderr


def test_provenance_format() -> None:
    prov = {"date": "2026-12-18", "commit": "abc1234+dirty", "command": "python x.py --y",
            "wall_seconds": 12.3, "note": "load 1.2"}  # fmt: skip
    line = provenance_line(prov)
    want = "*Measured 2026-12-18 at commit abc1234+dirty by `python x.py --y`"
    assert line == want + "; load 1.2; 12 s wall.*"
    assert PROVENANCE.match(line)
    assert not PROVENANCE.match(line.replace("2026-12-18", "yesterday"))
    assert not PROVENANCE.match(line.replace("abc1234", "HEAD"))


def test_check_and_slow_are_exclusive(tmp_path):
    out = _run(_slow_root(tmp_path), "--check", "--slow")
    assert out.returncode == 2 and "cannot be combined" in out.stderr


def test_the_begin_marker_names_the_command_that_regenerates_the_block():
    """The generator writes the begin marker: a cheap block names the plain run, a slow one
    the run that re-measures it; an old marker is rewritten."""
    text = "<!-- BEGIN GENERATED readme-rl: python old.py -->\nx\n<!-- END GENERATED readme-rl -->"
    new = rd.replace_block(text, "readme-rl", "| t |")
    cmd = "python -m benchmarks.regenerate_docs --slow --only readme-rl"
    end = "<!-- END GENERATED readme-rl -->"
    assert new == f"<!-- BEGIN GENERATED readme-rl: {cmd} -->\n| t |\n{end}"
    assert rd.marker_command(NAME) == "python -m benchmarks.regenerate_docs"
    # a block rendered from committed results on every run names the plain run too
    assert rd.marker_command("rl-sweep") == "python -m benchmarks.regenerate_docs"


def test_every_table_has_one_file_and_every_file_its_markers():
    """:data:`WHERE` names each table once; its file holds the table's pair of markers."""
    assert set(rd.WHERE) == set(rd.TABLES) | set(rd.SLOW_TABLES) | set(rd.RESULTS_TABLES)
    for name, rel in rd.WHERE.items():
        rd.replace_block((ROOT / rel).read_text(), name, "")  # ValueError if not one pair

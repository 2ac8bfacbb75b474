"""The README's media (``python -m benchmarks.make_media``): committed, small, and stale — for
``--check`` and ``python -m benchmarks.regenerate_docs --check`` — as soon as an input changes,
without drawing a frame."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import make_media as mm

ROOT = Path(__file__).resolve().parents[1]


def test_the_committed_media_are_up_to_date_and_the_gif_is_small():
    from PIL import Image

    assert mm.stale(ROOT) == []
    gif = ROOT / mm.MEDIA_DIR / mm.GIF
    assert gif.stat().st_size < mm.MAX_GIF_BYTES
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.size == (2 * mm.SIZE, mm.SIZE)
        assert im.n_frames == mm.DURATION * mm.FPS + 1
    with Image.open(ROOT / mm.MEDIA_DIR / mm.FIGURE) as im:
        assert im.format == "PNG"
    readme = (ROOT / "README.md").read_text()
    assert readme.splitlines()[2].startswith("![") and f"{mm.MEDIA_DIR}/{mm.GIF})" in readme
    assert f"{mm.MEDIA_DIR}/{mm.FIGURE})" in readme


def _copy(tmp_path: Path) -> Path:
    """The media and their inputs in a fresh root."""
    for rel in [*mm.INPUT_FILES, *(mm.MEDIA_DIR / n for n in (mm.GIF, mm.FIGURE, mm.STAMP))]:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, tmp_path / rel)
    return tmp_path


def _check(root: Path, *, regenerate_docs: bool = False) -> subprocess.CompletedProcess[str]:
    if regenerate_docs:
        cmd = ["-m", "benchmarks.regenerate_docs", "--check", "--only", "media"]
    else:
        cmd = ["-m", "benchmarks.make_media", "--check"]
    return subprocess.run(
        [sys.executable, *cmd, "--root", str(root)], capture_output=True, text=True, cwd=ROOT
    )


@pytest.mark.parametrize(
    "changed", ["pendubot_env/rendering.py", "agents/shipped/ppo.zip", mm.RL_RESULTS.as_posix()]
)
def test_a_changed_input_makes_the_media_stale(tmp_path, changed, capsys):
    """``make_media --check`` (its ``main``, in this process) passes, then fails naming the
    input once one more byte is appended to it."""
    root = _copy(tmp_path)
    assert mm.main(["--check", "--root", str(root)]) == 0
    with open(root / changed, "ab") as fh:  # one more byte: new content, same pixels
        fh.write(b"\n")
    capsys.readouterr()
    assert mm.main(["--check", "--root", str(root)]) == 1
    err = capsys.readouterr().err
    assert "stale media" in err and changed in err
    assert "python -m benchmarks.make_media" in err


@pytest.mark.parametrize("regenerate_docs", [False, True])
def test_both_check_commands_exit_1_on_stale_media(tmp_path, regenerate_docs):
    """The commands themselves, in a child process: ``make_media --check`` and
    ``regenerate_docs --check --only media`` exit 1 naming the changed input and the command
    that regenerates the media (up to date before the change)."""
    root = _copy(tmp_path)
    assert mm.stale(root) == []
    changed = "pendubot_env/rendering.py"
    with open(root / changed, "ab") as fh:
        fh.write(b"\n")
    out = _check(root, regenerate_docs=regenerate_docs)
    assert out.returncode == 1, out.stdout
    assert "stale media" in out.stderr and changed in out.stderr
    assert "python -m benchmarks.make_media" in out.stderr


def test_a_media_file_that_is_not_the_stamped_one_is_stale(tmp_path, capsys):
    root = _copy(tmp_path)
    gif = root / mm.MEDIA_DIR / mm.GIF
    gif.write_bytes(gif.read_bytes()[:-1])
    assert mm.main(["--check", "--root", str(root)]) == 1
    assert f"{mm.GIF} is not the file the stamp names" in capsys.readouterr().err


def test_a_missing_stamp_is_stale(tmp_path):
    root = _copy(tmp_path)
    (root / mm.MEDIA_DIR / mm.STAMP).unlink()
    assert mm.stale(root) == [f"{mm.MEDIA_DIR / mm.STAMP} is missing or not JSON"]


def test_the_scenario_is_part_of_the_inputs(monkeypatch):
    before = mm.inputs_hash(mm.inputs(ROOT))
    monkeypatch.setattr(mm, "FPS", mm.FPS + 1)
    assert mm.inputs_hash(mm.inputs(ROOT)) != before


def test_the_figure_rows_follow_the_committed_comparison():
    res = json.loads((ROOT / mm.RL_RESULTS).read_text())
    rows = mm.comparison_rows(res)
    assert [r["method"] for r in rows] == [*res["methods"], "expert"]
    by = {r["method"]: r for r in rows}
    assert by["sac"]["rms"] == [None, None, None]  # every episode of every seed falls
    ppo = [j["suite"]["nominal"]["rms_error_median"] for j in res["methods"]["ppo"]["jobs"]]
    assert by["ppo"]["rms"] == pytest.approx(ppo)
    assert by["expert"]["success"]["nominal"] == res["expert"]["suite"]["nominal"]["success_rate"]

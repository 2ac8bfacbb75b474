"""``agents.rl.learning_curves``: the shipped agents' curves are package data that an installed
package reads without a source checkout, and a run's ``eval_curve.json`` reads back."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from agents.rl.learning_curves import (
    LearningCurve,
    expert_level,
    read_curve,
    shipped_curves,
    shipped_curves_document,
)

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = ROOT / "agents" / "shipped" / "manifest.json"


def test_every_shipped_agent_has_its_own_seeds_curve() -> None:
    """One curve per agent of the manifest, of the manifest's seed, ending at the env-steps
    the manifest records for the model (two fields written from different records of the
    benchmark: the curve's last evaluation and the job's total)."""
    manifest = json.loads(MANIFEST.read_text())["agents"]
    curves = shipped_curves()
    assert set(curves) == set(manifest)
    for name, c in curves.items():
        assert c.seed == manifest[name]["seed"]
        assert c.env_steps[-1] == manifest[name]["env_steps"]
        assert np.all(np.diff(c.env_steps) >= 0)
        assert np.all((c.success_rate >= 0) & (c.success_rate <= 1))
    level = expert_level()
    assert level is not None and 0 < level < 1e-3  # the expert tracks to ~2e-4 rad


def test_the_curves_are_in_the_wheel_and_read_from_an_installed_copy(tmp_path: Path) -> None:
    """Build the wheel, unpack it away from the checkout and read the curves there: no
    ``benchmarks/`` and no source tree are needed."""
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(wheels), str(ROOT)],
        check=True, capture_output=True, cwd=tmp_path,
    )  # fmt: skip
    (wheel,) = wheels.glob("pendubot-*.whl")
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as zf:
        assert "agents/shipped/curves.json" in zf.namelist()
        zf.extractall(site)
    code = (
        "import agents.rl.learning_curves as lc, pathlib; "
        f"assert pathlib.Path(lc.__file__).is_relative_to(pathlib.Path(r'{site}')); "
        "c = lc.shipped_curves(); print(len(c), int(c['bc+dagger'].env_steps[-1]))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
        env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"}, check=True,
    )  # fmt: skip
    manifest = json.loads(MANIFEST.read_text())["agents"]
    assert out.stdout.split() == [str(len(manifest)), str(manifest["bc+dagger"]["env_steps"])]


def test_read_curve_of_a_run_directory(tmp_path: Path) -> None:
    records = [
        {"timesteps": 0, "env_steps": 0, "wall_time": 0.5, "rms_error_median": None,
         "success_rate": 0.0, "mean_return": 10.0},
        {"timesteps": 64, "env_steps": 128, "wall_time": 1.5, "rms_error_median": 0.01,
         "success_rate": 0.5, "mean_return": 900.0},
    ]  # fmt: skip
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "eval_curve.json").write_text(json.dumps(records))
    c = read_curve(tmp_path / "run")
    assert c.name == "run"
    np.testing.assert_array_equal(c.env_steps, [0, 128])
    np.testing.assert_array_equal(c.rms_error_median, [np.inf, 0.01])  # None: no finite median
    np.testing.assert_array_equal(c.success_rate, [0.0, 0.5])


def test_bad_curves_are_refused() -> None:
    with pytest.raises(ValueError, match="no records"):
        LearningCurve.from_records([], "x")
    with pytest.raises(ValueError, match="must not decrease"):
        LearningCurve.from_records([{"env_steps": 5}, {"env_steps": 3}], "x")
    with pytest.raises(ValueError, match="env_steps"):
        LearningCurve.from_records([{"wall_time": 1.0}], "x")
    with pytest.raises(TypeError):
        LearningCurve.from_records("abc", "x")  # type: ignore[arg-type]
    with pytest.raises(FileNotFoundError):
        read_curve("/nonexistent/run")


def test_the_document_names_a_missing_job() -> None:
    manifest = {"agents": {"ppo": {"seed": 3}}}
    results = {"expert": {"heldout_rms_error_median": 2e-4}, "methods": {"ppo": {"jobs": []}}}
    with pytest.raises(ValueError, match="no job of seed 3"):
        shipped_curves_document(results, manifest)

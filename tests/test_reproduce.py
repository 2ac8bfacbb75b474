"""``pendubot reproduce``: the paper's scenario at dt = 0.001 through gym.make and predict.

This is also the closed-loop contract for the paper's manifold and gains (one 30 s run at
dt = 0.001, shared by the tests through a module fixture).
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from agents.cli import main

KEYS = {
    "rms_error",
    "max_error",
    "reaching_time",
    "max_torque",
    "q1_min_deg",
    "q1_max_deg",
    "torque_tv_per_s",
    "gains",
    "manifold",
    "dt",
}


@pytest.fixture(scope="module")
def out(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    d = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--out", str(d)]) == 0
    return d


def test_files_and_keys(out: pathlib.Path) -> None:
    png = (out / "fig2.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    metrics = json.loads((out / "metrics.json").read_text())
    assert KEYS <= set(metrics)
    assert metrics["manifold"] == "paper" and metrics["dt"] == 0.001
    assert metrics["gains"] == {"k1": 45.131, "k2": 39.517, "k3": 9.5627}  # the paper's
    # 30000 periods of 1 ms: exactly 30 s as written, not the rounded sum 30.000000000000004
    assert json.loads((out / "metrics.json").read_text())["duration"] == 30.0
    assert '"duration": 30.0,' in (out / "metrics.json").read_text()


def test_metrics_match_the_trajectory(out: pathlib.Path) -> None:
    metrics = json.loads((out / "metrics.json").read_text())
    tr = np.load(out / "trajectory.npz")
    t, x, w = tr["t"], tr["x"], tr["w"]
    assert t.shape == (30000,) and x.shape == (30000, 4)
    m = t >= 10.0
    e = x[m, 1] - w[m, 1]
    assert metrics["rms_error"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-9)
    assert metrics["max_error"] == pytest.approx(np.abs(e).max(), rel=1e-9)
    assert metrics["q1_max_deg"] == pytest.approx(np.degrees(x[:, 0].max()), rel=1e-9)


def test_contract_paper_manifold_and_gains(out: pathlib.Path) -> None:
    """Contract at dt = 0.001 with the paper's manifold and gains, from the recorded run."""
    tr = np.load(out / "trajectory.npz")
    t, x, w, tau, sigma = tr["t"], tr["x"], tr["w"], tr["tau"], tr["sigma"]
    m = t >= 10.0
    assert np.sqrt(np.mean((x[m, 1] - w[m, 1]) ** 2)) < 3e-3
    assert np.all(np.abs(sigma[t >= 1.5]) < 1e-2)  # |sigma| < 1e-2 within 1.5 s, and stays
    assert np.abs(tau[t >= 0.1]).max() < 2.0
    assert np.abs(x[:, 1]).max() < np.pi / 2  # admissible region
    # Fig. 2(b): q1 swings widely around 90 degrees
    assert np.degrees(x[:, 0]).min() < 60.0 < 120.0 < np.degrees(x[:, 0]).max()


def test_bad_arguments(tmp_path: pathlib.Path) -> None:
    with pytest.raises(SystemExit):
        main(["reproduce", "--manifold", "exact", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        main(["reproduce", "--dt", "-1", "--out", str(tmp_path)])

"""Metrics on synthetic trajectories whose values are known in closed form."""

import math

import numpy as np
import pytest

from agents.evaluation.metrics import (
    MetricsConfig,
    compute_metrics,
    convergence_time,
    high_frequency_share,
    summarize,
    total_variation_per_second,
)
from agents.evaluation.rollout import Trajectory

DT = 0.01


def make_traj(error, torque, terminated=False, tau_max=4.0):
    n = len(torque)
    t = DT * np.arange(n + 1)
    w2 = np.cos(0.3 * t)
    state = np.zeros((n + 1, 4))
    state[:, 0] = np.pi / 2
    state[:, 1] = w2 + error
    exo = np.stack([np.sin(0.3 * t), w2], axis=1)
    return Trajectory(
        dt=DT,
        tau_max=tau_max,
        time=t,
        state=state,
        exo_state=exo,
        torque=np.asarray(torque, float),
        reward=np.zeros(n),
        terminated=terminated,
    )


def test_window_metrics_of_a_sinusoidal_error():
    n = 3000
    t = DT * np.arange(n + 1)
    err = 0.01 * np.sin(2 * np.pi * 0.5 * t)  # RMS of a sine: amplitude / sqrt(2)
    m = compute_metrics(make_traj(err, np.zeros(n)))
    assert m["rms_error"] == pytest.approx(0.01 / math.sqrt(2), rel=1e-3)
    assert m["max_error"] == pytest.approx(0.01, rel=1e-3)
    # integral of |A sin| over 20 s (10 periods) = 20 * 2A/pi
    assert m["iae"] == pytest.approx(20 * 2 * 0.01 / np.pi, rel=1e-3)
    assert m["success"] and not m["terminated"]
    assert m["convergence_time"] == 0.0  # always inside the 0.05 rad band


def test_torque_metrics():
    n = 3000
    tau = np.full(n, 2.0)
    tau[:100] = 4.0  # one second at the limit
    m = compute_metrics(make_traj(np.zeros(n + 1), tau))
    assert m["control_effort"] == pytest.approx((16 * 1.0 + 4 * 29.0), rel=1e-12)
    assert m["peak_torque"] == 4.0
    assert m["saturation_fraction"] == pytest.approx(100 / 3000)
    assert m["torque_tv_per_s"] == 0.0 and m["hf_power_share"] == 0.0  # constant in window


def test_chattering_metrics_separate_smooth_from_switching_torque():
    n = 3000
    t = DT * np.arange(n)
    smooth = np.sin(0.3 * t)
    switching = smooth + 0.5 * np.sign(np.sin(2 * np.pi * 25 * t + 0.1))  # 25 Hz square wave
    ms = compute_metrics(make_traj(np.zeros(n + 1), smooth))
    mc = compute_metrics(make_traj(np.zeros(n + 1), switching))
    # TV/s of sin(0.3 t) is ~ 0.3 * 2/pi; a 25 Hz square of amplitude 0.5 adds 50 jumps of 1
    assert ms["torque_tv_per_s"] == pytest.approx(0.3 * 2 / np.pi, rel=0.05)
    assert mc["torque_tv_per_s"] > 40
    assert ms["hf_power_share"] < 1e-3 and mc["hf_power_share"] > 0.3


def test_convergence_time_is_the_last_exit_from_the_band():
    t = np.arange(10.0)
    e = np.array([1.0, 0.5, 0.01, 0.2, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert convergence_time(t, e, 0.05) == 4.0
    assert convergence_time(t, np.r_[e[:-1], 1.0], 0.05) == np.inf
    batch = convergence_time(t, np.stack([e, np.zeros(10)]), 0.05)
    np.testing.assert_array_equal(batch, [4.0, 0.0])


def test_terminated_episode_has_no_steady_state_and_is_no_success():
    n = 500  # terminated after 5 s, before the 10 s window
    m = compute_metrics(make_traj(np.zeros(n + 1), np.ones(n), terminated=True))
    assert m["terminated"] and not m["success"]
    assert math.isinf(m["rms_error"]) and math.isinf(m["convergence_time"])


def test_large_error_is_no_success():
    n = 3000
    m = compute_metrics(make_traj(np.full(n + 1, 0.2), np.zeros(n)))
    assert not m["success"] and m["rms_error"] == pytest.approx(0.2)
    assert math.isinf(m["convergence_time"])


def test_helpers_are_batched():
    tau = np.stack([np.zeros(100), np.r_[np.zeros(50), np.ones(50)]])
    np.testing.assert_allclose(total_variation_per_second(tau, DT), [0.0, 1.0 / (100 * DT)])
    assert high_frequency_share(tau, DT, 5.0).shape == (2,)


def test_summarize_and_config_validation():
    n = 3000
    good = compute_metrics(make_traj(np.zeros(n + 1), np.zeros(n)))
    bad = compute_metrics(make_traj(np.zeros(501), np.zeros(500), terminated=True))
    s = summarize([good, bad])
    assert s["episodes"] == 2 and s["success_rate"] == 0.5 and s["rms_error_finite"] == 1
    with pytest.raises(ValueError, match="per_episode"):
        summarize([])
    with pytest.raises(ValueError, match="success_rms"):
        MetricsConfig(success_rms=0.0)


def test_trajectory_save_load_round_trip(tmp_path):
    tr = make_traj(np.zeros(11), np.arange(10.0))
    tr = Trajectory(**{**tr.__dict__, "extras": {"sigma": np.linspace(0, 1, 10)}})
    tr.save(tmp_path / "t.npz")
    back = Trajectory.load(tmp_path / "t.npz")
    np.testing.assert_array_equal(back.state, tr.state)
    np.testing.assert_array_equal(back.extras["sigma"], tr.extras["sigma"])
    assert back.dt == DT and back.tau_max == 4.0

"""``pendubot robustness``: the lock-step sweep agrees with the env, the wrappers and the metrics.

The sweep runs all episodes of a policy in lock step with its own perturbation layer; these
tests hold it to the single-env path (``PendubotTrack-v0`` + :mod:`pendubot_env.wrappers` +
:func:`agents.evaluation.rollout.rollout` + :func:`agents.evaluation.metrics.compute_metrics`) and
to
:func:`agents.evaluation.batch_rollout.batched_closed_loop`, row by row. Episodes are kept short
(4-8 s) so that the file stays light.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agents.cli import main
from agents.evaluation.batch_rollout import batched_closed_loop
from agents.evaluation.metrics import MetricsConfig, compute_metrics
from agents.evaluation.robustness import (
    DEFAULT_SWEEP,
    QUICK_SWEEP,
    SWEEP_VERSION,
    Axis,
    SweepConfig,
    load_sweep,
    run_sweep,
)
from agents.evaluation.rollout import rollout
from agents.policies.registry import make_policy
from pendubot_env import ExosystemParams, PendubotParams, PendubotTrackEnv
from pendubot_env.wrappers import ActuatorLag, InputDelay

PAPER = {"state": (1.3, 0.2, 0.0, 0.0), "exo_state": (0.0, 1.0)}
# 6 s episodes, window from 3 s: the expert's transient from the paper's start is over by 3 s
SHORT = {"duration": 6.0, "window_start": 3.0, "random_starts": 0}


def sweep(*axes, **kwargs):
    return SweepConfig(axes=tuple(axes), **{**SHORT, **kwargs})


def single_env_rms(env, policy, window_start=3.0):
    traj = rollout(env, policy, seed=0, options=PAPER)
    m = compute_metrics(traj, MetricsConfig(window_start=window_start))
    return m["rms_error"], traj.terminated


def test_plant_axis_rows_equal_the_batched_closed_loop_and_the_metrics():
    cfg = sweep(Axis("m2", "scale", (1.0, 1.3), 1.0, "x", ("m2",)), random_starts=2)
    res = run_sweep(["expert"], cfg)
    expert = make_policy("expert")
    x0 = np.array([[1.3, 0.2, 0.0, 0.0]])
    w0 = np.array([[0.0, 1.0]])
    for row in res.level_rows("expert", "m2"):
        params = PendubotParams().scaled(m2=row["level"])
        # the paper's start only: the random starts are rows 1-2 of the level
        ref = batched_closed_loop(expert, x0, w0, duration=6.0, params=params)
        m = compute_metrics(ref.trajectory(0), MetricsConfig(window_start=3.0))
        assert row["episodes"] == 3
        assert row["rms_worst"] >= m["rms_error"] * (1 - 1e-12)
    # and with the paper's start alone, the row is exactly the metric
    cfg1 = sweep(Axis("m2", "scale", (1.3,), 1.0, "x", ("m2",)))
    (row,) = run_sweep(["expert"], cfg1).rows
    ref = batched_closed_loop(expert, x0, w0, duration=6.0, params=PendubotParams().scaled(m2=1.3))
    m = compute_metrics(ref.trajectory(0), MetricsConfig(window_start=3.0))
    assert row["rms_worst"] == pytest.approx(m["rms_error"], rel=1e-12)
    assert row["max_error_worst"] == pytest.approx(m["max_error"], rel=1e-12)
    assert row["tracks"] == m["success"]


@pytest.mark.parametrize(
    ("axis", "wrap"),
    [
        (Axis("delay", "delay", (0.02,), 0.0, "s"), lambda e: InputDelay(e, 2)),
        (Axis("lag", "lag", (0.03,), 0.0, "s"), lambda e: ActuatorLag(e, 0.03)),
    ],
)
def test_signal_axis_rows_equal_the_gymnasium_wrapper(axis, wrap):
    (row,) = run_sweep(["expert"], sweep(axis)).rows
    rms, terminated = single_env_rms(
        wrap(PendubotTrackEnv(episode_duration=6.0)), make_policy("expert")
    )
    assert not terminated and row["terminated"] == 0
    assert row["rms_worst"] == pytest.approx(rms, rel=1e-9)


def test_alpha_mismatch_versus_a_design_for_the_true_alpha():
    cfg = sweep(
        Axis("alpha", "alpha", (0.6,), 0.3, "rad/s"),
        Axis("alpha_known", "alpha_known", (0.6,), 0.3, "rad/s"),
    )
    res = run_sweep(["expert"], cfg)
    (mismatch,) = res.level_rows("expert", "alpha")
    (known,) = res.level_rows("expert", "alpha_known")
    env = PendubotTrackEnv(exo=ExosystemParams(alpha=0.6), episode_duration=6.0)
    rms_known, _ = single_env_rms(env, make_policy("expert", alpha=0.6))
    rms_mismatch, _ = single_env_rms(env, make_policy("expert", alpha=0.3))
    assert known["rms_worst"] == pytest.approx(rms_known, rel=1e-9)
    assert mismatch["rms_worst"] == pytest.approx(rms_mismatch, rel=1e-9)
    # the design's alpha matters: the mismatched manifold is off by far more
    assert mismatch["rms_worst"] > 10 * known["rms_worst"]


def test_zero_levels_reproduce_the_nominal_episode_on_every_axis():
    axes = [a for a in QUICK_SWEEP.axes if a.nominal in a.levels]
    res = run_sweep(["expert"], sweep(*axes))
    nominal = [
        r["rms_worst"]
        for a in axes
        for r in res.level_rows("expert", a.name)
        if r["level"] == a.nominal
    ]
    assert len(nominal) == len(axes)
    np.testing.assert_allclose(nominal, nominal[0], rtol=1e-12)


def test_scores_and_tracking_criterion():
    cfg = sweep(Axis("pulses", "pulses", (0.0, 4.0), 0.0, "N m"), pulse_rate=5.0)
    res = run_sweep(["expert", "zero"], cfg)
    scores = res.scores()
    # zero torque falls from the paper's start whatever the level; the expert tracks at level 0
    assert scores[("zero", "pulses")] == 0.0
    assert all(
        r["terminated"] == 1 and math.isinf(r["rms_worst"])
        for r in res.level_rows("zero", "pulses")
    )
    first = res.level_rows("expert", "pulses")[0]
    assert first["tracks"] and first["rms_worst"] < cfg.success_rms
    assert scores[("expert", "pulses")] == np.mean(
        [r["tracks"] for r in res.level_rows("expert", "pulses")]
    )


def test_every_policy_sees_the_same_noise():
    cfg = sweep(Axis("obs_noise", "obs_noise", (0.005,), 0.0, "rad"))
    a = run_sweep(["expert"], cfg).rows[0]["rms_worst"]
    b = run_sweep(["expert"], cfg).rows[0]["rms_worst"]
    c = run_sweep(["expert"], sweep(*cfg.axes, seed=1)).rows[0]["rms_worst"]
    assert a == b and a != c


# ------------------------------------------------------------------ definitions
def test_default_sweep_covers_its_axes():
    names = {a.name for a in DEFAULT_SWEEP.axes}
    kinds = {a.kind for a in DEFAULT_SWEEP.axes}
    assert {"m1", "m2", "I1", "I2", "mu1", "mu2", "coulomb1", "coulomb2", "delay", "alpha"} <= names
    assert kinds == {
        "scale", "value", "alpha", "alpha_known", "amplitude", "phase", "obs_noise",
        "torque_noise", "lag", "delay", "pulses",
    }  # fmt: skip
    by_name = {a.name: a for a in DEFAULT_SWEEP.axes}
    assert by_name["m2"].levels[0] == 0.5 and by_name["m2"].levels[-1] == 1.5
    assert by_name["delay"].levels[-1] == pytest.approx(0.04)
    assert by_name["alpha"].levels[0] == 0.1 and by_name["alpha"].levels[-1] == 1.0
    assert by_name["mu2"].levels[-1] == 0.05 and by_name["coulomb1"].levels[0] == 0.0
    for a in DEFAULT_SWEEP.axes:
        assert a.nominal in a.levels, a.name


def test_sweep_round_trips_through_json(tmp_path):
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps({"sweep": DEFAULT_SWEEP.to_dict(), "seconds": {}}))
    assert load_sweep(path) == DEFAULT_SWEEP
    path.write_text(json.dumps(QUICK_SWEEP.to_dict()))
    assert load_sweep(path) == QUICK_SWEEP


@pytest.mark.parametrize(
    ("content", "exc", "match"),
    [
        (None, FileNotFoundError, "does not exist"),
        ('{"sweep": {"axes": [', ValueError, "not valid JSON"),
        ("[1, 2]", TypeError, "must be a dict"),
        ('{"axes": []}', ValueError, "no 'version' key"),
        (json.dumps({**QUICK_SWEEP.to_dict(), "version": 99}), ValueError, "version 99"),
        (json.dumps({**QUICK_SWEEP.to_dict(), "colour": 1}), ValueError, "unknown key"),
        (json.dumps({"version": SWEEP_VERSION, "axes": [{"name": "a"}]}), ValueError, "missing"),
        (
            json.dumps(
                {
                    "version": SWEEP_VERSION,
                    "axes": [{"name": "a", "kind": "spin", "levels": [1], "nominal": 1}],
                }
            ),
            ValueError,
            "kind must be one of",
        ),
    ],
)
def test_loading_a_bad_sweep_file_says_what_is_wrong(tmp_path, content, exc, match):
    path = tmp_path / "sweep.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(exc, match=match) as info:
        load_sweep(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"name": "a b", "kind": "scale", "levels": (1.0,), "nominal": 1.0, "fields": ("m1",)},
            "name",
        ),
        ({"name": "a", "kind": "scale", "levels": (1.0,), "nominal": 1.0}, "fields"),
        (
            {"name": "a", "kind": "scale", "levels": (1.0,), "nominal": 1.0, "fields": ("mass",)},
            "fields",
        ),
        (
            {"name": "a", "kind": "scale", "levels": (1.0, 0.5), "nominal": 1.0, "fields": ("m1",)},
            "increasing",
        ),
        ({"name": "a", "kind": "delay", "levels": (-0.01, 0.0), "nominal": 0.0}, ">= 0"),
        ({"name": "a", "kind": "amplitude", "levels": (1.0, 1.6), "nominal": 1.0}, "pi/2"),
        ({"name": "a", "kind": "lag", "levels": (0.0, math.nan), "nominal": 0.0}, "finite"),
        (
            {"name": "a", "kind": "lag", "levels": (0.0,), "nominal": 0.0, "fields": ("m1",)},
            "fields",
        ),
    ],
)
def test_axis_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Axis(**kwargs)


def test_sweep_config_validation():
    with pytest.raises(ValueError, match="whole multiples of dt"):
        sweep(Axis("d", "delay", (0.0, 0.015), 0.0, "s"))
    with pytest.raises(ValueError, match="distinct names"):
        sweep(Axis("d", "delay", (0.0,), 0.0), Axis("d", "lag", (0.0,), 0.0))
    with pytest.raises(ValueError, match="window_start must be < duration"):
        sweep(Axis("d", "delay", (0.0,), 0.0), window_start=9.0)
    with pytest.raises(TypeError, match="tuple of Axis"):
        SweepConfig(axes=[Axis("d", "delay", (0.0,), 0.0)])
    with pytest.raises(ValueError, match="unknown policy"):
        run_sweep(["nope"], sweep(Axis("d", "delay", (0.0,), 0.0)))


def test_cli_writes_the_table_csv_and_one_plot_per_axis(tmp_path, capsys):
    cfg = sweep(
        Axis("m2", "scale", (0.8, 1.0), 1.0, "x nominal", ("m2",)),
        Axis("delay", "delay", (0.0, 0.01), 0.0, "s"),
        duration=4.0,
        window_start=2.0,
    )
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(cfg.to_dict()))
    out = tmp_path / "out"
    code = main([
        "robustness", "--policy", "expert", "--policy", "zero", "--sweep", str(spec),
        "--out", str(out), "--no-progress",
    ])  # fmt: skip
    assert code == 0
    for name in (
        "robustness.md",
        "robustness.csv",
        "scores.csv",
        "sweep.json",
        "m2.png",
        "delay.png",
    ):
        assert (out / name).stat().st_size > 0, name
    md = (out / "robustness.md").read_text()
    assert "| m2 |" in md and "| delay |" in md and "zero" in md
    assert load_sweep(out / "sweep.json") == cfg
    rows = (out / "robustness.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 4  # header + (2 policies x 4 levels)
    assert "Scores" in capsys.readouterr().out


def test_an_sb3_policy_is_asked_once_per_period_for_every_group(monkeypatch):
    """An SB3 agent has no design alpha: the groups of the alpha-known axis use the same
    object as the rest, and it is asked once per control period for all the sweep's rows,
    not once per design (which would be a forward pass per group)."""
    calls: list[int] = []

    class Shared:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            calls.append(len(observation))
            return np.clip(-0.5 * observation[:, 1:2], -1, 1).astype(np.float32), state

    shared = Shared()
    monkeypatch.setattr("agents.policies.registry.make_policy", lambda *a, **k: shared)
    cfg = sweep(
        Axis("alpha", "alpha", (0.6,), 0.3, "rad/s"),
        Axis("alpha_known", "alpha_known", (0.45, 0.6), 0.3, "rad/s"),
        duration=1.0,
        window_start=0.5,
    )
    run_sweep(["ppo:any"], cfg)
    assert 0 < len(calls) <= round(1.0 / cfg.dt)
    assert len(set(calls)) == 1 and calls[0] >= 3  # every row, every call


def test_an_rl_agent_is_told_each_known_alpha_and_kept_at_its_own_on_the_mismatch():
    """The shipped residual agent, whose expert is designed for the alpha it is told
    (``with_task``): on the ``alpha_known`` axis the sweep's row equals the single env's
    episode under ``make_policy(..., alpha=0.6)``, what the suite runs for a 0.6 condition,
    and on the ``alpha`` axis the one under its design for 0.3. Relative 1e-3, not the
    expert's 1e-9: the residual's network is float32 and the sweep asks it for both axes'
    rows in one batch, so its actions differ from the single env's at float32 rounding, which
    the 6-s closed loop grows to about 2e-5 here. The two designs differ by more than 10x
    (its expert's manifold is alpha's), so an agent left at 0.3 on the known axis fails."""
    name = "shipped:residual"
    cfg = sweep(
        Axis("alpha", "alpha", (0.6,), 0.3, "rad/s"),
        Axis("alpha_known", "alpha_known", (0.6,), 0.3, "rad/s"),
    )
    res = run_sweep([name], cfg)
    (mismatch,) = res.level_rows(name, "alpha")
    (known,) = res.level_rows(name, "alpha_known")
    env = PendubotTrackEnv(exo=ExosystemParams(alpha=0.6), episode_duration=6.0)
    rms_known, term_known = single_env_rms(env, make_policy(name, alpha=0.6))
    rms_mismatch, _ = single_env_rms(env, make_policy(name, alpha=0.3))
    assert not term_known and known["terminated"] == 0
    assert known["rms_worst"] == pytest.approx(rms_known, rel=1e-3)
    assert mismatch["rms_worst"] == pytest.approx(rms_mismatch, rel=1e-3)
    assert mismatch["rms_worst"] > 10 * known["rms_worst"]

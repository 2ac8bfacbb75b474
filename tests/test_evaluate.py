"""One evaluation path for every policy (agents.evaluation.evaluate) and the ``pendubot evaluate``
CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from agents.cli import main
from agents.evaluation.batch_rollout import RowSplitPolicy
from agents.evaluation.evaluate import (
    EpisodeResult,
    evaluate_episodes,
    format_table,
    run_conditions,
    run_policies,
    summarize_results,
)
from agents.evaluation.metrics import compute_metrics
from agents.evaluation.rollout import rollout
from agents.evaluation.suite import Condition, quick_suite
from agents.policies.registry import make_policy
from pendubot_env.env import PendubotTrackEnv


@pytest.mark.parametrize("name", ["expert", "block-control"])
def test_evaluation_equals_a_single_env_rollout(name: str) -> None:
    """The batched evaluation of seeded episodes scores exactly what a plain
    ``rollout`` on ``PendubotTrack-v0`` reset with the same seed records: same trajectory
    to 1e-12 (the batched kernel is the env's), hence the same metrics."""
    res = evaluate_episodes(name, episodes=2, seed=7, duration=6.0, keep_trajectories=True)
    for i, r in enumerate(res):
        env = PendubotTrackEnv(episode_duration=6.0)
        traj = rollout(env, make_policy(name), seed=7 + i)
        assert r.trajectory is not None
        np.testing.assert_allclose(r.trajectory.state, traj.state, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.trajectory.torque, traj.torque, rtol=0, atol=1e-12)
        ref = compute_metrics(traj)
        for key, v in ref.items():
            assert r.metrics[key] == pytest.approx(v, rel=1e-9, abs=1e-12), key


def test_conditions_keep_their_order_across_groups() -> None:
    conds = list(quick_suite().conditions)[::-1]  # groups interleaved with the plant ones
    res = run_conditions("zero", conds, duration=2.0)
    assert [r.condition.name for r in res] == [c.name for c in conds]
    assert all(r.metrics["terminated"] for r in res)  # nothing stays up without torque


def test_perturbed_plant_is_simulated_not_the_nominal_one() -> None:
    """The same start on a heavier plant gives another trajectory, while the controller's
    nominal model is unchanged (robustness is measured, not assumed away)."""
    s = quick_suite()
    nom = next(c for c in s.conditions if c.group == "nominal")
    heavy = next(c for c in s.conditions if c.group == "masses+20%")
    moved = Condition("heavy-copy", "plant", "h", nom.x0, nom.w0, nom.alpha, heavy.plant)
    a, b = run_conditions("nonlinear-regulator", [nom, moved], duration=12.0)
    assert a.metrics["rms_error"] != b.metrics["rms_error"]
    assert b.metrics["rms_error"] > 10 * a.metrics["rms_error"]  # no integral action


def test_summary_by_category() -> None:
    q = quick_suite().conditions
    picked = [next(c for c in q if c.category == cat) for cat in ("nominal", "reference", "plant")]
    res = run_conditions("expert", picked, duration=11.0)
    s = summarize_results(res)
    assert set(s) == {"nominal", "reference", "plant", "all"}
    assert s["all"]["episodes"] == len(res)
    assert s["nominal"]["success_rate"] == 1.0
    with pytest.raises(ValueError, match="at least one"):
        summarize_results([])


def test_format_table() -> None:
    t = format_table([{"a": 1.5e-5, "b": math.inf, "c": True}], ["a", "b", "c"])
    assert t.splitlines() == ["| a | b | c |", "|---|---|---|", "| 1.500e-05 | inf | yes |"]


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="episodes"):
        evaluate_episodes("expert", episodes=0)
    with pytest.raises(ValueError, match="duration"):
        run_conditions("expert", quick_suite().conditions, duration=-1.0)
    with pytest.raises(TypeError, match="conditions"):
        run_conditions("expert", ["nominal"], duration=1.0)  # type: ignore[list-item]


def test_cli_evaluate_writes_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m.json"
    assert main(["evaluate", "--policy", "expert", "--episodes", "2", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| seed0 |" in printed and "| seed1 |" in printed
    data = json.loads(out.read_text())
    assert data["policy"] == "expert" and len(data["episodes"]) == 2
    assert data["summary"]["episodes"] == 2
    assert 0.0 <= data["summary"]["success_rate"] <= 1.0


def test_cli_evaluate_bad_policy(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "--policy", "nope"]) == 2
    assert "unknown policy 'nope'" in capsys.readouterr().err


def test_episode_result_row() -> None:
    c = quick_suite().conditions[0]
    row = EpisodeResult("zero", c, {"rms_error": 1.0}).row()
    assert row["condition"] == c.name and row["amplitude"] == pytest.approx(np.hypot(*c.w0))


class _CountingPolicy:
    """A policy that sees only the observation (as an SB3 agent does): a proportional law
    on ``q2 - w2``, which records the batch size of every ``predict`` call."""

    def __init__(self) -> None:
        self.batch_sizes: list[int] = []

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        self.batch_sizes.append(obs.shape[0])
        return np.clip(-0.5 * obs[:, 1:2], -1.0, 1.0).astype(np.float32), state


def test_an_observation_policy_runs_every_condition_in_one_closed_loop(monkeypatch) -> None:
    """A policy object shared by every group (what ``make_policy`` returns for an SB3 model)
    is asked once per control period for all the episodes, however many plants and
    references the suite holds, and each episode scores what its own group alone gives."""
    suite = quick_suite()
    conditions = suite.conditions
    assert len({(c.plant, c.alpha) for c in conditions}) > 1  # several groups
    shared = _CountingPolicy()
    monkeypatch.setattr("agents.evaluation.evaluate.make_policy", lambda *a, **k: shared)
    together = run_conditions("ppo:any", conditions, duration=3.0, dt=suite.dt)
    steps = round(3.0 / suite.dt)
    assert len(shared.batch_sizes) <= steps  # one call per period (fewer once all froze)
    assert shared.batch_sizes[0] == len(conditions)
    alone = []
    for c in conditions:  # a fresh object per call: every condition is a closed loop of its own
        monkeypatch.setattr(
            "agents.evaluation.evaluate.make_policy", lambda *a, **k: _CountingPolicy()
        )
        alone += run_conditions("ppo:any", [c], duration=3.0, dt=suite.dt)
    for a, b in zip(together, alone, strict=True):
        # the rows of one batch are independent: the same trajectory bit for bit
        assert a.metrics == b.metrics or all(
            a.metrics[k] == b.metrics[k] or (np.isnan(a.metrics[k]) and np.isnan(b.metrics[k]))
            for k in a.metrics
        )


def test_controllers_are_built_once_per_frequency_and_torque_limit(monkeypatch) -> None:
    """A regulator is designed for the frequency and the torque limit, not the plant: one
    policy per (alpha, tau_max) (a new object per call of ``make_policy``), asked once per
    control period for the rows of every plant group with that frequency."""
    suite = quick_suite()
    made: list[tuple[float, _CountingPolicy]] = []

    def make(*args, **kwargs):
        made.append((kwargs["alpha"], _CountingPolicy()))
        return made[-1][1]

    monkeypatch.setattr("agents.evaluation.evaluate.make_policy", make)
    # every policy asked to the end, also once its rows are over: the calls count the loops
    monkeypatch.setattr(RowSplitPolicy, "set_done", lambda self, done: None)
    run_conditions("expert", suite.conditions, duration=1.0, dt=suite.dt)
    rows: dict[tuple[float, float], int] = {}
    for c in suite.conditions:
        rows[(c.alpha, c.plant.tau_max)] = rows.get((c.alpha, c.plant.tau_max), 0) + 1
    assert len({(c.plant, c.alpha) for c in suite.conditions}) > len(rows)  # plants shared
    assert len(made) == len(rows)
    for alpha, pol in made:
        assert pol.batch_sizes[0] == sum(n for (a, _), n in rows.items() if a == alpha)
    # one loop, each policy once per control period (fewer than 100 once all rows froze)
    assert len({len(pol.batch_sizes) for _, pol in made}) == 1
    assert len(made[0][1].batch_sizes) <= round(1.0 / suite.dt)


@pytest.mark.parametrize("threads", ["0", "-1", "257"])
def test_cli_evaluate_threads_out_of_range(threads: str, capsys) -> None:
    assert main(["evaluate", "--threads", threads, "--episodes", "1"]) == 2
    assert "--threads must be in [1, 256]" in capsys.readouterr().err


def test_threads_are_set_for_sb3_policies_only() -> None:
    """``--threads`` sets torch's thread count when a policy needs torch, as ``pendubot
    train`` does, and leaves torch alone (not even imported) for the controllers."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from agents.cli.common import use_torch_threads\n"
        "use_torch_threads(3, ['expert', 'zero'])\n"
        "print('torch' in sys.modules)\n"
        "use_torch_threads(3, ['expert', 'shipped:ppo'])\n"
        "import torch\n"
        "print(torch.get_num_threads())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "3"], out.stdout + out.stderr


class _Bar:
    def __init__(self):
        self.n = 0

    def update(self, n):
        assert n >= 0
        self.n += n


def _same_metrics(a, b) -> bool:
    return all(
        a[k] == b[k] or (isinstance(a[k], float) and np.isnan(a[k]) and np.isnan(b[k])) for k in a
    ) and list(a) == list(b)


@pytest.mark.parametrize("max_samples", [None, 2 * 10 * 300])  # one shared loop; runs of 2
def test_policies_run_together_score_as_each_alone_to_the_bit(monkeypatch, max_samples) -> None:
    """``run_policies``: the episodes of several policies in one closed loop (a controller
    with its integral state, one with a design per frequency, zero torque whose episodes all
    fall early, an SB3 network and the residual agent) score exactly what each policy's own
    run does; each policy sees its rows in the order of its own run, so even the network's
    float32 products are the same. With a smaller ``MAX_SAMPLES`` they run two at a time."""
    if max_samples is not None:
        monkeypatch.setattr("agents.evaluation.evaluate.MAX_SAMPLES", max_samples)
    names = ["expert", "block-control", "zero", "shipped:bc+ppo", "shipped:residual"]
    conditions = quick_suite().conditions
    bar = _Bar()
    runs = run_policies(names, conditions, duration=3.0, progress=bar)
    assert bar.n == len(names) * len(conditions)
    for name, (together, seconds) in zip(names, runs, strict=True):
        alone = run_conditions(name, conditions, duration=3.0)
        assert [r.condition for r in together] == list(conditions)
        assert all(r.policy == name for r in together)
        for a, b in zip(together, alone, strict=True):
            assert _same_metrics(a.metrics, b.metrics), (name, a.condition.name)
        assert math.isfinite(seconds) and seconds > 0.0
    with pytest.raises(ValueError, match="given twice"):
        run_policies(["zero", "zero"], conditions, duration=1.0)

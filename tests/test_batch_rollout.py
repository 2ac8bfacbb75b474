"""Batched closed loops equal single-env closed loops of the same policy."""

import numpy as np
import pytest

from agents.evaluation.batch_rollout import batched_closed_loop
from pendubot_env import PendubotParams
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.model import jacobian

UP = np.array([np.pi / 2, 0.0, 0.0, 0.0])


class VectorLQR:
    """LQR at upright on obs (N, 6), as an SB3-style predictor."""

    def __init__(self):
        import control

        A, B = jacobian(UP, 0.0, PendubotParams())
        K, *_ = control.lqr(A, B, np.diag([10, 10, 1, 1]), 1.0)
        self.K = np.asarray(K)[0]

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        x = np.atleast_2d(obs)[:, :4].astype(np.float64) - UP
        return np.clip(-(x @ self.K) / 4.0, -1, 1)[:, None].astype(np.float32), state


def test_batched_closed_loop_equals_single_env_loop():
    rng = np.random.default_rng(0)
    n = 5
    x0 = UP + np.c_[rng.uniform(-0.05, 0.05, (n, 2)), np.zeros((n, 2))]
    x0[-1] = (1.0, 1.2, 0.0, 0.0)  # falls: the frozen-row path
    w0 = np.tile([0.0, 0.01], (n, 1))
    policy = VectorLQR()
    res = batched_closed_loop(policy, x0, w0, duration=2.0, exo={"amplitude": 0.01})
    assert res.state.shape == (n, 201, 4) and res.torque.shape == (n, 200)
    assert res.terminated[-1] and not res.terminated[:-1].any()
    for i in range(n):
        env = PendubotTrackEnv(exo={"amplitude": 0.01}, episode_duration=2.0)
        obs, info = env.reset(seed=0, options={"state": x0[i], "exo_state": w0[i]})
        xs, taus = [info["state"]], []
        while True:
            a, _ = policy.predict(obs)
            obs, _r, term, trunc, info = env.step(a[0])
            xs.append(info["state"])
            taus.append(info["torque"])
            if term or trunc:
                break
        traj = res.trajectory(i)
        np.testing.assert_allclose(traj.state, np.array(xs), rtol=0, atol=1e-12)
        np.testing.assert_allclose(traj.torque, taus, rtol=0, atol=1e-12)
        assert traj.terminated == term
        if term:  # frozen after termination
            np.testing.assert_array_equal(res.state[i, -1], xs[-1])
    summary = batched_closed_loop(
        policy, x0, w0, duration=2.0, exo={"amplitude": 0.01}, record=False
    )
    np.testing.assert_array_equal(summary.final_error, res.final_error)
    assert summary.state is None and np.isnan(summary.rms_error_tail[-1])
    e = res.state[:-1, -200:, 1] - res.exo_state[:-1, -200:, 1]  # the 2 s (tail >= duration)
    np.testing.assert_allclose(
        summary.rms_error_tail[:-1], np.sqrt(np.mean(e**2, axis=1)), rtol=1e-12
    )


def test_default_substeps_follow_the_period():
    """substeps=None: the env's 4 at dt = 0.01, one 1 ms step at dt = 0.001."""
    x0 = UP + np.array([[0.02, -0.01, 0.0, 0.0], [-0.03, 0.02, 0.1, 0.0]])
    w0 = np.tile([0.0, 0.01], (2, 1))
    policy = VectorLQR()
    kw = {"duration": 0.3, "exo": {"amplitude": 0.01}}
    for dt, n, other in ((0.01, 4, 1), (0.001, 1, 4)):
        auto = batched_closed_loop(policy, x0, w0, dt=dt, **kw)
        same = batched_closed_loop(policy, x0, w0, dt=dt, substeps=n, **kw)
        diff = batched_closed_loop(policy, x0, w0, dt=dt, substeps=other, **kw)
        np.testing.assert_array_equal(auto.state, same.state)
        assert not np.array_equal(auto.state, diff.state)


def test_stopping_early_when_every_row_terminated_changes_nothing() -> None:
    """Once every row has terminated the loop stops; the recorded arrays must equal those of
    the same row in a batch that keeps running (another row keeps it going)."""
    from agents.policies.registry import make_policy

    falls = [2.6, -1.2, 0.0, 0.0]  # far outside the expert's basin
    stays = [1.3, 0.2, 0.0, 0.0]  # the paper's start
    w0 = np.array([[0.0, 1.0], [0.0, 1.0]])
    alone = batched_closed_loop(make_policy("expert"), np.array([falls]), w0[:1], duration=5.0)
    pair = batched_closed_loop(make_policy("expert"), np.array([falls, stays]), w0, duration=5.0)
    assert alone.terminated[0] and pair.terminated[0] and not pair.terminated[1]
    assert alone.termination_time[0] < 5.0
    for name in ("state", "exo_state", "torque", "reward"):
        np.testing.assert_array_equal(getattr(alone, name)[0], getattr(pair, name)[0], name)
    assert alone.termination_time[0] == pair.termination_time[0]
    assert alone.termination_reason[0] == pair.termination_reason[0]
    assert alone.final_error[0] == pair.final_error[0]


class _GentleThenHard:
    """0.25 (of tau_max) while the state is inside the admissible region, 1.0 outside: the
    full torque is asked for only on a terminated row's frozen observation."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        inside = (np.abs(obs[:, 1]) < np.pi / 2) & (np.abs(obs[:, 0] - np.pi / 2) < np.pi / 2)
        return np.where(inside, 0.25, 1.0).astype(np.float32)[:, None], state


def test_peak_torque_counts_only_the_steps_a_row_ran() -> None:
    """A row that falls, and one that lives long enough for the loop to ask the policy about
    the fallen row's frozen state: the policy would answer 1.0 there, never applied, so the
    peak stays at the 0.25 x 4 N m applied while the row ran; unrecorded equals recorded."""
    from agents.evaluation.batch_rollout import Segment, run_closed_loop, start_batch

    x0 = np.array([[1.0, 1.3, 0.0, 0.0], [np.pi / 2, 0.0, 0.0, 0.0]])  # falls fast; slowly
    w0 = np.tile([0.0, 0.01], (2, 1))
    runs = []
    for record in (True, False):
        b = start_batch(x0, w0, duration=1.0, exo={"amplitude": 0.01})
        runs.append(run_closed_loop(_GentleThenHard(), [Segment(b)], 100, record=record))
    rec, bare = runs
    # the second row outlives the first: the policy was asked about the frozen row
    assert rec.terminated[0] and rec.termination_step[0] < rec.termination_step[1]
    assert rec.torque is not None
    assert np.abs(rec.torque[0]).max() == 1.0  # 0.25 x 4 N m: applied, and only that
    np.testing.assert_array_equal(rec.peak_torque, [1.0, 1.0])
    np.testing.assert_array_equal(bare.peak_torque, rec.peak_torque)


def _map_batch(grid: int, duration: float, copies: int = 1):
    """A ``grid x grid`` batch of the angle plane's starts at the paper's phase (``copies``
    times over): most fall within a few tenths of a second, some track (the maps' case)."""
    from agents.evaluation.batch_rollout import start_batch

    q1, q2 = np.meshgrid(np.linspace(0.1, np.pi - 0.1, grid), np.linspace(-1.47, 1.47, grid))
    x0 = np.tile(np.c_[q1.ravel(), q2.ravel(), np.zeros((grid * grid, 2))], (copies, 1))
    w0 = np.tile([0.0, 1.0], (copies * grid * grid, 1))
    return start_batch(x0, w0, duration=duration, exo={"alpha": 0.3, "amplitude": 1.0})


class _Sizes:
    """Passes ``predict`` through and keeps the number of rows of every call."""

    def __init__(self, policy):
        self.policy, self.sizes = policy, []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.sizes.append(obs.shape[0])
        return self.policy.predict(obs, state, episode_start, deterministic)


def _compact_and_not(policy_name: str, grid: int = 9, duration: float = 3.0):
    from agents.evaluation.batch_rollout import Segment, run_closed_loop
    from agents.policies.registry import make_policy

    out, sizes = [], []
    steps = round(duration / 0.01)
    for compact in (False, True):
        pol = _Sizes(make_policy(policy_name, alpha=0.3, dt=0.01))
        b = _map_batch(grid, duration)
        out.append(
            run_closed_loop(pol, [Segment(b)], steps, record=False, window_from=steps - 99,
                            compact=compact)
        )  # fmt: skip
        sizes.append(pol.sizes)
    return out, sizes


SUMMARY = ("terminated", "termination_step", "termination_reason", "final_error", "window_rms",
           "window_max", "peak_torque")  # fmt: skip


@pytest.mark.parametrize("policy_name", ["expert", "block-control"])
def test_compacting_the_rows_that_fell_changes_no_result_to_the_bit(policy_name) -> None:
    """``compact=True`` stops simulating (and asking about) terminated rows: every result
    equals that of the run that keeps them frozen, to the bit, for controllers that act on
    each row alone (the expert's integral state is cut with the rows; block control has
    none), and the calls did shrink to the rows still running."""
    (full, cut), (s_full, s_cut) = _compact_and_not(policy_name)
    assert 0 < full.terminated.sum() < full.terminated.size  # some fall, some run
    assert set(s_full) == {81} and int((~full.terminated).sum()) <= s_cut[-1] < 81
    for name in SUMMARY:
        np.testing.assert_array_equal(getattr(cut, name), getattr(full, name), err_msg=name)


@pytest.mark.parametrize("policy_name", ["shipped:bc+ppo", "shipped:residual"])
def test_compacting_an_sb3_agents_rows_changes_its_results_by_rounding_only(policy_name) -> None:
    """An SB3 network's matrix products round each row by its place in the batch (a batch
    of other rows gives float32 results an ulp apart), so a compacted run is not the frozen
    run to the bit: the same rows terminate, at the same steps, and the error window's RMS of
    the rows that run agrees to 1e-3 relative. That is the rounding's own size: reordering
    the starts of a full 41 x 41 map moves the residual agent's RMS by 2.4e-4 relative, and
    the sliding-mode torque turns any perturbation into other chattering; a wrong row would
    be off by orders of magnitude (the RMS of the rows that run spans 1e-4 to 1 rad)."""
    (full, cut), (_, s_cut) = _compact_and_not(policy_name)
    assert 0 < full.terminated.sum() < full.terminated.size and s_cut[-1] < 81
    for name in ("terminated", "termination_step", "termination_reason"):
        np.testing.assert_array_equal(getattr(cut, name), getattr(full, name), err_msg=name)
    run = ~full.terminated
    np.testing.assert_allclose(cut.window_rms[run], full.window_rms[run], rtol=1e-3, atol=0)


def test_a_state_whose_rows_are_not_known_is_not_compacted() -> None:
    """A recurrent state the loop cannot cut (a dict here; an LSTM's 3-D arrays alike): every
    row is simulated to the end, as without ``compact``, with the same results."""
    from agents.evaluation.batch_rollout import Segment, run_closed_loop
    from agents.policies.registry import make_policy

    class DictState:
        def __init__(self):
            self.expert, self.sizes = make_policy("expert", alpha=0.3), []

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            self.sizes.append(obs.shape[0])
            a, u1 = self.expert.predict(obs, None if state is None else state["u1"])
            return a, {"u1": u1}

    out = []
    for compact in (False, True):
        pol = DictState()
        res = run_closed_loop(pol, [Segment(_map_batch(9, 3.0))], 300, record=False,
                              window_from=201, compact=compact)  # fmt: skip
        out.append(res)
        assert set(pol.sizes) == {81}
    assert 0 < out[0].terminated.sum() < 81
    for name in SUMMARY:
        np.testing.assert_array_equal(getattr(out[1], name), getattr(out[0], name), err_msg=name)


def test_compact_refuses_what_it_cannot_cut() -> None:
    from agents.evaluation.batch_rollout import Segment, run_closed_loop

    policy = VectorLQR()
    seg = Segment(_map_batch(3, 0.1))
    for kw in ({"record": True}, {"record": False, "freeze": False}):
        with pytest.raises(ValueError, match="compact=True needs record=False"):
            run_closed_loop(policy, [seg], 10, compact=True, **kw)
    noisy = Segment(_map_batch(3, 0.1), observe=lambda o: o)
    with pytest.raises(ValueError, match="observe/actuate"):
        run_closed_loop(policy, [noisy], 10, record=False, compact=True)


def test_a_split_policy_whose_rows_all_fell_is_no_longer_asked(monkeypatch) -> None:
    """In a RowSplitPolicy, zero torque on starts that fall within a second, and the expert
    on one that falls too and on the paper's start: once zero torque's rows are over it is
    not asked again (the expert, with one row still running, is), and every recorded result
    equals that of the loop that keeps asking it (actions on frozen rows are not applied)."""
    from agents.evaluation.batch_rollout import RowSplitPolicy
    from agents.policies.registry import make_policy

    falls = [[2.6, -1.2, 0.0, 0.0], [0.5, 1.2, 0.0, 0.0]]
    x0 = np.array([*falls, falls[0], [1.3, 0.2, 0.0, 0.0]])
    w0 = np.tile([0.0, 1.0], (4, 1))
    runs, calls = [], []
    for skip in (True, False):
        if not skip:
            monkeypatch.setattr(RowSplitPolicy, "set_done", lambda self, done: None)
        zero, expert = _Sizes(make_policy("zero")), _Sizes(make_policy("expert"))
        split = RowSplitPolicy([zero, expert], [np.array([0, 1]), np.array([2, 3])], 4)
        runs.append(batched_closed_loop(split, x0, w0, duration=3.0))
        calls.append((len(zero.sizes), len(expert.sizes)))
    (skipped, asked), ((z_skip, e_skip), (z_all, e_all)) = runs, calls
    assert skipped.terminated[:3].all() and not skipped.terminated[3]
    assert z_skip == round(skipped.termination_time[:2].max() / 0.01) < z_all == e_all == e_skip
    for name in ("state", "exo_state", "torque", "reward", "terminated", "termination_time",
                 "final_error", "rms_error_tail"):  # fmt: skip
        np.testing.assert_array_equal(getattr(skipped, name), getattr(asked, name), err_msg=name)


def test_block_split_policies_compacted_together_give_each_ones_own_results() -> None:
    """Three controllers on three blocks of the same 8 x 8 starts (none at the upright
    equilibrium), in one compacted loop: each block's results are those of the controller's
    own loop to the bit (they act on each row alone), the blocks shrink as their starts
    fall, and zero torque, whose starts all fall, is no longer asked once they are over.
    (The error window of a terminated row is no result: its own loop stops once all its
    rows are over, so only the running rows' windows are compared.)"""
    from agents.evaluation.batch_rollout import BlockSplitPolicy, Segment, run_closed_loop
    from agents.policies.registry import make_policy

    names, m = ["expert", "zero", "block-control"], 64
    wrapped = [_Sizes(make_policy(n, alpha=0.3, dt=0.01)) for n in names]
    res = run_closed_loop(BlockSplitPolicy(wrapped, [m, m, m]), [Segment(_map_batch(8, 3.0, 3))],
                          300, record=False, window_from=201, compact=True)  # fmt: skip
    for j, (name, pol) in enumerate(zip(names, wrapped, strict=True)):
        own = _compact_and_not(name, grid=8)[0][1]
        run = ~own.terminated
        for field in SUMMARY:
            got, want = getattr(res, field)[m * j : m * (j + 1)], getattr(own, field)
            if field.startswith("window_"):
                got, want = got[run], want[run]
            np.testing.assert_array_equal(got, want, err_msg=f"{name} {field}")
        assert pol.sizes[0] == m and pol.sizes[-1] < m
    assert res.terminated[m : 2 * m].all()
    assert len(wrapped[1].sizes) == res.termination_step[m : 2 * m].max() < 300
    with pytest.raises(ValueError, match="one block"):
        BlockSplitPolicy(wrapped, [m, 0, m])


def test_a_started_batch_is_the_seeded_reset_of_its_starts() -> None:
    """``start_batch`` starts the rows at ``x0``, ``w0`` without drawing: the same state, step
    count, observation and outputs as a reset of seeded rows with those starts (whose
    draws the starts override)."""
    from agents.evaluation.batch_rollout import start_batch
    from pendubot_env.batch import PendubotBatch
    from pendubot_env.env import task_spec

    rng = np.random.default_rng(2)
    n = 9
    x0 = np.c_[rng.uniform(0.5, 2.6, n), rng.uniform(-1.2, 1.2, n), rng.uniform(-2, 2, (n, 2))]
    w0 = np.c_[rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)]
    w0 *= 0.7 / np.hypot(w0[:, 0], w0[:, 1])[:, None]
    kw = {"exo": {"alpha": 0.4, "amplitude": 0.7}, "dt": 0.02, "substeps": 2}
    got = start_batch(x0, w0, duration=2.0, **kw)
    config, plant, exo = task_spec(episode_duration=2.0, **kw)
    want = PendubotBatch(n, config, plant, exo)
    want.seed_rows(np.arange(n), list(range(n)))
    want.reset_rows(np.arange(n), x0, w0)
    for name in ("s", "k", "obs", "out"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)

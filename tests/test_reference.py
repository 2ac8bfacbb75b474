"""Every fast path against the executable specification, :mod:`pendubot_env.reference`.

The single env (its fused one-call step and reset), the Gymnasium vector env, the SB3
``VecEnv`` and the batched closed loop all run the compiled kernels; the single env must also
equal row ``i`` of a batch to the last bit. Here each of them is run for a long stretch of
random actions with resets, on several plants, and **every step** is recomputed by the
plain-numpy reference from the state the fast path was in before it (teacher forcing: the
falling Pendubot is chaotic, so two correct implementations drift apart from the last bit
on; one step from the same state must agree). A reset is recomputed from the same five
uniforms, drawn from a copy of the sub-env's generator.

Tolerances, stated once:

* ``STATE_TOL``: the kernel fuses products (one rounding), evaluates sine, cosine and the
  exponential by polynomials (<= 1 ulp) and the RK4 stages' sines by the addition theorems
  (<= 2 ulp absolute), and sums the slopes in another order than numpy's ``np.sin`` and
  ``a * b + c``. Over the 16 evaluations of a control period that is ~1e-15 relative; with
  velocities up to 40 rad/s and accelerations up to ~1e4 rad/s^2 near the bounds, we allow
  1e-11 absolute plus 1e-11 relative (the largest seen over 5000 steps on three plants is
  3.6e-15 absolute).
* ``OBS_TOL``: the observation is float32; a 1e-13 difference can round either way, so one
  float32 ulp of a value up to 40: 4e-6.
* A termination code may differ only for a state within ``STATE_TOL`` of a bound.

If you change the task, change :mod:`pendubot_env.reference` first: these tests then fail at
the kernel site to follow (:func:`pendubot_env._kernels.task.batch_step`).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import pendubot_env  # noqa: F401
from pendubot_env import reference as R  # noqa: N812 (the spec, read as R.step)
from pendubot_env.batch import INFO_KEYS, PendubotBatch
from pendubot_env.config import HALF_PI, V1_REWARD
from pendubot_env.env import PendubotTrackEnv, task_spec
from pendubot_env.vector import PendubotTrackVectorEnv

STATE_TOL = 1e-11
OBS_TOL = 4e-6
TERM_KEYS = ("reward_tracking", "reward_tracking_wide", "reward_posture", "reward_torque")

#: The plants and tasks every fast path is checked on.


def SLOW(*values):
    """A parameter set of the slow run (``.ci/run`` runs them with ``-m slow``): the fast
    suite keeps one case of each check."""
    return pytest.param(*values, marks=pytest.mark.slow)


PLANTS = {
    "default": {},
    "friction": {"params": {"mu1": 0.05, "mu2": 0.02, "coulomb1": 0.03, "coulomb2": 0.01}},
    "weak-motor": {"tau_max": 2.0, "exo": {"alpha": 0.7, "amplitude": 0.5}},
    "coarse": {"dt": 0.02, "substeps": 2, "episode_duration": 1.0, "init_angle_range": 0.4},
    "fine": {"dt": 0.005, "substeps": 1, "torque_weight": 0.1, "tracking_scale": 0.3},
    "v1": dict(V1_REWARD),
    "v1-other-scales": {
        **V1_REWARD,
        "posture_scale": 0.1,
        "tracking_wide_scale": 1.0,
        "tracking_weight": 0.2,
        "init_angle_range": 0.4,
    },
}


def _near_bound(x, config):
    d2 = abs(abs(x[1]) - config.q2_bound)
    d1 = abs(abs(x[0] - HALF_PI) - config.q1_bound)
    return min(d1, d2) < STATE_TOL * 10


def check_step(before, action, got, spec, where, reward_rtol=1e-9):
    """``got``: (state after, obs, reward, terms, code, truncated) of one row, ``terms`` the
    info's reward terms (tracking, tracking_wide, posture, torque).

    ``reward_rtol``: 1e-9 for a float64 reward, 1e-7 for SB3's float32 one (half an ulp)."""
    config, params, exo = spec
    ref = R.step(before, np.float64(action), config, params, exo)
    x, obs, reward, terms, code, truncated = got
    np.testing.assert_allclose(x, ref.state.x, rtol=STATE_TOL, atol=STATE_TOL, err_msg=where)
    np.testing.assert_allclose(obs, ref.observation, rtol=0, atol=OBS_TOL, err_msg=where)
    np.testing.assert_allclose(
        terms, [ref.terms[k] for k in ("tracking", "tracking_wide", "posture", "torque")],
        rtol=1e-9, atol=1e-10, err_msg=where,
    )  # fmt: skip
    np.testing.assert_allclose(reward, ref.reward, rtol=reward_rtol, atol=1e-10, err_msg=where)
    if code != int(ref.code):
        assert _near_bound(ref.state.x, config), f"{where}: code {code} != {int(ref.code)}"
    else:
        assert bool(truncated) == bool(ref.truncated), where


def check_start(u, x, w0, spec, where):
    config, _, exo = spec
    ref = R.initial(u, config, exo)
    np.testing.assert_allclose(x, ref.x, rtol=0, atol=1e-15, err_msg=where)
    np.testing.assert_allclose(w0, ref.w0, rtol=0, atol=1e-15, err_msg=where)


@pytest.mark.parametrize("plant", list(PLANTS))
def test_single_env_follows_the_reference(plant):
    kwargs = PLANTS[plant]
    spec = task_spec(**kwargs)
    env = PendubotTrackEnv(**kwargs)
    rng = np.random.default_rng(7)
    steps = resets = 0
    seed = 0
    while steps < 1500:
        gen = copy.deepcopy(env.np_random) if resets else np.random.default_rng(seed)
        obs, info = env.reset(seed=None if resets else seed)
        u = gen.random(5)
        check_start(u, info["state"], env._batch.s[4:, 0], spec, f"reset {resets}")
        resets += 1
        state = R.TaskState(info["state"], env._batch.s[4:, 0].copy(), np.int64(0))
        done = False
        while not done:
            a = rng.uniform(-1.5, 1.5)
            obs, reward, term, trunc, info = env.step(np.array([a], np.float32))
            code = R.TERMINATION_REASONS.index(info["termination_reason"])
            got = (info["state"], obs, reward, [info[k] for k in TERM_KEYS], code, trunc)
            check_step(state, np.float32(a), got, spec, f"{plant} step {steps}")
            state = R.TaskState(info["state"], state.w0, state.k + 1)
            steps += 1
            done = term or trunc
    assert resets >= 3  # the run crossed several episodes


@pytest.mark.parametrize("plant", [p if p == "default" else SLOW(p) for p in PLANTS])
def test_vector_env_follows_the_reference_through_autoresets(plant):
    kwargs = PLANTS[plant]
    spec = task_spec(**kwargs)
    n = 16
    vec = PendubotTrackVectorEnv(n, **kwargs)
    gens = [np.random.default_rng(100 + i) for i in range(n)]
    obs, info = vec.reset(seed=100)
    for i in range(n):
        check_start(gens[i].random(5), info["state"][i], vec.batch.s[4:, i], spec, f"row {i}")
    rng = np.random.default_rng(8)
    autoreset = np.zeros(n, dtype=bool)
    resets = 0
    for t in range(400):
        s_before, k_before = vec.batch.s.copy(), vec.batch.k.copy()
        a = rng.uniform(-1.5, 1.5, (n, 1)).astype(np.float32)
        obs, reward, term, trunc, info = vec.step(a)
        for i in range(n):
            if autoreset[i]:  # next-step autoreset: a start from the row's generator
                check_start(gens[i].random(5), info["state"][i], vec.batch.s[4:, i], spec,
                            f"autoreset row {i} step {t}")  # fmt: skip
                assert reward[i] == 0.0 and not term[i] and not trunc[i]
                resets += 1
                continue
            before = R.TaskState(s_before[:4, i], s_before[4:, i], k_before[i])
            code = R.TERMINATION_REASONS.index(info["termination_reason"][i])
            got = (info["state"][i], obs[i], reward[i], [info[k][i] for k in TERM_KEYS], code,
                   trunc[i])  # fmt: skip
            check_step(before, a[i, 0], got, spec, f"{plant} row {i} step {t}")
        autoreset = term | trunc
    assert resets >= 1


@pytest.mark.slow
def test_sb3_vec_env_follows_the_reference_through_same_step_resets():
    from agents.rl.vec_env import PendubotSB3VecEnv

    for plant in ("default", "coarse", "v1"):
        kwargs = PLANTS[plant]
        spec = task_spec(**kwargs)
        n = 8
        venv = PendubotSB3VecEnv(n, full_info=True, **kwargs)
        venv.seed(5)
        venv.reset()
        rng = np.random.default_rng(9)
        resets = 0
        for t in range(300):
            s_before, k_before = venv.batch.s.copy(), venv.batch.k.copy()
            gens = [copy.deepcopy(g) for g in venv.batch.generators]
            a = rng.uniform(-1.5, 1.5, (n, 1)).astype(np.float32)
            obs, reward, dones, infos = venv.step(a)
            for i in range(n):
                before = R.TaskState(s_before[:4, i], s_before[4:, i], k_before[i])
                inf = infos[i]
                last = inf["terminal_observation"] if dones[i] else obs[i]
                code = R.TERMINATION_REASONS.index(inf["termination_reason"])
                trunc = inf["TimeLimit.truncated"]
                got = (inf["state"], last, reward[i], [inf[k] for k in TERM_KEYS], code, trunc)
                check_step(before, a[i, 0], got, spec, f"{plant} row {i} step {t}", 1e-7)
                if dones[i]:  # same-step reset: the row's next start
                    check_start(gens[i].random(5), venv.batch.s[:4, i], venv.batch.s[4:, i],
                                spec, f"reset row {i} step {t}")  # fmt: skip
                    resets += 1
        assert resets >= 1, plant


@pytest.mark.parametrize(
    ("policy_name", "plant"),
    [
        ("expert", "default"),
        *(
            SLOW(policy, plant)
            for plant in ("default", "shoulder-friction", "weak-motor")
            for policy in ("expert", "linear-regulator")
            if (policy, plant) != ("expert", "default")
        ),
    ],
)
def test_batched_closed_loop_follows_the_reference(policy_name, plant):
    """Each recorded period of the driver is one reference step from the recorded state
    under the recorded torque; a frozen row stays put after its termination. (The elbow
    friction of the "friction" plant makes every row fall under these nominal-model
    controllers, so the closed loop takes friction at the shoulder only.)"""
    from agents.evaluation.batch_rollout import Segment, run_closed_loop, start_batch
    from agents.policies.registry import make_policy

    plants = {**PLANTS, "shoulder-friction": {"params": {"mu1": 0.05, "coulomb1": 0.03}}}
    kwargs = {k: v for k, v in plants[plant].items() if k in ("params", "exo", "tau_max")}
    rng = np.random.default_rng(10)
    n = 24
    x0 = np.column_stack([HALF_PI + rng.uniform(-0.4, 0.4, n), rng.uniform(-0.8, 0.8, n),
                          rng.uniform(-1, 1, (n, 2))])  # fmt: skip
    w0 = np.column_stack([np.zeros(n), np.full(n, 0.8)])
    b = start_batch(x0, w0, duration=4.0, substeps=4, **kwargs)
    spec = (b.config, b.params, b.exo)
    policy = make_policy(policy_name, tau_max=b.params.tau_max)
    res = run_closed_loop(policy, [Segment(b)], b.config.max_episode_steps)
    assert res.state is not None and res.torque is not None and res.exo_state is not None
    assert res.terminated.any() and not res.terminated.all()  # both kinds of rows
    for i in range(n):
        end = res.termination_step[i] if res.terminated[i] else res.steps
        for k in range(end):
            before = R.TaskState(res.state[i, k], w0[i], np.int64(k))
            a = res.torque[i, k] / b.params.tau_max
            ref = R.step(before, a, *spec)
            np.testing.assert_allclose(res.state[i, k + 1], ref.state.x, rtol=STATE_TOL,
                                       atol=STATE_TOL, err_msg=f"row {i} step {k}")  # fmt: skip
            np.testing.assert_allclose(res.exo_state[i, k + 1], R.exosystem(ref.state, *spec[::2]),
                                       rtol=0, atol=1e-14)  # fmt: skip
        if res.terminated[i]:
            assert (res.state[i, end:] == res.state[i, end]).all()
            assert (res.torque[i, end:] == 0.0).all()


#: A task whose steps leave the branch-free arithmetic's range (RK4 blows up): the fused
#: step recomputes them with the checked functions, as the batch does.
BLOW_UP = {"tau_max": 1e300, "dt": 0.5, "substeps": 1}


@pytest.mark.parametrize("plant", [*PLANTS, "blow-up"])
def test_single_env_equals_row_i_of_a_batch_bit_for_bit(plant, monkeypatch):
    """The single env's fused step and reset (one compiled call each) against row ``i`` of
    the vector env (the batch kernels, with next-step autoresets): every observation, reward,
    flag and info entry equal to the last bit, through resets, also for the steps that
    leave the branch-free range (the coarse and the blow-up tasks). The single env never
    takes the batch path."""
    kwargs = BLOW_UP if plant == "blow-up" else PLANTS[plant]
    n = 3
    batch_steps = []
    batch_step = PendubotBatch.step

    def counted(self, *args, **kw):
        batch_steps.append(self.num_envs)
        return batch_step(self, *args, **kw)

    monkeypatch.setattr(PendubotBatch, "step", counted)
    vec = PendubotTrackVectorEnv(n, **kwargs)
    singles = [PendubotTrackEnv(**kwargs) for _ in range(n)]
    obs_v, info_v = vec.reset(seed=40)
    for i, env in enumerate(singles):
        obs, info = env.reset(seed=40 + i)
        np.testing.assert_array_equal(obs, obs_v[i])
        np.testing.assert_array_equal(info["state"], info_v["state"][i])
    rng = np.random.default_rng(12)
    done = np.zeros(n, dtype=bool)
    resets = 0
    for t in range(400):
        a = rng.uniform(-1.5, 1.5, (n, 1)).astype(np.float32)
        obs_v, rew_v, term_v, trunc_v, info_v = vec.step(a)
        for i, env in enumerate(singles):
            if done[i]:  # the vector env's autoreset: the single env resets
                obs, info = env.reset()
                rew, term, trunc = 0.0, False, False
                resets += 1
            else:
                obs, rew, term, trunc, info = env.step(a[i])
            where = f"{plant} row {i} step {t}"
            np.testing.assert_array_equal(obs, obs_v[i], err_msg=where)
            assert (rew, term, trunc) == (rew_v[i], term_v[i], trunc_v[i]), where
            assert list(info) == list(INFO_KEYS), where
            for key in INFO_KEYS:
                np.testing.assert_array_equal(info[key], info_v[key][i], err_msg=f"{where} {key}")
        done = term_v | trunc_v
    assert resets >= 1
    assert batch_steps.count(1) == 0  # every single-env step was the fused one


@pytest.mark.parametrize("plant", ["default", "coarse"])
def test_taken_rows_step_as_they_would_have_in_their_batch(plant):
    """``PendubotBatch.take``: rows taken (in a new order) from a batch in mid-episode step on
    as the same rows of the batch they came from, to the bit, through random actions, the
    episodes that end and next-step autoresets (the generators moved with their rows)."""
    config, params, exo = task_spec(**PLANTS[plant])
    n, rows = 6, np.array([4, 1, 2])
    full = PendubotBatch(n, config, params, exo)
    full.seed_rows(np.arange(n), list(range(7, 7 + n)))
    full.reset_rows(np.arange(n))
    rng = np.random.default_rng(3)
    for _ in range(20):
        full.step(rng.uniform(-1.5, 1.5, n))
    part = full.take(rows)
    assert part.num_envs == 3
    clone = copy.deepcopy(full)  # steps on as if nothing had been taken
    resets = 0
    for t in range(300):
        a = rng.uniform(-1.5, 1.5, n)
        resetting = (clone.terminated | clone.truncated) if t else np.zeros(n, dtype=bool)
        resets += int(resetting[rows].sum())
        clone.step(a, resetting)
        part.step(a[rows], resetting[rows])
        for name in ("s", "k", "obs", "out"):
            got, want = getattr(part, name), getattr(clone, name)
            want = want[:, rows] if name in ("s", "out") else want[rows]
            np.testing.assert_array_equal(got, want, err_msg=f"{plant} step {t} {name}")
    assert resets >= 1
    for bad in ([], [0, 0], [n], [-1], [[0, 1]]):
        with pytest.raises(ValueError, match="rows"):
            full.take(np.array(bad, dtype=np.int64))


def test_frozen_rows_keep_everything_but_torque_and_reward():
    """``PendubotBatch.step(frozen=...)``: a frozen row keeps its state, step count,
    observation and outputs, with the torque, the reward and its terms 0; the other rows step
    exactly as in a batch with no row frozen; arrays handed out before are left as they were."""
    from pendubot_env._kernels import task as kernels

    config, params, exo = task_spec()
    n = 7
    a, b = (PendubotBatch(n, config, params, exo) for _ in range(2))
    for x in (a, b):
        x.seed_rows(np.arange(n), list(range(n)))
        x.reset_rows(np.arange(n))
    rng = np.random.default_rng(5)
    frozen = np.array([True, False, False, True, False, True, False])
    zeroed = [
        kernels.OUT_TORQUE,
        kernels.OUT_REWARD,
        *(r for k, r in kernels.OUT_INFO.items() if k.startswith("reward_")),
    ]
    for t in range(30):
        act = rng.uniform(-1.5, 1.5, n)
        s0, k0, obs0, out0 = a.s.copy(), a.k.copy(), a.obs, a.out
        obs_copy, out_copy = obs0.copy(), out0.copy()
        a.step(act.copy(), frozen=frozen if t >= 3 else None)
        b.step(act.copy())
        np.testing.assert_array_equal(obs0, obs_copy)  # handed-out arrays untouched
        np.testing.assert_array_equal(out0, out_copy)
        live = ~frozen if t >= 3 else np.ones(n, dtype=bool)
        np.testing.assert_array_equal(a.s[:, live], b.s[:, live])
        np.testing.assert_array_equal(a.obs[live], b.obs[live])
        np.testing.assert_array_equal(a.out[:, live], b.out[:, live])
        if t >= 3:
            np.testing.assert_array_equal(a.s[:, frozen], s0[:, frozen])
            np.testing.assert_array_equal(a.k[frozen], k0[frozen])
            np.testing.assert_array_equal(a.obs[frozen], obs_copy[frozen])
            want = out_copy[:, frozen]
            want[zeroed] = 0.0
            np.testing.assert_array_equal(a.out[:, frozen], want)

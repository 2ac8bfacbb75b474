"""``PendubotTrack-v1``'s reward: it encodes the task, and v0's reward did not change.

The expert's and a random policy's returns are checked here for v1 and v2 alike.

The trajectories compared here are built from the reference functions
(:mod:`pendubot_env.reference`), not from a policy, so each test checks the reward's
definition and cannot pass by a controller's luck. Each bound is stated with its reason.
"""

from __future__ import annotations

import hashlib
import math

import gymnasium as gym
import numpy as np
import pytest

import pendubot_env
from agents.policies.registry import make_policy
from agents.rl.vec_env import PendubotSB3VecEnv
from pendubot_env import reference as R  # noqa: N812 (the spec, read as R.step)
from pendubot_env.config import HALF_PI, V1_REWARD, TaskConfig
from pendubot_env.env import PendubotTrackEnv, task_spec
from pendubot_env.vector import PendubotTrackVectorEnv

V1 = pendubot_env.ENV_ID_V1
V2 = pendubot_env.ENV_ID_V2
TERMS = ("reward_tracking", "reward_tracking_wide", "reward_posture", "reward_torque")
#: The upper bound of each term (and -lambda, the lower bound of the torque term) on v1.
BOUNDS = {
    "reward_tracking": (0.0, V1_REWARD["tracking_weight"]),
    "reward_tracking_wide": (0.0, V1_REWARD["tracking_wide_weight"]),
    "reward_posture": (0.0, V1_REWARD["posture_weight"]),
    "reward_torque": (-V1_REWARD["torque_weight"], 0.0),
}


def _spec_v1(**kwargs):
    return task_spec(**{**V1_REWARD, **kwargs})


# ---------------------------------------------------------------- v0 is unchanged
#: sha256 of the rewards (1500 steps x 16 rows, float64) of the run below, computed with the
#: code before v1's terms existed (commit 7aa12a3). The kernel's arithmetic is fixed (explicit
#: fma, no fastmath); the only library call is ``exp``, so another libm could change a last
#: bit: then the exact-sum test below still holds.
V0_FINGERPRINT = "8f52acd9c0a8673283e436ec5b4360af42d6cefc298787539ef85e148a0f4489"


def test_v0_rewards_are_bit_identical_to_before_v1():
    vec = PendubotTrackVectorEnv(16)
    vec.reset(seed=2024)
    rng = np.random.default_rng(15)
    rewards = []
    for _ in range(1500):
        a = rng.uniform(-1.2, 1.2, (16, 1)).astype(np.float32)
        _, r, _, _, info = vec.step(a)
        rewards.append(r)
        # the new terms are exactly 0 and the reward is exactly v0's sum
        assert (info["reward_tracking_wide"] == 0.0).all()
        assert (info["reward_posture"] == 0.0).all()
        np.testing.assert_array_equal(r, info["reward_tracking"] + info["reward_torque"])
    digest = hashlib.sha256(np.array(rewards, dtype=np.float64).tobytes()).hexdigest()
    assert digest == V0_FINGERPRINT


def test_v0_and_v1_are_registered_with_their_rewards():
    assert pendubot_env.ENV_ID in gym.registry and V1 in gym.registry
    v0 = gym.make(pendubot_env.ENV_ID).unwrapped.config
    v1 = gym.make(V1).unwrapped.config
    assert v0 == TaskConfig()  # v0 is the defaults
    assert v1 == TaskConfig(**V1_REWARD)
    assert gym.spec(V1).entry_point == gym.spec(pendubot_env.ENV_ID).entry_point
    # a keyword of gym.make overrides the registration kwargs
    assert gym.make(V1, posture_weight=0.5).unwrapped.config.posture_weight == 0.5
    vec = gym.make_vec(V1, num_envs=2, vectorization_mode="vector_entry_point")
    assert vec.unwrapped.config == v1


def test_v1_maximum_step_reward_is_one():
    # on the reference (e = 0), link 2 vertical (q1 + q2 = pi/2), no torque
    config, _, exo = _spec_v1()
    w0 = np.array([0.0, 0.3])
    s = R.TaskState(np.array([HALF_PI - 0.3, 0.3, 0.0, 0.0]), w0, np.int64(0))
    terms = R.reward_terms(s, 0.0, 0, config, exo)
    assert float(sum(terms.values())) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize(
    ("field", "value", "exc"),
    [
        ("tracking_weight", -0.1, ValueError),
        ("tracking_wide_weight", math.nan, ValueError),
        ("posture_weight", "1", TypeError),
        ("tracking_wide_scale", 0.0, ValueError),
        ("posture_scale", -1.0, ValueError),
    ],
)
def test_bad_reward_fields_are_one_line_errors(field, value, exc):
    with pytest.raises(exc, match=field):
        PendubotTrackEnv(**{field: value})


# ---------------------------------------------------------------- v1 encodes the task
def test_tracking_while_falling_earns_less_than_balancing_without_tracking(
    prescribed_return, reward_trajectories
):
    """The cheat of v0 (q2 on the reference while the arm falls) against the opposite
    (link 2 vertical, the arm up, no tracking at all), both built from the reference."""
    config, _, exo = _spec_v1()
    w0 = np.array([0.0, 1.0])  # the paper's reference: amplitude 1 rad
    T = config.max_episode_steps
    traj = reward_trajectories(config, exo, w0)
    falling, balancing = traj["falling"], traj["balancing"]
    r_fall, n_fall = prescribed_return(falling, config, exo, w0)
    r_bal, n_bal = prescribed_return(balancing, config, exo, w0)
    assert n_fall <= 121 and n_bal == T  # the fall terminates, the balance does not
    assert r_fall < r_bal
    # the same holds for v1's 10-s training episodes, by a wide margin (>= 2x): the faller
    # earns at most 1 per step for 1.2 s, the balancer at least 1/3 for 10 s
    config10 = config.replace(episode_duration=10.0)
    r_bal10, _ = prescribed_return(balancing[: config10.max_episode_steps], config10, exo, w0)
    assert r_bal10 > 2 * r_fall
    # v0's bug is in the discounted return (gamma 0.99, a 1-s horizon, as long as the fall):
    # there the faller earns 70 and the balancer 0.4. v1 narrows that to 54 against 39 (the
    # faller still keeps 2/3 per step of tracking terms while it falls; the balancer starts
    # 1 rad off the reference); the solution dominates both (next test). Pinned, 1 % each:
    v0, _, exo0 = task_spec()
    got = [prescribed_return(x, c, e, w0, 0.99)[0] for c, e in ((v0, exo0), (config, exo))
           for x in (falling, balancing)]  # fmt: skip
    np.testing.assert_allclose(got, [70.06, 0.409, 53.51, 39.07], rtol=0.01)


def test_balancing_and_tracking_earns_the_most(prescribed_return, reward_trajectories):
    """The task's solution (q2 = w2, link 2 vertical) earns the maximum, 1 per step, and
    dominates both trajectories above also in discounted return (gamma 0.99, PPO's)."""
    config, _, exo = _spec_v1()
    w0 = np.array([0.0, 1.0])
    traj = reward_trajectories(config, exo, w0)
    r_solved, _ = prescribed_return(traj["solved"], config, exo, w0)
    assert r_solved == pytest.approx(config.max_episode_steps, rel=1e-12)
    for g in (1.0, 0.99):
        best = prescribed_return(traj["solved"], config, exo, w0, g)[0]
        assert best > prescribed_return(traj["falling"], config, exo, w0, g)[0]
        assert best > prescribed_return(traj["balancing"], config, exo, w0, g)[0]


def _expert_episode(seed, env_id=V1):
    env = gym.make(env_id)
    expert = make_policy("expert")  # the package's best expert, as in suite v1
    obs, _ = env.reset(seed=seed)
    state, start, done = None, True, False
    rewards, infos = [], []
    while not done:
        a, state = expert.predict(obs, state, np.array([start]), deterministic=True)
        start = False
        obs, r, term, trunc, info = env.step(a)
        rewards.append(r)
        infos.append(info)
        done = term or trunc
    return np.array(rewards), infos, term


@pytest.mark.parametrize("env_id", [V1, V2])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_expert_return_is_close_to_the_maximum(seed, env_id):
    """The maximum return of a 30-s episode is 3000 (1 per step). The expert never falls and
    earns >= 0.96 of it (v1: 0.971-0.986 measured on seeds 0-3): it loses only the
    convergence from a random start (|e| up to 1.2 rad, a reference of random phase) over its
    first seconds. Once converged (after 10 s) it earns >= 0.995 per step on average (0.9977
    measured): the narrow kernel loses 1/3 (1 - exp(-2e-4 / 0.1)) = 7e-4 at its RMS error of
    2e-4 rad, the posture term about 1e-3 at |q1 + q2 - pi/2| ~ 1e-3 rad, the torque 3e-4.
    v2's gate costs it about 1e-3 more per step: it keeps link 2 vertical to ~1e-3 rad."""
    rewards, infos, terminated = _expert_episode(seed, env_id)
    assert not terminated and len(rewards) == 3000
    assert rewards.sum() >= 0.96 * 3000
    assert rewards[1000:].mean() >= 0.995
    torque = np.array([i["reward_torque"] for i in infos])
    assert torque.mean() > -1e-3


@pytest.mark.parametrize("env_id", [V1, V2])
def test_random_policy_return_is_small(env_id):
    """Uniform random actions fall in well under a second (19-58 steps measured), so their
    return is below 2 % of the maximum 3000 (5-15 measured on v1; v2's gate only lowers it);
    the bound allows a 4x slower fall."""
    for seed in range(5):
        env = gym.make(env_id)
        env.action_space.seed(seed)
        env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, _ = env.step(env.action_space.sample())
            total += float(r)
            done = term or trunc
        assert term
        assert total < 0.02 * 3000, seed


def _check_terms(reward, info):
    for key, (lo, hi) in BOUNDS.items():
        v = np.asarray(info[key])
        assert ((v >= lo) & (v <= hi)).all(), key
    total = sum(np.asarray(info[k]) for k in TERMS)
    np.testing.assert_allclose(reward, total, rtol=0, atol=1e-15)


def test_terms_are_bounded_and_in_every_info():
    # single env: random actions (falls, terminations) and the expert (near the maximum)
    env = gym.make(V1)
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(400):
        _, r, term, trunc, info = env.step(rng.uniform(-1.5, 1.5, 1).astype(np.float32))
        _check_terms(r, info)
        if term or trunc:
            env.reset()
    rewards, infos, _ = _expert_episode(4)
    for r, info in zip(rewards, infos, strict=True):
        _check_terms(r, info)
    # vector env and SB3 VecEnv (full_info) carry the same keys
    vec = gym.make_vec(V1, num_envs=4, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    _, r, _, _, info = vec.step(np.zeros((4, 1), np.float32))
    _check_terms(r, info)
    venv = PendubotSB3VecEnv(4, full_info=True, **V1_REWARD)
    venv.reset()
    _, r, _, infos = venv.step(np.zeros((4, 1), np.float32))
    for i in range(4):
        assert set(TERMS) <= set(infos[i])
        # SB3's rewards are float32
        assert r[i] == pytest.approx(sum(infos[i][k] for k in TERMS), rel=1e-7, abs=1e-7)

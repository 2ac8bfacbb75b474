"""``PendubotTrack-v2``'s reward: v1's terms with the tracking gated by the posture kernel.

As in ``tests/test_reward_v1.py``, the trajectories are prescribed and scored by the reference
functions (:mod:`pendubot_env.reference`), so each test checks the reward's definition. The
discounted comparisons use gamma 0.99, the discount of the package's PPO set-up (a 1-s
horizon at dt = 0.01, as long as a fall). The trajectories and their returns are the
``reward_trajectories`` and ``prescribed_return`` fixtures of ``conftest.py``; the expert's
and a random policy's v2 returns are checked in ``tests/test_reward_v1.py`` for both versions.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pendubot_env
from pendubot_env import reference as R  # noqa: N812 (the spec, read as R.step)
from pendubot_env.config import HALF_PI, V1_REWARD, V2_REWARD, TaskConfig
from pendubot_env.env import PendubotTrackEnv, task_spec
from pendubot_env.vector import PendubotTrackVectorEnv

V2 = pendubot_env.ENV_ID_V2


def test_v2_is_registered_with_its_reward_and_v1_is_unchanged():
    assert V2 in gym.registry
    assert gym.make(V2).unwrapped.config == TaskConfig(**V2_REWARD)
    assert gym.make(pendubot_env.ENV_ID_V1).unwrapped.config == TaskConfig(**V1_REWARD)
    assert not TaskConfig(**V1_REWARD).posture_gate and TaskConfig(**V2_REWARD).posture_gate
    assert gym.make_vec(V2, num_envs=2, vectorization_mode="vector_entry_point").unwrapped.config \
        == TaskConfig(**V2_REWARD)  # fmt: skip


@pytest.mark.parametrize("value", [1, 1.0, "yes", None])
def test_posture_gate_must_be_a_bool(value):
    with pytest.raises(TypeError, match="posture_gate"):
        PendubotTrackEnv(posture_gate=value)


def test_gate_multiplies_only_the_tracking_terms():
    """Each term against its formula, at a state with link 2 off the vertical: the gated
    tracking terms are v1's times exp(-|p| / 0.3); the posture and torque terms are v1's."""
    v1, _, exo = task_spec(**V1_REWARD)
    v2, _, _ = task_spec(**V2_REWARD)
    w0 = np.array([0.2, 0.8])
    x = np.array([HALF_PI - 0.5, 0.45, 0.3, -0.2])  # p = -0.05
    s = R.TaskState(x, w0, np.int64(7))
    t1 = R.reward_terms(s, 0.5, 0, v1, exo)
    t2 = R.reward_terms(s, 0.5, 0, v2, exo)
    kp = np.exp(-0.05 / 0.3)
    assert float(t2["tracking"]) == pytest.approx(float(t1["tracking"]) * kp, rel=1e-14)
    assert float(t2["tracking_wide"]) == pytest.approx(float(t1["tracking_wide"]) * kp, rel=1e-14)
    assert float(t2["posture"]) == float(t1["posture"]) == pytest.approx(kp / 3, rel=1e-14)
    assert float(t2["torque"]) == float(t1["torque"]) == pytest.approx(-0.01 / 3 * 0.25)


def test_tracking_while_falling_earns_less_than_balancing_even_discounted(
    prescribed_return, reward_trajectories
):
    """v1 ranks the tracking fall above the balance in discounted return (53.5 against 39.1,
    pinned in tests/test_reward_v1.py); v2 ranks it below, by at least 1.5x, undiscounted
    and for gamma 0.99 and 0.995 alike (measured: 40 vs 1419, 20.4 vs 39.1, 28.5 vs 84.2).
    The fall keeps only what its posture kernel leaves: link 2 starts 1 rad off the vertical
    (q2 = w2 = 1 with q1 = pi/2) and passes through it once, 0.76 s into the fall."""
    config, _, exo = task_spec(**V2_REWARD)
    w0 = np.array([0.0, 1.0])
    traj = reward_trajectories(config, exo, w0)
    for gamma in (1.0, 0.99, 0.995):
        r_fall, n_fall = prescribed_return(traj["falling"], config, exo, w0, gamma)
        r_bal, n_bal = prescribed_return(traj["balancing"], config, exo, w0, gamma)
        assert n_fall <= 121 and n_bal == config.max_episode_steps
        assert 1.5 * r_fall < r_bal, gamma
    # pinned (1 %): v2's discounted fall and balance (v1: 53.51 and 39.07)
    got = [prescribed_return(traj[k], config, exo, w0, 0.99)[0] for k in ("falling", "balancing")]
    np.testing.assert_allclose(got, [20.41, 39.07], rtol=0.01)


def test_solution_earns_the_most_for_every_discount(prescribed_return, reward_trajectories):
    config, _, exo = task_spec(**V2_REWARD)
    w0 = np.array([0.0, 1.0])
    traj = reward_trajectories(config, exo, w0)
    assert prescribed_return(traj["solved"], config, exo, w0)[0] == pytest.approx(
        config.max_episode_steps, rel=1e-12
    )  # 1 per step: both kernels and the gate at 1, no torque
    for g in (1.0, 0.99, 0.995):
        best = prescribed_return(traj["solved"], config, exo, w0, g)[0]
        for other in ("falling", "balancing"):
            assert best > prescribed_return(traj[other], config, exo, w0, g)[0]


def test_kernel_follows_the_reference_on_v2_with_random_actions():
    """The vector env's reward terms on v2 against reference.step, 400 steps of 16 rows with
    autoresets (the other fast paths share the kernel: tests/test_reference.py). Tolerance
    1e-9 relative (tests/test_reference.py's reward tolerance: ulp-level differences of the
    fused products and the integration, amplified by at most exp's slope 1/0.1)."""
    vec = PendubotTrackVectorEnv(16, **V2_REWARD)
    vec.reset(seed=5)
    config, params, exo = vec.config, vec.params, vec.exo
    rng = np.random.default_rng(3)
    for _ in range(400):
        a = rng.uniform(-1, 1, (16, 1)).astype(np.float32)
        s_before, k_before = vec.batch.s.copy(), vec.batch.k.copy()
        _, r, _, _, info = vec.step(a)
        live = info["time"] > 0  # rows that stepped (an autoreset row reports time 0)
        if not live.any():
            continue
        ref = R.step(R.TaskState(s_before[:4].T[live], s_before[4:].T[live], k_before[live]),
                     a[live, 0], config, params, exo)  # fmt: skip
        np.testing.assert_allclose(r[live], ref.reward, rtol=1e-9, atol=1e-10)
        for key in ("tracking", "tracking_wide", "posture", "torque"):
            np.testing.assert_allclose(info[f"reward_{key}"][live], ref.terms[key], rtol=1e-9,
                                       atol=1e-10)  # fmt: skip


@pytest.mark.slow  # two 30-s episodes step by step and the shipped model's torch: 10-20 s
def test_the_reward_pays_the_expert_more_than_the_shipped_ppo_on_the_papers_start():
    """The check made before tuning the learner for precision (benchmarks/reward_ranking.py):
    over the steady state the expert, 100x more precise, earns more reward per step than the
    shipped PPO; a step earns at most 1 (the three positive terms weigh 1/3 each)."""
    from benchmarks.reward_ranking import score

    expert, ppo = score("expert"), score("shipped:ppo")
    assert expert["steps"] == ppo["steps"] == 2000  # 20 s at dt = 0.01, neither fell
    assert expert["rms_error"] < 1e-3 < 1e-2 < ppo["rms_error"]
    assert ppo["mean_reward"] < expert["mean_reward"] <= 1.0

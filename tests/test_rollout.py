import gymnasium as gym
import numpy as np
import pytest

import pendubot_env  # noqa: F401
from agents.evaluation.rollout import rollout


class ConstantPolicy:
    """A policy with the SB3 predict signature that counts its episode starts."""

    def __init__(self, a):
        self.a = a
        self.starts = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        assert observation.shape == (1, 6) and observation.dtype == np.float32
        self.starts += int(np.sum(episode_start))
        return np.full((1, 1), self.a, np.float32), state


def test_rollout_records_what_the_env_did():
    env = gym.make("PendubotTrack-v0")
    pol = ConstantPolicy(0.0)
    tr = rollout(env, pol, seed=0, options={"state": (np.pi / 2, 0.05, 0, 0), "exo_state": (0, 1)})
    assert tr.terminated and tr.termination_reason in ("q1_bound", "q2_bound")
    T = len(tr.torque)
    assert (
        tr.state.shape == (T + 1, 4)
        and tr.exo_state.shape == (T + 1, 2)
        and tr.time.shape == (T + 1,)
    )
    np.testing.assert_array_equal(tr.state[0], [np.pi / 2, 0.05, 0, 0])
    np.testing.assert_allclose(tr.time, 0.01 * np.arange(T + 1))
    assert pol.starts == 1  # episode_start is True on the first call only
    np.testing.assert_array_equal(tr.torque, 0.0)


def test_rollout_max_steps_and_validation():
    env = gym.make("PendubotTrack-v0")
    tr = rollout(env, ConstantPolicy(0.1), seed=1, max_steps=5)
    assert len(tr.torque) == 5 and not tr.terminated and not tr.truncated
    np.testing.assert_allclose(tr.torque, 0.4, rtol=1e-6)  # float32 action 0.1 * tau_max 4
    with pytest.raises(ValueError, match="max_steps"):
        rollout(env, ConstantPolicy(0.0), max_steps=0)

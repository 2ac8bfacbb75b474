"""Shared fixtures. SDL uses its dummy drivers so that rendering tests need no display.

``prescribed_return`` and ``reward_trajectories`` serve the reward tests of every env version
(``tests/test_reward_v1.py``, ``tests/test_reward_v2.py``): trajectories built and scored by
the reference functions, not by a policy.
"""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from pendubot_env import PendubotParams
from pendubot_env import reference as R  # noqa: N812 (the spec, read as R.step)
from pendubot_env.config import HALF_PI

# Property-based tests: "default" keeps CI short; HYPOTHESIS_PROFILE=thorough runs 25x more
# examples per property (for a search before a release, not for CI).
settings.register_profile(
    "default", max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "thorough", max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture
def params() -> PendubotParams:
    return PendubotParams()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def _prescribed_return(states, config, exo, w0, gamma=1.0):
    """The return (and length) of a prescribed trajectory ``states`` (T, 4) under zero torque,
    step 1 on, with its termination by :func:`reference.termination`: the episode ends at the
    first terminal state, whose reward is the last one counted."""
    total = 0.0
    for k, x in enumerate(states, start=1):
        s = R.TaskState(x, w0, np.int64(k))
        code = R.termination(x, True, config)
        terms = R.reward_terms(s, 0.0, code, config, exo)
        total += gamma ** (k - 1) * float(sum(terms.values()))
        if code:
            break
    return total, k


def _reward_trajectories(config, exo, w0):
    """Three trajectories of ``config.max_episode_steps`` states from the reference ``w0``:

    * ``falling``: v0's cheat, ``q2 = w2`` exactly while ``q1`` falls from pi/2 to 0 in 1.2 s
      (the slowest fall seen in issue 15);
    * ``balancing``: the arm up, link 2 vertical, ``q2 = 0`` (no tracking: ``|e| = |w2|``);
    * ``solved``: the task's solution, ``q2 = w2`` with link 2 vertical.
    """
    T = config.max_episode_steps
    ks = np.arange(1, T + 1)
    w2 = R.exosystem(R.TaskState(np.zeros((T, 4)), np.tile(w0, (T, 1)), ks), config, exo)[:, 1]
    t = ks * config.dt
    zeros = np.zeros(T)
    return {
        "falling": np.column_stack(
            [HALF_PI * np.clip(1.0 - t / 1.2, -0.1, None), w2, zeros, zeros]
        ),
        "balancing": np.column_stack([np.full(T, HALF_PI), zeros, zeros, zeros]),
        "solved": np.column_stack([HALF_PI - w2, w2, zeros, zeros]),
    }


@pytest.fixture
def prescribed_return():
    return _prescribed_return


@pytest.fixture
def reward_trajectories():
    return _reward_trajectories

"""Shared fixtures. SDL uses its dummy drivers so that rendering tests need no display.

``prescribed_return`` and ``reward_trajectories`` serve the reward tests of every env version
(``tests/test_reward_v1.py``, ``tests/test_reward_v2.py``): trajectories built and scored by
the reference functions, not by a policy (:mod:`pendubot_env.reward_trajectories`, which the
return tables of ``docs/rl.md`` are generated from too).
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
from pendubot_env.reward_trajectories import prescribed_return as _prescribed_return
from pendubot_env.reward_trajectories import reward_trajectories as _reward_trajectories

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


@pytest.fixture
def prescribed_return():
    return _prescribed_return


@pytest.fixture
def reward_trajectories():
    return _reward_trajectories

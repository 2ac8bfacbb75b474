"""Shared fixtures. SDL uses its dummy drivers so that rendering tests need no display."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest

from pendubot_env import PendubotParams


@pytest.fixture
def params() -> PendubotParams:
    return PendubotParams()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)

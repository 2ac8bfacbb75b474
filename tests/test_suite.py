"""The versioned benchmark suite (agents.evaluation.suite)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.evaluation.suite import SUITE_VERSION, Condition, Suite, default_suite, quick_suite
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.params import ExosystemParams, PendubotParams


def test_default_suite_shape() -> None:
    s = default_suite()
    assert s.version == SUITE_VERSION
    assert (s.duration, s.dt) == (20.0, 0.01)
    cats = [c.category for c in s.conditions]
    assert (cats.count("nominal"), cats.count("reference"), cats.count("plant")) == (17, 32, 40)
    groups = s.groups()
    assert len(groups) == 1 + 4 + 5
    # every start is inside the env's non-terminal region
    x0 = np.array([c.x0 for c in s.conditions])
    assert np.all(np.abs(x0[:, 1]) < np.pi / 2)
    assert np.all(np.abs(x0[:, 0] - np.pi / 2) < np.pi / 2)


def test_suite_is_deterministic_and_serialisable() -> None:
    a, b = default_suite(), default_suite()
    assert a == b
    d = json.loads(json.dumps(a.to_dict()))
    assert d["suite_version"] == SUITE_VERSION
    assert d["env_id"] == "PendubotTrack-v0"
    assert len(d["conditions"]) == len(a.conditions)


def test_starts_are_the_envs_own_resets() -> None:
    """A seeded condition starts where PendubotTrack-v0 resets with that seed."""
    s = default_suite()
    c = next(c for c in s.conditions if c.name == "alpha-0.6/seed2003")
    env = PendubotTrackEnv(exo=ExosystemParams(alpha=0.6))
    _, info = env.reset(seed=2003)
    np.testing.assert_array_equal(c.x0, info["state"])
    np.testing.assert_array_equal(c.w0, info["exo_state"])
    assert c.alpha == 0.6
    amp = next(c for c in s.conditions if c.group == "amplitude-1.3")
    assert np.hypot(*amp.w0) == pytest.approx(1.3, rel=1e-12)


def test_perturbed_plants_differ_only_where_declared() -> None:
    s = default_suite()
    nominal = PendubotParams()
    changes = {c.group: c.to_dict()["plant_changes"] for c in s.conditions if c.category == "plant"}
    assert changes["masses+20%"] == {"m1": 1.2 * nominal.m1, "m2": 1.2 * nominal.m2}
    assert changes["friction-0.01"] == {"mu1": 0.01, "mu2": 0.01}
    assert set(changes["inertias+50%"]) == {"I1", "I2"}
    for c in s.conditions:
        if c.category != "plant":
            assert c.plant == nominal


def test_quick_suite_takes_one_condition_per_group() -> None:
    q = quick_suite()
    assert q.version == f"{SUITE_VERSION}-quick"
    assert len(q.conditions) == len(default_suite().groups())


def test_suite_validation() -> None:
    c = Condition("a", "nominal", "g", (1.3, 0.2, 0.0, 0.0), (0.0, 1.0), 0.3)
    with pytest.raises(ValueError, match="unique"):
        Suite("x", 1.0, 0.01, (c, c))
    with pytest.raises(ValueError, match="at least one"):
        Suite("x", 1.0, 0.01, ())
    with pytest.raises(ValueError, match="duration"):
        Suite("x", 0.0, 0.01, (c,))
    d = Condition("b", "nominal", "g", (1.3, 0.2, 0.0, 0.0), (0.0, 1.0), 0.6)
    with pytest.raises(ValueError, match="mixes"):
        Suite("x", 1.0, 0.01, (c, d)).groups()

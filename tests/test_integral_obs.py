"""The error-integral observation: one env's wrapper, the VecEnv wrapper, and the formula."""

from __future__ import annotations

import math

import numpy as np
import pytest
from history_pipeline import assert_lockstep
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.policies.integral_obs import ErrorIntegralObservation, VecErrorIntegral
from agents.rl.vec_env import PendubotSB3VecEnv
from pendubot_env.config import V2_REWARD
from pendubot_env.env import PendubotTrackEnv

SHORT = {"episode_duration": 0.3, **V2_REWARD}  # 30 steps: several autoresets per run


def test_the_integral_follows_its_formula_along_an_episode():
    """A hand-written loop over the inner env's raw observations (math.exp, float64):
    I_0 = 0, I_k = clip(lambda I_(k-1) + dt (q2 - w2)); the wrapper's component equals it up
    to the float32 rounding of the observation (relative 1e-7, absolute 1e-9)."""
    leak, clip = 0.05, 0.02  # short leak and a tight clip, so that both act within 30 steps
    env = ErrorIntegralObservation(PendubotTrackEnv(**SHORT), leak_time=leak, clip=clip)
    plain = PendubotTrackEnv(**SHORT)  # the same env unwrapped, same seed and actions
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs[:6], plain.reset(seed=3)[0])
    assert obs.shape == (7,) and obs[6] == 0.0 and env.observation_space.contains(obs)
    rng = np.random.default_rng(0)
    acc, clipped = 0.0, False
    for _ in range(29):
        a = rng.uniform(-1, 1, 1).astype(np.float32)
        obs, _, term, trunc, _ = env.step(a)
        raw = plain.step(a)[0]
        np.testing.assert_array_equal(obs[:6], raw)  # passed through unchanged
        e = float(raw[1]) - float(raw[5])
        acc = min(max(math.exp(-0.01 / leak) * acc + 0.01 * e, -clip), clip)
        clipped |= abs(acc) == clip
        assert obs[6] == pytest.approx(acc, rel=1e-7, abs=1e-9)
        assert env.observation_space.contains(obs)
        if term or trunc:
            break
    assert clipped  # the clip was reached in this run (else the test would not check it)


def test_without_a_leak_the_integral_is_the_running_sum_of_the_error():
    """``leak_time=None``: ``I_k = clip(I_(k-1) + dt e_k)`` with a factor of exactly 1, the
    hand-written running sum (float64, the same tolerance as above) over the 29 steps of a
    30-step episode before its truncation, whose errors all have one sign, where a 0.05-s
    leak loses most of it (so the two are told apart: the leaky integral stays below half
    the sum)."""
    clip = 10.0  # far above the sum: the clip does not act here
    env = ErrorIntegralObservation(PendubotTrackEnv(**SHORT), leak_time=None, clip=clip)
    leaky = ErrorIntegralObservation(PendubotTrackEnv(**SHORT), leak_time=0.05, clip=clip)
    assert env.decay == 1.0 and env.leak_time is None
    obs, _ = env.reset(seed=3, options={"state": (1.5, 0.1, 0.0, 0.0), "exo_state": (0.0, -0.2)})
    leaky.reset(seed=3, options={"state": (1.5, 0.1, 0.0, 0.0), "exo_state": (0.0, -0.2)})
    acc = 0.0
    for _ in range(29):
        a = np.zeros(1, np.float32)
        obs, _, term, trunc, _ = env.step(a)
        lobs = leaky.step(a)[0]
        e = float(obs[1]) - float(obs[5])
        assert e > 0.0  # one sign: the sum only grows
        acc += 0.01 * e
        assert obs[6] == pytest.approx(acc, rel=1e-7, abs=1e-9)
        assert not (term or trunc)
    assert 0.0 < lobs[6] < 0.5 * obs[6]


def test_vector_wrapper_equals_single_wrappers_with_autoresets():
    """A DummyVecEnv of single-env wrappers and the wrapped batched VecEnv, same seeds, same
    random actions, 100 steps with 30-step episodes: observations, terminal observations
    (with the finished episode's integral) and rewards agree bit for bit, and a reset row's
    integral is 0."""
    n = 3
    kw = {"leak_time": 0.2, "clip": 0.5}
    single = DummyVecEnv([lambda: ErrorIntegralObservation(PendubotTrackEnv(**SHORT), **kw)
                          for _ in range(n)])  # fmt: skip
    batched = VecErrorIntegral(PendubotSB3VecEnv(n, **SHORT), **kw)
    single.seed(11)
    batched.seed(11)
    ends = 0
    for obs, dones, infos in assert_lockstep(single, batched, np.random.default_rng(1), 100):
        for i in np.flatnonzero(dones):
            ends += 1
            assert infos[i]["terminal_observation"].shape == (7,)
            assert obs[i, 6] == 0.0
    assert ends >= 3 * n  # every row reset at least three times


def test_bad_arguments_are_clear_errors():
    with pytest.raises(ValueError, match="leak_time"):
        ErrorIntegralObservation(PendubotTrackEnv(), leak_time=0.0)
    with pytest.raises(ValueError, match="or None for no leak, got inf"):
        VecErrorIntegral(PendubotSB3VecEnv(2), leak_time=math.inf)
    with pytest.raises(TypeError, match="leak_time must be a real number or None, got str"):
        ErrorIntegralObservation(PendubotTrackEnv(), leak_time="5")
    with pytest.raises(ValueError, match="clip"):
        VecErrorIntegral(PendubotSB3VecEnv(2), clip=-1.0)

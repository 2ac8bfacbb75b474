"""Hardening of the public API: bad input is a documented error, never a NaN downstream.

Property-based (hypothesis) tests of ``PendubotTrack-v0``: random valid and invalid actions,
reset options and parameter sets. The contract checked everywhere: the call either works
(and then every observation and reward is finite and inside the spaces) or raises
``ValueError``/``TypeError`` with a message naming the argument; after an error the env can be
reset and used again, and an error raised by ``step`` or ``reset`` changes nothing.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pendubot_env import ExosystemParams, PendubotParams, PendubotTrackEnv
from pendubot_env.validation import check_mapping, check_seed

FIELDS = tuple(f.name for f in dataclasses.fields(PendubotParams))
# Few examples per property: each builds an env (about 1 ms) and steps it; the properties are
# cheap to state broadly, so 60-100 draws cover the strategies' corners (hypothesis shrinks
# towards them first).
# examples per property: the profile loaded in conftest.py (80, or 2000 with
# HYPOTHESIS_PROFILE=thorough)
SETTINGS = settings()

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
finite_float = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)


def _assert_finite_step(out, env):
    obs, reward, terminated, truncated, info = out
    assert obs.dtype == np.float32 and obs.shape == (6,)
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert math.isfinite(float(reward))
    assert isinstance(terminated, bool) and isinstance(truncated, bool)
    assert info["termination_reason"] in ("", "q2_bound", "q1_bound", "non_finite")
    assert terminated == (info["termination_reason"] != "")


# ------------------------------------------------------------------ actions
actions = st.one_of(
    st.builds(lambda v: np.array([v], dtype=np.float32), st.floats(width=32)),
    st.builds(lambda v: np.array([v]), any_float),
    st.lists(any_float, min_size=0, max_size=3).map(np.array),
    st.builds(lambda v: np.full((1, 1), v), finite_float),
    any_float,
    st.text(max_size=3),
    st.none(),
)


@SETTINGS
@given(action=actions)
def test_random_actions_work_or_raise_value_error_and_change_nothing(action):
    env = PendubotTrackEnv()
    env.reset(seed=1)
    before = (env.state, env.exo_state, env.time)
    try:
        out = env.step(action)
    except ValueError as err:
        assert "action" in str(err)
        after = (env.state, env.exo_state, env.time)
        for b, a in zip(before, after, strict=True):
            np.testing.assert_array_equal(b, a)
        # still usable without a reset
        _assert_finite_step(env.step(np.zeros(1, dtype=np.float32)), env)
    else:
        _assert_finite_step(out, env)
        arr = np.asarray(action, dtype=np.float64).reshape(-1)
        assert out[-1]["torque"] == pytest.approx(4.0 * np.clip(arr[0], -1.0, 1.0))


@SETTINGS
@given(values=st.lists(finite_float, min_size=1, max_size=40))
def test_any_finite_action_sequence_keeps_obs_and_reward_finite(values):
    env = PendubotTrackEnv()
    env.reset(seed=2)
    for v in values:
        out = env.step(np.array([v], dtype=np.float64))
        _assert_finite_step(out, env)
        if out[2] or out[3]:
            env.reset()


# --------------------------------------------------------- parameter sets
param_values = st.one_of(
    st.floats(min_value=1e-3, max_value=10.0),  # plausible
    any_float,  # anything, including NaN, inf, 0 and negatives
    st.integers(-3, 3),
    st.sampled_from(["1.0", None, True, [1.0]]),
)
param_dicts = st.dictionaries(st.sampled_from(FIELDS), param_values, max_size=5)


@SETTINGS
@given(fields=param_dicts, n_steps=st.integers(1, 30))
def test_random_parameter_sets_build_a_working_env_or_raise(fields, n_steps):
    try:
        params = PendubotParams(**fields)
    except (TypeError, ValueError) as err:
        assert any(name in str(err) for name in fields), str(err)
        return
    env = PendubotTrackEnv(params=params)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(n_steps):
        out = env.step(rng.uniform(-1, 1, size=1).astype(np.float32))
        _assert_finite_step(out, env)
        if out[2] or out[3]:
            break


@pytest.mark.parametrize(
    ("fields", "exc", "match"),
    [
        ({"m1": 0.0}, ValueError, "m1 must be > 0"),
        ({"I2": -1e-4}, ValueError, "I2 must be > 0"),
        ({"l2": 0.0}, ValueError, "l2 must be > 0"),
        ({"lc2": 0.5}, ValueError, r"lc2 must be in \[0, l2\]"),
        ({"mu2": math.nan}, ValueError, "mu2 must be finite"),
        ({"mass": 1.0}, ValueError, r"unknown key\(s\) \['mass'\]"),
        ({1: 1.0}, TypeError, "keys must be strings"),
        ({"g": "9.81"}, TypeError, "g must be a real number"),
    ],
)
def test_params_dict_errors_name_the_argument_and_the_field(fields, exc, match):
    with pytest.raises(exc, match=match) as info:
        PendubotTrackEnv(params=fields)
    assert str(info.value).startswith("params")


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"dt": 0.0}, ValueError, "dt must be finite and > 0"),
        ({"dt": -0.01}, ValueError, "dt must be finite and > 0"),
        ({"dt": math.inf}, ValueError, "dt must be finite"),
        ({"dt": "0.01"}, TypeError, "dt must be a real number"),
        ({"substeps": 0}, ValueError, "substeps must be an integer >= 1"),
        ({"substeps": 2.0}, TypeError, "substeps must be an integer"),
        ({"tau_max": 0.0}, ValueError, "tau_max must be finite and > 0"),
        ({"tau_max": math.nan}, ValueError, "tau_max must be finite"),
        ({"episode_duration": -1.0}, ValueError, "episode_duration"),
        ({"tracking_scale": 0.0}, ValueError, "tracking_scale"),
        ({"torque_weight": -1.0}, ValueError, "torque_weight"),
        ({"init_angle_range": 2.0}, ValueError, "init_angle_range"),
        ({"phase_range": (1.0, 0.0)}, ValueError, "phase_range"),
        ({"phase_range": (0.0, math.nan)}, ValueError, "phase_range"),
        ({"phase_range": 1.0}, TypeError, "phase_range"),
        ({"q1_bound": 4.0}, ValueError, "q1_bound"),
        ({"q2_bound": 2.0}, ValueError, "q2_bound"),
        ({"exo": {"alpha": 0.0}}, ValueError, "alpha must be > 0"),
        ({"exo": {"omega": 1.0}}, ValueError, r"exo: .*unknown key"),
        ({"exo": 0.3}, TypeError, "exo must be an ExosystemParams"),
        ({"params": [1.0]}, TypeError, "params must be a PendubotParams"),
        ({"render_mode": "ascii"}, ValueError, "render_mode"),
    ],
)
def test_constructor_errors_name_the_argument(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        PendubotTrackEnv(**kwargs)


# ------------------------------------------------------------------ reset options
option_values = st.one_of(
    st.none(),
    st.lists(any_float, min_size=0, max_size=5),
    st.lists(st.floats(-0.3, 0.3), min_size=2, max_size=4),
    st.builds(
        lambda a: [math.pi / 2 + a[0], a[1], 0.0, 0.0],
        st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    ),
    st.builds(lambda alpha: {"alpha": alpha}, any_float),
    st.builds(lambda m2: {"m2": m2}, any_float),
    st.sampled_from([PendubotParams(m2=0.5), ExosystemParams(alpha=1.0), "x", 3]),
)
options = st.one_of(
    st.none(),
    st.dictionaries(
        st.sampled_from(["state", "exo_state", "params", "exo", "reset_mask", "State", ""]),
        option_values,
        max_size=4,
    ),
    st.sampled_from([[("state", None)], "state", 1]),
)


@SETTINGS
@given(opts=options, seed=st.one_of(st.none(), st.integers(-5, 2**64), st.just(1.5)))
def test_random_reset_options_work_or_raise_and_a_failed_reset_changes_nothing(opts, seed):
    env = PendubotTrackEnv()
    env.reset(seed=7)
    env.step(np.array([0.3], dtype=np.float32))
    before = (env.state, env.exo_state, env.time, env.np_random.bit_generator.state)
    try:
        obs, info = env.reset(seed=seed, options=opts)
    except (TypeError, ValueError) as err:
        assert any(w in str(err) for w in ("options", "seed", "state", "alpha", "m2", "params"))
        after = (env.state, env.exo_state, env.time, env.np_random.bit_generator.state)
        np.testing.assert_array_equal(before[0], after[0])
        np.testing.assert_array_equal(before[1], after[1])
        assert before[2] == after[2] and before[3] == after[3]
        # the episode that was running goes on, and a plain reset works
        _assert_finite_step(env.step(np.array([0.3], dtype=np.float32)), env)
        env.reset(seed=0)
        _assert_finite_step(env.step(np.zeros(1, dtype=np.float32)), env)
    else:
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        assert info["time"] == 0.0
        for _ in range(5):
            out = env.step(np.array([0.1], dtype=np.float32))
            _assert_finite_step(out, env)
            if out[2] or out[3]:
                break


def test_params_and_exo_options_last_one_episode():
    env = PendubotTrackEnv()
    heavy = PendubotParams().scaled(m2=1.5, tau_max=0.5)
    env.reset(seed=0, options={"params": heavy, "exo": {"alpha": 1.0, "amplitude": 0.5}})
    assert env.episode_params == heavy and env.tau_max == pytest.approx(2.0)
    assert env.episode_exo == ExosystemParams(alpha=1.0, amplitude=0.5)
    # the random start uses the episode's amplitude
    assert np.hypot(*env.exo_state) == pytest.approx(0.5, rel=1e-12)
    info = env.step(np.ones(1, dtype=np.float32))[-1]
    assert info["torque"] == pytest.approx(2.0)  # tau_max of the episode
    env.reset(seed=0)
    assert env.episode_params == PendubotParams() and env.tau_max == 4.0
    assert np.hypot(*env.exo_state) == pytest.approx(1.0, rel=1e-12)


def test_params_option_changes_the_dynamics_like_the_constructor():
    heavy = PendubotParams(m2=0.5, mu1=0.02, coulomb2=0.01)
    opts = {"state": (1.4, 0.1, 0.2, -0.1), "exo_state": (0.0, 1.0)}
    a = PendubotTrackEnv(params=heavy)
    b = PendubotTrackEnv()
    a.reset(seed=0, options=opts)
    b.reset(seed=0, options={**opts, "params": heavy.to_dict()})
    for v in 0.3 * np.sin(np.arange(100) / 7.0):
        oa = a.step(np.array([v], dtype=np.float32))
        ob = b.step(np.array([v], dtype=np.float32))
        np.testing.assert_array_equal(oa[0], ob[0])
        assert oa[1:4] == ob[1:4]
        if oa[2]:
            break
    # and differently from the nominal plant
    c = PendubotTrackEnv()
    c.reset(seed=0, options=opts)
    c.step(np.zeros(1, dtype=np.float32))
    b.reset(seed=0, options={**opts, "params": heavy})
    assert not np.array_equal(b.step(np.zeros(1, dtype=np.float32))[0], c.state)


# ------------------------------------------------------------------ blow-ups
@pytest.mark.parametrize("tau_max", [1e10, 1e100, 1e308])
def test_numerical_blow_up_terminates_with_a_reason_and_finite_output(tau_max):
    env = PendubotTrackEnv(tau_max=tau_max)
    obs0, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.ones(1, dtype=np.float32))
    assert terminated and not truncated
    assert info["termination_reason"] == "non_finite"
    assert np.all(np.isfinite(obs)) and math.isfinite(reward)
    np.testing.assert_array_equal(obs[:4], obs0[:4])  # the last finite state is repeated
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, dtype=np.float32))
    env.reset(seed=0)  # and the env is usable again
    _assert_finite_step(env.step(np.zeros(1, dtype=np.float32)), env)


# ------------------------------------------------------------------ configs
def test_from_dict_round_trips_and_rejects_truncated_or_foreign_data():
    p = PendubotParams(m2=0.4, mu1=0.01)
    assert PendubotParams.from_dict(p.to_dict()) == p
    truncated = dict(list(p.to_dict().items())[:5])
    with pytest.raises(ValueError, match=r"missing key\(s\)"):
        PendubotParams.from_dict(truncated)
    partial = PendubotParams.from_dict(truncated, complete=False)
    assert partial.m2 == 0.4 and partial.mu1 == 0.0  # mu1 was cut off: its default
    with pytest.raises(TypeError, match="must be a dict"):
        PendubotParams.from_dict([("m1", 1.0)])
    with pytest.raises(ValueError, match="unknown key"):
        PendubotParams.from_dict({**p.to_dict(), "version": 2})
    e = ExosystemParams(alpha=0.7)
    assert ExosystemParams.from_dict(e.to_dict()) == e
    assert e.replace(amplitude=0.5) == ExosystemParams(alpha=0.7, amplitude=0.5)
    with pytest.raises(ValueError, match="unknown key"):
        e.replace(omega=1.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"substeps": 10**9}, r"substeps must be an integer in \[1, 1000\]"),
        ({"substeps": 1001}, r"substeps must be an integer in \[1, 1000\]"),
        ({"episode_duration": 1e300}, r"episode_duration must be in \(0, 3600\] s"),
        ({"episode_duration": 3600.5}, r"episode_duration must be in \(0, 3600\] s"),
    ],
)
def test_substeps_and_episode_duration_have_upper_bounds(kwargs, match):
    # before: one step() with 10**9 substeps ran for minutes (Ctrl-C could not stop it),
    # and an episode of 1e300 s never truncated
    with pytest.raises(ValueError, match=match):
        gym.make("PendubotTrack-v0", **kwargs)
    env = gym.make("PendubotTrack-v0", substeps=1000, episode_duration=3600.0)
    assert env.unwrapped.max_episode_steps == 360_000


def test_validation_helpers():
    assert check_seed(None) is None and check_seed(np.int64(3)) == 3
    with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
        check_seed(-1)
    with pytest.raises(TypeError, match="seed"):
        check_seed(1.0)
    assert check_mapping({"a": 1}, "x", ("a", "b")) == {"a": 1}
    with pytest.raises(ValueError, match=r"missing key\(s\) \['b'\]"):
        check_mapping({"a": 1}, "x", ("a", "b"), complete=True)


def test_a_partial_params_dict_keeps_the_env_plant_fields_it_does_not_name():
    """Regression: the missing fields of options['params'] came from the paper's defaults,
    so a constructor tau_max of 2 N m became 4 N m in that episode, and a constructor
    m1 = 1.5, mu1 = 0.05 became the paper's 0.829 and 0."""
    env = gym.make("PendubotTrack-v0", tau_max=2.0).unwrapped
    env.reset(seed=0, options={"params": {"m2": 0.5}})
    assert env.episode_params.tau_max == 2.0 and env.episode_params.m2 == 0.5
    info = env.step(np.ones(1, dtype=np.float32))[-1]
    assert info["torque"] == pytest.approx(2.0)
    env = PendubotTrackEnv(params=PendubotParams(m1=1.5, mu1=0.05))
    env.reset(seed=0, options={"params": {"m2": 0.5}})
    p = env.episode_params
    assert (p.m1, p.mu1, p.m2) == (1.5, 0.05, 0.5)
    env.reset(seed=0, options={"exo": {"amplitude": 0.5}})
    assert env.episode_exo == env.exo.replace(amplitude=0.5)
    exo_env = PendubotTrackEnv(exo={"alpha": 0.7})
    exo_env.reset(seed=0, options={"exo": {"amplitude": 0.5}})
    assert (exo_env.episode_exo.alpha, exo_env.episode_exo.amplitude) == (0.7, 0.5)

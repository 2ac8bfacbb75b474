"""The perturbation wrappers: each does what its docstring says, and nothing at level zero."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from pendubot_env import ExosystemParams, PendubotParams, PendubotTrackEnv
from pendubot_env.wrappers import (
    ActuatorLag,
    ActuatorLagProcess,
    DomainRandomization,
    InputDelay,
    InputDelayProcess,
    ObservationNoise,
    ReferenceVariation,
    TorqueNoise,
    TorquePulses,
)

PAPER = {"state": (1.3, 0.2, 0.0, 0.0), "exo_state": (0.0, 1.0)}
ACTIONS = 0.4 * np.sin(np.arange(300) / 9.0)  # smooth, below saturation
#: Open loop the upright arm falls within a second; without gravity and with large inertias
#: (1 kg m^2: ACTIONS move it by milliradians) it stays in the non-terminal region for
#: minutes, so that long open-loop runs are possible.
WEIGHTLESS = PendubotParams(g=0.0, I1=1.0, I2=1.0)


def make_env(**kwargs):
    return PendubotTrackEnv(params=WEIGHTLESS, **kwargs)


def run(env, actions=ACTIONS, seed=0, options=PAPER):
    """Step through ``actions`` (asserting no episode end); return obs, torques, states."""
    obs, info = env.reset(seed=seed, options=options)
    out = {"obs": [obs], "torque": [], "state": [info["state"]], "info": [info]}
    for a in actions:
        obs, _, terminated, truncated, info = env.step(np.array([a], dtype=np.float32))
        out["obs"].append(obs)
        out["torque"].append(info["torque"])
        out["state"].append(info["state"])
        out["info"].append(info)
        assert not (terminated or truncated)
    return {k: (np.array(v) if k != "info" else v) for k, v in out.items()}


@pytest.mark.parametrize(
    "wrap",
    [
        lambda e: ObservationNoise(e, 0.0),
        lambda e: TorqueNoise(e, 0.0),
        lambda e: ActuatorLag(e, 0.0),
        lambda e: InputDelay(e, 0),
        lambda e: TorquePulses(e, rate=0.0, amplitude=2.0),
        lambda e: TorquePulses(e, rate=5.0, amplitude=0.0),
        lambda e: DomainRandomization(e, {"m2": (1.0, 1.0)}),
        lambda e: ReferenceVariation(e, alpha=0.3),
    ],
)
def test_zero_level_is_the_bare_env_bit_for_bit(wrap):
    bare = run(make_env())
    wrapped = run(wrap(make_env()))
    np.testing.assert_array_equal(wrapped["obs"], bare["obs"])
    np.testing.assert_array_equal(wrapped["torque"], bare["torque"])


def test_input_delay_shifts_the_applied_torque_by_whole_periods():
    for d in (1, 3):
        r = run(InputDelay(make_env(), d))
        cmd = 4.0 * np.float32(ACTIONS).astype(np.float64)
        np.testing.assert_array_equal(r["torque"][:d], 0.0)
        np.testing.assert_allclose(r["torque"][d:], cmd[:-d], rtol=0, atol=1e-12)


def test_per_row_delays_in_one_batch():
    p = InputDelayProcess(np.array([0, 2, 1]))
    p.reset(3)
    outs = [p.apply(np.full(3, float(k + 1))) for k in range(4)]
    np.testing.assert_array_equal(np.array(outs), [[1, 0, 0], [2, 0, 1], [3, 1, 2], [4, 2, 3]])


@pytest.mark.parametrize("T", [0.005, 0.02, 0.1])
def test_actuator_lag_applies_the_period_mean_of_the_exact_first_order_response(T):
    dt, u = 0.01, 0.5
    r = run(ActuatorLag(make_env(dt=dt), T), actions=np.full(40, u))
    # continuous step response from 0: tau(t) = tau_max u (1 - exp(-t/T)), averaged per period
    expected = [
        quad(lambda t: 4.0 * u * (1 - math.exp(-t / T)), k * dt, (k + 1) * dt)[0] / dt
        for k in range(40)
    ]
    np.testing.assert_allclose(r["torque"], expected, rtol=1e-9, atol=1e-12)


def test_actuator_lag_follows_a_changing_command_like_the_ode():
    # the exact response to a piecewise-constant command, from an ODE solver (independent)
    from scipy.integrate import solve_ivp

    T, dt = 0.03, 0.01
    cmd = np.clip(ACTIONS[:60] * 2.0, -1, 1)
    proc = ActuatorLagProcess(T, dt)
    proc.reset(1)
    got = [proc.apply(np.array([c]))[0] for c in cmd]
    y, want = 0.0, []
    for c in cmd:
        sol = solve_ivp(
            lambda t, z, c=c: [(c - z[0]) / T, z[0]], (0, dt), [y, 0.0], rtol=1e-11, atol=1e-13
        )
        y, want = sol.y[0, -1], [*want, sol.y[1, -1] / dt]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-8)


def test_observation_noise_statistics_and_true_state_untouched():
    std = np.array([0.01, 0.02, 0.1, 0.2, 0.0, 0.005])
    bare = run(make_env())
    r = run(ObservationNoise(make_env(), std))
    np.testing.assert_array_equal(r["state"], bare["state"])  # the plant sees nothing
    noise = np.array([i["observation_noise"] for i in r["info"]])
    # 301 samples: the sample std is within 4 standard errors (std / sqrt(2 n) ~ 4 %) of std
    np.testing.assert_allclose(noise.std(axis=0), std, rtol=0.17, atol=1e-6)
    assert np.all(np.abs(noise.mean(axis=0)) <= 4 * std / math.sqrt(len(noise)) + 1e-7)
    np.testing.assert_allclose(r["obs"] - bare["obs"], noise, atol=1e-6)  # float32 rounding
    assert np.all(noise[:, 4] == 0)


def test_observation_noise_is_clipped_to_the_space():
    env = ObservationNoise(PendubotTrackEnv(), [0.0, 0.0, 1000.0, 1000.0, 0.0, 0.0])
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs = env.step(np.zeros(1, dtype=np.float32))[0]
        assert env.observation_space.contains(obs)


def test_torque_noise_statistics():
    std = 0.2
    r = run(TorqueNoise(make_env(), std), actions=np.zeros(300))
    tau = r["torque"]
    assert tau.std() == pytest.approx(std, rel=0.17)  # 300 samples: 4 standard errors
    assert abs(tau.mean()) < 4 * std / math.sqrt(300)


def test_torque_pulses_times_amplitudes_and_durations():
    dt, rate, dur = 0.01, 4.0, 0.05
    # a very heavy weightless arm: 300 pulses of up to 1 N m move it by far less than a rad
    heavy = PendubotTrackEnv(
        params=WEIGHTLESS.replace(I1=1e4, I2=1e4), dt=dt, episode_duration=300.0
    )
    env = TorquePulses(heavy, rate=rate, amplitude=(0.5, 1.0), duration=dur)
    env.reset(seed=5, options={"state": (math.pi / 2, 0.0, 0.0, 0.0)})
    pulses = []
    for _ in range(10000):  # 100 s; the zero action keeps the pulse torques unsaturated
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        pulses.append(info["pulse_torque"])
        np.testing.assert_allclose(info["torque"], info["pulse_torque"], atol=1e-12)
        assert not (terminated or truncated)
    p = np.array(pulses)
    on = p != 0
    starts = np.flatnonzero(on & ~np.r_[False, on[:-1]])
    ends = np.flatnonzero(on & ~np.r_[on[1:], False])
    lengths = ends - starts + 1
    # a pulse lasts round(0.05 / 0.01) = 5 periods; pulses may run back to back (10, 15, ...)
    assert np.all(lengths % 5 == 0)
    # Poisson starts at rate 4/s over the off-time: within 5 sigma of the mean
    off_time = (~on).sum() * dt
    n_pulses = on.sum() / 5
    expected = rate * off_time
    assert abs(n_pulses - expected) < 5 * math.sqrt(expected)
    mags = np.abs(p[on])
    assert mags.min() >= 0.5 and mags.max() <= 1.0
    assert (p > 0).any() and (p < 0).any()


def test_tied_fields_follow_their_links_factor_so_any_draw_is_a_valid_plant():
    """Lengths x[0.8, 1.2] drawn on their own are refused (l1 x0.8 with lc1 x1.2 puts the
    centre of mass beyond the link's end); tied, each lc_i takes l_i's factor, times its own
    range if it has one."""
    lengths = {"l1": (0.8, 1.2), "l2": (0.8, 1.2)}
    with pytest.raises(ValueError, match="lc1 must be in"):
        DomainRandomization(PendubotTrackEnv(), {**lengths, "lc1": (0.8, 1.2)})
    nominal = PendubotParams()
    env = DomainRandomization(PendubotTrackEnv(), lengths, tied={"lc1": "l1", "lc2": "l2"})
    own = DomainRandomization(
        PendubotTrackEnv(), {**lengths, "lc2": (0.9, 1.1)}, tied={"lc1": "l1", "lc2": "l2"}
    )
    factors = []
    for seed in range(20):
        p = env.reset(seed=seed)[1]["plant_params"]
        f1, f2 = p.l1 / nominal.l1, p.l2 / nominal.l2
        assert 0.8 <= f1 <= 1.2 and 0.8 <= f2 <= 1.2
        # the same factor up to the rounding of two products
        assert p.lc1 / nominal.lc1 == pytest.approx(f1, rel=1e-12)
        assert p.lc2 / nominal.lc2 == pytest.approx(f2, rel=1e-12)
        factors.append(f1)
        q = own.reset(seed=seed)[1]["plant_params"]
        extra = (q.lc2 / nominal.lc2) / (q.l2 / nominal.l2)
        assert 0.9 - 1e-12 <= extra <= 1.1 + 1e-12
    assert len(set(factors)) == 20


def test_domain_randomisation_draws_within_ranges_and_is_seeded():
    env = DomainRandomization(
        PendubotTrackEnv(), scale_ranges={"m2": (0.5, 1.5), "I2": (0.8, 1.2)},
        value_ranges={"mu1": (0.0, 0.05)},
    )  # fmt: skip
    nominal = PendubotParams()
    drawn = []
    for seed in range(20):
        _, info = env.reset(seed=seed)
        p = info["plant_params"]
        assert env.unwrapped.episode_params == p
        assert 0.5 * nominal.m2 <= p.m2 <= 1.5 * nominal.m2
        assert 0.8 * nominal.I2 <= p.I2 <= 1.2 * nominal.I2
        assert 0.0 <= p.mu1 <= 0.05 and p.m1 == nominal.m1
        drawn.append(p)
    assert len(set(drawn)) == 20
    assert env.reset(seed=3)[1]["plant_params"] == drawn[3]
    a, b = env.reset()[1]["plant_params"], env.reset()[1]["plant_params"]
    assert a != b  # unseeded resets continue the stream
    with pytest.raises(ValueError, match="cannot be combined"):
        env.reset(options={"params": nominal})


def test_domain_randomisation_changes_the_dynamics():
    bare = run(PendubotTrackEnv(params=WEIGHTLESS.scaled(m2=1.3)))
    r = run(DomainRandomization(make_env(), {"m2": (1.3, 1.3)}))
    nominal = run(make_env())
    assert not np.array_equal(r["state"], nominal["state"])
    np.testing.assert_array_equal(r["state"], bare["state"])


def test_reference_variation_sets_alpha_amplitude_and_phase():
    env = ReferenceVariation(PendubotTrackEnv(), alpha=(0.1, 1.0), amplitude=0.5, phase=1.0)
    _, info = env.reset(seed=0)
    exo = info["exo_params"]
    assert 0.1 <= exo.alpha <= 1.0 and exo.amplitude == 0.5
    np.testing.assert_allclose(info["exo_state"], [0.5 * math.sin(1.0), 0.5 * math.cos(1.0)])
    w0 = info["exo_state"]
    info = env.step(np.zeros(1, dtype=np.float32))[4]
    c, s = math.cos(exo.alpha * 0.01), math.sin(exo.alpha * 0.01)
    np.testing.assert_allclose(info["exo_state"], [c * w0[0] + s * w0[1], -s * w0[0] + c * w0[1]])
    env.unwrapped.reset(seed=0)
    assert env.unwrapped.episode_exo == ExosystemParams()


def test_stack_is_seeded_deterministic_and_passes_check_env():
    def make():
        env = make_env()
        env = ReferenceVariation(env, alpha=(0.2, 0.6), phase=(0, 2 * math.pi))
        env = DomainRandomization(env, {"m2": (0.8, 1.2)}, {"coulomb1": (0, 0.02)})
        env = ObservationNoise(env, [0.005, 0.005, 0.05, 0.05, 0, 0])
        env = TorquePulses(env, rate=1.0, amplitude=(0.2, 0.5))
        env = TorqueNoise(env, 0.05)
        env = ActuatorLag(env, 0.02)
        return InputDelay(env, 2)

    a, b = run(make(), seed=11, options=None), run(make(), seed=11, options=None)
    for key in ("obs", "torque", "state"):
        np.testing.assert_array_equal(a[key], b[key])
    c = run(make(), seed=12, options=None)
    assert not np.array_equal(a["obs"], c["obs"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version")
        check_env(make(), skip_render_check=True)


def test_two_wrappers_draw_independent_streams():
    env = TorqueNoise(ObservationNoise(PendubotTrackEnv(), 1.0), 1.0)
    env.reset(seed=0)
    info = env.step(np.zeros(1, dtype=np.float32))[4]
    assert info["observation_noise"][0] != info["action_with_torque_noise"] * 4.0


@pytest.mark.parametrize(
    ("make", "exc", "match"),
    [
        (lambda e: ObservationNoise(e, -0.1), ValueError, "std must be >= 0"),
        (lambda e: ObservationNoise(e, [0.1, 0.1]), ValueError, r"shape \(6,\)"),
        (lambda e: ObservationNoise(e, math.nan), ValueError, "std must be finite"),
        (lambda e: TorqueNoise(e, -1.0), ValueError, "std must be finite and >= 0"),
        (lambda e: ActuatorLag(e, -0.01), ValueError, "time_constant"),
        (lambda e: InputDelay(e, 1.5), TypeError, "steps must be an integer"),
        (lambda e: InputDelay(e, -1), ValueError, "steps must be an integer >= 0"),
        (lambda e: TorquePulses(e, -1.0, 1.0), ValueError, "rate"),
        (lambda e: TorquePulses(e, 1.0, (2.0, 1.0)), ValueError, "amplitude"),
        (lambda e: TorquePulses(e, 1.0, 1.0, duration=0.0), ValueError, "duration must be > 0"),
        (lambda e: DomainRandomization(e, {"mass": (1, 2)}), ValueError, "unknown"),
        (lambda e: DomainRandomization(e, {"m2": (0.0, 2)}), ValueError, "factors must be > 0"),
        (lambda e: DomainRandomization(e, {"lc2": (1.0, 3.0)}), ValueError, "lc2 must be in"),
        (lambda e: DomainRandomization(e, {"m2": "x"}), TypeError, "pair"),
        (
            lambda e: DomainRandomization(e, {"m1": (0.8, 1.2)}, tied={"lc1": "l1"}),
            ValueError,
            "needs a scale range",
        ),
        (
            lambda e: DomainRandomization(
                e, {"l1": (0.8, 1.2), "lc1": (1, 1)}, tied={"lc1": "l1", "l1": "lc1"}
            ),
            ValueError,
            "must not follow another",
        ),
        (
            lambda e: DomainRandomization(
                e, {"l1": (0.8, 1.2)}, {"mu1": (0, 0.1)}, tied={"mu1": "l1"}
            ),
            ValueError,
            "value range",
        ),
        (
            lambda e: DomainRandomization(e, {"l1": (0.8, 1.2)}, tied={"lc": "l1"}),
            ValueError,
            "unknown",
        ),
        (
            lambda e: DomainRandomization(e, {"l1": (0.8, 1.2)}, tied=["lc1"]),
            TypeError,
            "field -> field",
        ),
        (lambda e: ReferenceVariation(e, amplitude=(0.5, 2.0)), ValueError, "amplitude"),
        (lambda e: ReferenceVariation(e, alpha=0.0), ValueError, "alpha must be > 0"),
        (lambda e: ObservationNoise("env", 0.1), TypeError, "gymnasium.Env"),
    ],
)
def test_invalid_arguments_name_the_argument(make, exc, match):
    with pytest.raises(exc, match=match):
        make(PendubotTrackEnv())


def test_errors_leave_the_stack_usable():
    env = InputDelay(ActuatorLag(PendubotTrackEnv(), 0.02), 1)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, dtype=np.float32))
    env.reset(seed=0)
    for bad in (np.array([np.nan]), np.zeros(2), "a"):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    with pytest.raises(TypeError, match="seed"):
        env.reset(seed=1.5)
    env.reset(seed=0)
    assert np.all(np.isfinite(env.step(np.ones(1, dtype=np.float32))[0]))


levels = st.one_of(
    st.floats(min_value=0.0, max_value=1.0), st.floats(allow_nan=True), st.integers(-2, 5)
)


@settings(max_examples=max(60, settings().max_examples // 2), deadline=None)
@given(
    std=levels, tnoise=levels, lag=levels, delay=st.one_of(st.integers(-1, 5), st.floats(0, 2)),
    amp=levels, seed=st.integers(0, 2**32), actions=st.lists(st.floats(-3, 3), max_size=30),
)  # fmt: skip
def test_random_stack_levels_work_or_raise_and_stay_finite(
    std, tnoise, lag, delay, amp, seed, actions
):
    try:
        env = InputDelay(
            ActuatorLag(
                TorqueNoise(TorquePulses(ObservationNoise(make_env(), std), 2.0, amp), tnoise),
                lag,
            ),
            delay,
        )
    except (TypeError, ValueError):
        return
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(np.array([a]))
        assert env.observation_space.contains(obs) and math.isfinite(reward)
        assert abs(info["torque"]) <= 4.0
        if terminated or truncated:
            env.reset()

"""PendubotTrack-v0 against Gymnasium's and SB3's conventions."""

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pendubot_env
from pendubot_env import ExosystemParams, PendubotParams
from pendubot_env.integrators import rk4_step

PAPER = {"state": (1.3, 0.2, 0.0, 0.0), "exo_state": (0.0, 1.0)}


def test_registered_on_import():
    assert pendubot_env.ENV_ID in gym.registry
    env = gym.make("PendubotTrack-v0")
    assert isinstance(env.unwrapped, pendubot_env.PendubotTrackEnv)


def test_gymnasium_check_env_passes_without_warnings():
    env = gym.make("PendubotTrack-v0").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=False)


def test_sb3_check_env_passes_without_warnings():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(pendubot_env.PendubotTrackEnv(), warn=True)


def test_spaces():
    env = gym.make("PendubotTrack-v0")
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    obs_space = env.observation_space
    assert obs_space.shape == (6,) and obs_space.dtype == np.float32
    assert np.all(np.isfinite(obs_space.low)) and np.all(np.isfinite(obs_space.high))


def test_paper_initial_condition_is_set_exactly():
    env = gym.make("PendubotTrack-v0")
    obs, info = env.reset(seed=0, options=PAPER)
    np.testing.assert_array_equal(info["state"], [1.3, 0.2, 0.0, 0.0])
    np.testing.assert_array_equal(info["exo_state"], [0.0, 1.0])
    np.testing.assert_allclose(obs, [1.3, 0.2, 0.0, 0.0, 0.0, 1.0], rtol=1e-7)
    assert info["reference"] == 1.0 and info["tracking_error"] == pytest.approx(-0.8)
    assert info["time"] == 0.0 and info["torque"] == 0.0
    for key in ("state", "exo_state"):
        assert info[key].dtype == np.float64


def test_step_follows_the_model_and_the_exosystem():
    """The env's state after a step is rk4_step of the model; the reference is exact."""
    p = PendubotParams()
    env = gym.make("PendubotTrack-v0", params=p)
    env.reset(seed=0, options=PAPER)
    x = np.array(PAPER["state"])
    for k in range(1, 21):  # open loop the arm falls out of the region after ~0.3 s
        a = 0.3 * math.sin(0.2 * k)
        obs, reward, term, trunc, info = env.step(np.array([a], dtype=np.float32))
        tau = 4.0 * float(np.float32(a))
        x = rk4_step(x, tau, 0.01, p)
        np.testing.assert_allclose(info["state"], x, rtol=0, atol=1e-14)
        assert info["torque"] == pytest.approx(tau, rel=1e-15)
        t = 0.01 * k
        assert info["time"] == pytest.approx(t)
        np.testing.assert_allclose(
            info["exo_state"], [math.sin(0.3 * t), math.cos(0.3 * t)], atol=1e-15
        )
        assert info["tracking_error"] == pytest.approx(x[1] - math.cos(0.3 * t), abs=1e-14)
        # reward = exp(-|e| / 0.1) - 0.01 a^2, terms reported in info
        assert reward == pytest.approx(info["reward_tracking"] + info["reward_torque"])
        assert info["reward_tracking"] == pytest.approx(
            math.exp(-abs(info["tracking_error"]) / 0.1)
        )
        assert info["reward_torque"] == pytest.approx(-0.01 * float(np.float32(a)) ** 2)
        np.testing.assert_allclose(obs[:4], x, rtol=1e-6, atol=1e-6)  # float32 rounding
        assert not term and not trunc


def test_actions_outside_the_box_are_clipped():
    env_a = gym.make("PendubotTrack-v0")
    env_b = gym.make("PendubotTrack-v0")
    env_a.reset(seed=1)
    env_b.reset(seed=1)
    _, r_a, *_, info_a = env_a.step(np.array([7.0], dtype=np.float32))
    _, r_b, *_, info_b = env_b.step(np.array([1.0], dtype=np.float32))
    np.testing.assert_array_equal(info_a["state"], info_b["state"])
    assert info_a["torque"] == 4.0 and r_a == r_b


@pytest.mark.parametrize(
    "action",
    [
        np.array([np.nan], np.float32),
        np.array([np.inf]),
        np.array([0.1, 0.2]),
        np.zeros((1, 1)),
        np.float32(0.5),
        "a",
        None,
    ],
)
def test_invalid_actions_raise_value_error(action):
    env = gym.make("PendubotTrack-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    # the env is still usable afterwards
    env.step(np.array([0.0], np.float32))


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"stat": (1, 0, 0, 0)}, "unknown reset option"),
        ({"state": (1.0, 0.0, 0.0)}, "shape"),
        ({"state": (1.3, np.nan, 0.0, 0.0)}, "finite"),
        ({"state": (1.3, 1.6, 0.0, 0.0)}, "non-terminal region"),
        ({"state": (-0.2, 0.0, 0.0, 0.0)}, "non-terminal region"),
        ({"exo_state": (0.0, 2.0)}, "norm"),
        ({"exo_state": (0.0,)}, "shape"),
    ],
)
def test_invalid_reset_options(options, match):
    env = gym.make("PendubotTrack-v0")
    with pytest.raises(ValueError, match=match):
        env.reset(options=options)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.01}, "dt"),
        ({"substeps": 0}, "substeps"),
        ({"tau_max": -1.0}, "tau_max"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"params": {"m1": -1.0}}, "m1"),
        ({"exo": {"alpha": 0.0}}, "alpha"),
        ({"q2_bound": 2.0}, "q2_bound"),
        ({"init_angle_range": 1.6}, "init_angle_range"),
        ({"phase_range": (1.0, 0.0)}, "phase_range"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode:UserWarning")
def test_invalid_constructor_arguments(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        gym.make("PendubotTrack-v0", **kwargs)


def test_unknown_constructor_argument_is_an_error():
    with pytest.raises(TypeError):
        gym.make("PendubotTrack-v0", frobnicate=1)


def test_random_reset_ranges_and_seeding():
    env = gym.make("PendubotTrack-v0", init_angle_range=0.1, init_velocity_range=0.05)
    states = []
    for s in range(200):
        _, info = env.reset(seed=s)
        states.append(np.r_[info["state"], info["exo_state"]])
    S = np.array(states)
    assert np.all(np.abs(S[:, 0] - np.pi / 2) <= 0.1) and np.all(np.abs(S[:, 1]) <= 0.1)
    assert np.all(np.abs(S[:, 2:4]) <= 0.05)
    np.testing.assert_allclose(np.hypot(S[:, 4], S[:, 5]), 1.0, rtol=1e-12)  # amplitude 1
    assert np.std(S[:, 0]) > 0.03 and np.std(S[:, 5]) > 0.3  # actually random


def rollout(env, seed, n=300):
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        out.append(np.r_[obs, r, term, trunc])
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return out


def test_seeded_determinism_is_bit_exact():
    a = rollout(gym.make("PendubotTrack-v0"), 7)
    b = rollout(gym.make("PendubotTrack-v0"), 7)
    assert len(a) == len(b)
    for u, v in zip(a, b, strict=True):
        np.testing.assert_array_equal(u, v)
    c = rollout(gym.make("PendubotTrack-v0"), 8)
    assert not np.array_equal(a[0], c[0])


def test_pickle_round_trip_continues_identically():
    env = gym.make("PendubotTrack-v0")
    env.reset(seed=3, options={"state": (np.pi / 2, 0.0, 0.0, 0.0)})
    for _ in range(5):
        env.step(np.array([0.02], np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(10):
        a = np.array([-0.03], np.float32)
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


def test_terminates_when_leaving_the_admissible_region():
    env = gym.make("PendubotTrack-v0")
    env.reset(seed=0, options={"state": (np.pi / 2, 0.05, 0.0, 0.0)})
    reasons = []
    for _ in range(1000):
        obs, _r, term, _trunc, info = env.step(np.array([0.0], np.float32))
        assert env.observation_space.contains(obs)
        if term:
            reasons.append(info["termination_reason"])
            break
        assert info["termination_reason"] == ""
    assert reasons and reasons[0] in ("q2_bound", "q1_bound")
    assert abs(info["state"][1]) >= np.pi / 2 or abs(info["state"][0] - np.pi / 2) >= np.pi / 2
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(np.array([0.0], np.float32))


def test_step_raises_before_reset_and_after_the_end_of_an_episode():
    """The single env's fused step keeps the checks: before the first reset, after a
    termination and after a truncation a step is a RuntimeError that changes nothing, and a
    reset starts again."""
    env = pendubot_env.PendubotTrackEnv(episode_duration=0.03)  # truncated after 3 steps
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.array([0.0], np.float32))
    env.reset(seed=0)
    for _ in range(3):
        *_, term, trunc, _ = env.step(np.array([0.0], np.float32))
    assert trunc and not term
    state = env.state
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step(np.array([0.0], np.float32))
    np.testing.assert_array_equal(env.state, state)
    env.reset(options={"state": (np.pi / 2, 1.5, 0.0, 10.0)})
    *_, term, trunc, _ = env.step(np.array([1.0], np.float32))
    assert term and not trunc
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step(np.array([0.0], np.float32))
    _, info = env.reset()
    assert info["time"] == 0.0 and env.step(np.array([0.0], np.float32))[4]["time"] == 0.01


class _Balancer:
    """A crude stabiliser (LQR on the Jacobian at upright) so episodes can run to the end."""

    def __init__(self, dt):
        import control

        from pendubot_env.model import jacobian

        A, B = jacobian(np.array([np.pi / 2, 0, 0, 0]), 0.0, PendubotParams())
        K, *_ = control.lqr(A, B, np.diag([10, 10, 1, 1]), 1.0)
        self.K = np.asarray(K)[0]

    def __call__(self, obs):
        x = obs[:4].astype(np.float64) - [np.pi / 2, 0, 0, 0]
        return np.array([np.clip(-self.K @ x / 4.0, -1, 1)], np.float32)


@pytest.mark.parametrize("dt", [0.02, 0.01, 0.005])
def test_truncates_after_30_s_of_simulated_time_whatever_dt(dt):
    env = gym.make("PendubotTrack-v0", dt=dt, exo={"amplitude": 0.01})
    obs, _ = env.reset(
        seed=0, options={"state": (np.pi / 2, 0.0, 0.0, 0.0), "exo_state": (0.0, 0.01)}
    )
    policy = _Balancer(dt)
    steps = 0
    while True:
        obs, _, term, trunc, info = env.step(policy(obs))
        steps += 1
        if term or trunc:
            break
    assert not term, info["termination_reason"]
    assert steps == round(30.0 / dt) and info["time"] == pytest.approx(30.0)
    assert env.unwrapped.max_episode_steps == steps


def test_spec_records_constructor_arguments():
    env = gym.make("PendubotTrack-v0", dt=0.001, substeps=2, exo=ExosystemParams(alpha=0.5))
    assert env.spec.kwargs["dt"] == 0.001 and env.spec.kwargs["substeps"] == 2
    assert env.unwrapped.exo.alpha == 0.5
    assert env.unwrapped.max_episode_steps == 30000


def test_tau_max_argument_overrides_params():
    env = gym.make("PendubotTrack-v0", tau_max=2.0)
    env.reset(seed=0)
    *_, info = env.step(np.array([1.0], np.float32))
    assert info["torque"] == 2.0


def test_non_finite_state_terminates_with_a_finite_observation():
    # An absurdly large torque limit with a coarse step makes RK4 blow up numerically.
    env = gym.make("PendubotTrack-v0", tau_max=1e300, dt=0.5, substeps=1)
    env.reset(seed=0)
    obs, r, term, _trunc, info = env.step(np.array([1.0], np.float32))
    assert term and np.all(np.isfinite(obs)) and math.isfinite(r)
    assert info["termination_reason"] in ("non_finite", "q1_bound", "q2_bound")


def test_rgb_array_render_draws_the_arm():
    env = gym.make("PendubotTrack-v0", render_mode="rgb_array")
    env.reset(seed=0, options=PAPER)
    frame = env.render()
    assert frame.shape == (500, 500, 3) and frame.dtype == np.uint8
    # blue link 1, orange link 2 and the green reference line are all present
    colours = frame.reshape(-1, 3)
    for rgb in [(30, 90, 200), (230, 130, 30), (40, 170, 70)]:
        assert np.any(np.all(colours == rgb, axis=1)), rgb
    for _ in range(10):
        env.step(np.array([1.0], np.float32))
    assert not np.array_equal(env.render(), frame)  # the drawing follows the state
    env.close()


def test_human_render_with_dummy_video_driver():
    env = gym.make("PendubotTrack-v0", render_mode="human")
    env.reset(seed=0)
    env.step(np.array([0.0], np.float32))
    env.close()

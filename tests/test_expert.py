"""The expert policy: SB3 predict protocol, evaluate_policy, the env, and closed-loop contracts."""

from __future__ import annotations

import ast
import pathlib

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

import pendubot_env  # noqa: F401  (registers PendubotTrack-v0)
from agents.evaluation.paper import PAPER_EXO_STATE, PAPER_STATE, rollout_env, simulate_closed_loop
from agents.policies.classical import make_expert
from controllers.policy import SuperTwistingExpert
from pendubot_env.params import PendubotParams

ROOT = pathlib.Path(__file__).resolve().parents[1]


def random_obs(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    obs = np.column_stack(
        [
            np.pi / 2 + rng.uniform(-0.3, 0.3, n),
            rng.uniform(-0.3, 0.3, n),
            rng.uniform(-0.5, 0.5, n),
            rng.uniform(-0.5, 0.5, n),
            rng.uniform(-0.7, 0.7, n),
            rng.uniform(-0.7, 0.7, n),
        ]
    )
    return obs.astype(np.float32)


@pytest.mark.parametrize("discretisation", ["explicit", "implicit"])
def test_batched_equals_unbatched(discretisation: str) -> None:
    expert = SuperTwistingExpert(discretisation=discretisation)
    obs = random_obs(8)
    state = np.random.default_rng(1).uniform(-1, 1, (8, 1))
    actions, new_state = expert.predict(obs, state)
    assert actions.shape == (8, 1) and actions.dtype == np.float32
    assert new_state.shape == (8, 1)
    for i in range(8):
        a_i, s_i = expert.predict(obs[i], state[i : i + 1])
        assert a_i.shape == (1,) and s_i.shape == (1, 1)
        np.testing.assert_allclose(a_i, actions[i], rtol=1e-6)
        np.testing.assert_allclose(s_i[0], new_state[i], rtol=1e-12)


def test_state_none_episode_start_and_extra_columns() -> None:
    expert = SuperTwistingExpert()
    obs = random_obs(4)
    a0, s0 = expert.predict(obs, None)
    a_zero, s_zero = expert.predict(obs, np.zeros((4, 1)))
    np.testing.assert_array_equal(a0, a_zero)
    np.testing.assert_array_equal(s0, s_zero)
    # a non-zero integral changes the action; episode_start resets exactly those rows
    wound = np.full((4, 1), 0.8)
    start = np.array([True, False, True, False])
    a1, s1 = expert.predict(obs, wound, episode_start=start)
    a_wound, _ = expert.predict(obs, wound)
    np.testing.assert_array_equal(a1[start], a0[start])
    np.testing.assert_array_equal(a1[~start], a_wound[~start])
    np.testing.assert_array_equal(s1[start], s0[start])
    assert not np.allclose(a_wound, a0)
    # columns beyond the sixth are ignored
    extra = np.hstack([obs, np.full((4, 3), 7.0, dtype=np.float32)])
    np.testing.assert_array_equal(expert.predict(extra, None)[0], a0)


def test_action_is_torque_over_tau_max_and_clipped() -> None:
    obs = random_obs(16, seed=2)
    x, w = obs[:, :4].astype(np.float64), obs[:, 4:6].astype(np.float64)
    for tau_max in (2.0, 4.0):
        e = SuperTwistingExpert(tau_max=tau_max)
        tau, _, _ = e.control(x, w, np.zeros(16))
        action, _ = e.predict(obs)
        np.testing.assert_allclose(action[:, 0] * tau_max, tau, rtol=1e-6, atol=1e-6)
    big = SuperTwistingExpert(tau_max=4.0).predict(obs, np.full((16, 1), 50.0))[0]
    assert np.all(np.abs(big) <= 1.0)


def test_nominal_params_are_the_controllers_own() -> None:
    obs = random_obs(5, seed=3)
    nominal = SuperTwistingExpert().predict(obs)[0]
    other = SuperTwistingExpert(PendubotParams().scaled(m2=1.3)).predict(obs)[0]
    assert not np.allclose(nominal, other)
    env = gym.make("PendubotTrack-v0", params=PendubotParams().scaled(m1=1.2), dt=0.005)
    expert = make_expert(env)
    assert expert.params == PendubotParams()
    assert expert.dt == 0.005 and expert.tau_max == env.unwrapped.tau_max
    with pytest.raises(ValueError, match="dt"):
        make_expert(env, dt=0.01)
    with pytest.raises(TypeError):
        make_expert(env, no_such_option=1)
    env.close()


def test_bad_inputs() -> None:
    e = SuperTwistingExpert()
    with pytest.raises(ValueError, match="observation"):
        e.predict(np.zeros(5, dtype=np.float32))
    with pytest.raises(ValueError, match="observation"):
        e.predict(np.zeros((2, 2, 6), dtype=np.float32))
    with pytest.raises(ValueError, match="finite"):
        e.predict(np.full(6, np.nan, dtype=np.float32))
    with pytest.raises(ValueError, match="state"):
        e.predict(random_obs(3), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="episode_start"):
        e.predict(random_obs(3), None, np.zeros(2, dtype=bool))
    with pytest.raises(ValueError, match="dt"):
        SuperTwistingExpert(dt=0.0)
    with pytest.raises(ValueError, match="discretisation"):
        SuperTwistingExpert(discretisation="trapezoidal")
    with pytest.raises(ValueError, match="manifold"):
        SuperTwistingExpert(manifold="exact")
    with pytest.raises(ValueError, match="law"):
        SuperTwistingExpert(law="twisting")


@pytest.mark.parametrize("discretisation", ["implicit", "explicit"])
def test_evaluate_policy_on_the_registered_env(discretisation: str) -> None:
    """SB3's evaluate_policy with the registered env (default dt = 0.01, random starts)."""
    env = Monitor(gym.make("PendubotTrack-v0"))
    env.reset(seed=0)
    expert = make_expert(env, discretisation=discretisation)
    rewards, lengths = evaluate_policy(
        expert, env, n_eval_episodes=3, deterministic=True, return_episode_rewards=True
    )
    env.close()
    n_steps = env.unwrapped.max_episode_steps
    assert len(rewards) == len(lengths) == 3 and np.all(np.isfinite(rewards))
    if discretisation == "explicit":
        # at dt = 0.01 the explicit scheme loses some of the env's random starts (one
        # episode of this seed leaves |q2| < pi/2 after 0.44 s; docs/expert.md): only the
        # protocol and the completed episodes are checked here
        done = [r for r, n in zip(rewards, lengths, strict=True) if n == n_steps]
        assert len(done) >= 2
    else:
        assert lengths == [n_steps] * 3  # no episode leaves the admissible region
        done = rewards
    # reward per step is exp(-|e| / 0.1) - 0.01 a^2 <= 1. With |e| ~ 1e-2 rad after a
    # transient of ~2 s (200 steps) the per-step reward is ~0.9: demand 80 % of the maximum
    assert min(done) > 0.8 * n_steps


def test_contract_env_default_dt_tracks() -> None:
    """Contract: at dt = 0.01 (explicit) the paper's scenario still tracks, RMS < 2e-2 rad."""
    env = gym.make("PendubotTrack-v0")
    tr = rollout_env(env, make_expert(env), state=PAPER_STATE, exo_state=PAPER_EXO_STATE)
    env.close()
    assert tr["termination_reason"] == ""
    m = tr["t"] >= 10.0
    e = tr["x"][m, 1] - tr["w"][m, 1]
    assert np.sqrt(np.mean(e**2)) < 2e-2


@pytest.mark.slow
def test_contract_computed_manifold_beats_the_paper() -> None:
    """Contract: dt = 0.001, computed manifold: RMS tracking error over [10, 30] s < 5e-4."""
    e = SuperTwistingExpert(dt=0.001, manifold="computed")
    tr = simulate_closed_loop(e, PAPER_STATE, PAPER_EXO_STATE, 30.0)
    m = tr["t"] >= 10.0
    err = tr["x"][m, 1] - tr["w"][m, 1]
    assert np.sqrt(np.mean(err**2)) < 5e-4
    assert np.abs(tr["x"][:, 1]).max() < np.pi / 2


def test_simulate_batched_matches_env() -> None:
    """The env-free loop follows the env (float32 observations aside) on a short run."""
    env = gym.make("PendubotTrack-v0", dt=0.01, episode_duration=2.0)
    # implicit: the explicit scheme's discretisation chattering at dt = 0.01 would amplify the
    # float32 rounding of the env's observations into visible differences
    expert = make_expert(env, discretisation="implicit")
    tr_env = rollout_env(env, expert, state=PAPER_STATE, exo_state=PAPER_EXO_STATE)
    env.close()
    x0 = np.array([PAPER_STATE, (1.5, -0.1, 0.0, 0.0)])
    tr = simulate_closed_loop(expert, x0, PAPER_EXO_STATE, 2.0)
    assert tr["x"].shape == (200, 2, 4)
    # float32 rounding of the observation (~1e-7 relative) is amplified by the high-gain
    # loop over 2 s; 1e-3 rad is far below the tracking error scale of the transient
    np.testing.assert_allclose(tr["x"][:, 0], tr_env["x"], atol=1e-3)


def test_controllers_do_not_import_gymnasium_or_the_env() -> None:
    forbidden = ("gymnasium", "gym", "pendubot_env.env", "agents", "stable_baselines3", "torch")
    for path in (ROOT / "controllers").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert not any(name == f or name.startswith(f + ".") for f in forbidden), (
                    f"{path.name} imports {name}"
                )


def test_compiled_default_law_equals_the_numpy_path() -> None:
    """predict's compiled explicit super-twisting pass against control() (numpy)."""
    rng = np.random.default_rng(5)
    n = 400
    obs = np.c_[
        np.pi / 2 + rng.uniform(-0.02, 0.02, (n, 1)),
        rng.uniform(-0.02, 0.02, (n, 1)),
        rng.uniform(-0.05, 0.05, (n, 2)),
        rng.uniform(-0.01, 0.01, (n, 2)),
    ].astype(np.float32)
    u1 = rng.uniform(-0.5, 0.5, (n, 1))
    start = rng.random(n) < 0.25
    for manifold in ("paper", "computed"):
        expert = SuperTwistingExpert(dt=0.001, manifold=manifold)
        assert expert._fast is not None
        action, state = expert.predict(obs, u1, start)
        u = np.where(start, 0.0, u1[:, 0])
        tau, u_next, _ = expert.control(obs[:, :4], obs[:, 4:6], u)
        ref = np.clip(tau / expert.tau_max, -1, 1).astype(np.float32)
        # same equations, other summation order of the manifold polynomial: ulp level
        np.testing.assert_allclose(action[:, 0], ref, rtol=0, atol=1e-6)
        np.testing.assert_allclose(state[:, 0], u_next, rtol=0, atol=1e-12)
        assert np.mean(np.abs(action) < 1) > 0.1  # not everything saturated

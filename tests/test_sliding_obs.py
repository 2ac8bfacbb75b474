"""The sliding-variable observation: the appended feature is the super-twisting law's own
``|sigma|^(1/2) sign(sigma)``, the single and vector wrappers agree bit for bit (terminal
observations included), the inputs ``predict`` rebuilds are the training pipeline's, and a
model trained with it loads and acts on raw observations."""

from __future__ import annotations

import numpy as np
import pytest
from history_pipeline import (
    assert_inputs_follow,
    assert_lockstep,
    frozen_pipeline,
    train_tiny_ppo,
)
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.policies.integral_obs import VecErrorIntegral
from agents.policies.obs_history import (
    FREQUENCY_WRAPPER,
    INTEGRAL_WRAPPER,
    SLIDING_WRAPPER,
    ObservationHistory,
)
from agents.policies.sb3_models import SB3Agent, load_agent, read_metadata
from agents.policies.sliding_obs import (
    SlidingVariableObservation,
    VecSlidingVariable,
    sliding_feature,
)
from agents.rl.vec_env import PendubotSB3VecEnv
from controllers.policy import SuperTwistingExpert
from pendubot_env.config import V2_REWARD
from pendubot_env.env import PendubotTrackEnv

SHORT = {"episode_duration": 0.3, **V2_REWARD}  # 30 steps: several autoresets per run


def test_the_feature_is_the_first_term_of_the_explicit_super_twisting_law():
    """The explicit law's torque at u1 = 0 is ``-M1 |sigma|^(1/2) sign(sigma)`` (eq. 20,
    unsaturated), with sigma from the expert's own surface: so ``-M1 * feature`` must equal
    that torque, and ``feature |feature|`` the sigma ``control`` reports. The states are
    near upright (|tau| below the 4 N m limit, checked); rel 1e-12 allows the square root's
    and the law's rounding, several orders below any difference of surface."""
    expert = SuperTwistingExpert(manifold="computed", gains="paper", discretisation="explicit")
    rng = np.random.default_rng(0)
    x = np.column_stack([np.pi / 2 + rng.normal(0, 0.05, 64), rng.normal(0, 0.05, 64),
                         rng.normal(0, 0.1, 64), rng.normal(0, 0.1, 64)])  # fmt: skip
    phase = rng.uniform(0, 2 * np.pi, 64)
    w = 0.5 * np.column_stack([np.sin(phase), np.cos(phase)])
    tau, _, sigma = expert.control(x, w, np.zeros(64))
    assert np.all(np.abs(tau) < expert.tau_max) and np.ptp(np.sign(sigma)) == 2  # both signs
    s = sliding_feature(np.column_stack([x, w]))
    np.testing.assert_allclose(-expert.st_gains.M1 * s, tau, rtol=1e-12, atol=0)
    np.testing.assert_allclose(s * np.abs(s), sigma, rtol=1e-12, atol=0)


def test_the_single_wrapper_appends_the_feature_and_keeps_the_rest():
    env = SlidingVariableObservation(PendubotTrackEnv(**SHORT))
    twin = PendubotTrackEnv(**SHORT)
    assert env.observation_space.shape == (7,)
    high = np.finfo(np.float32).max  # unbounded, but a finite space (recorded in JSON)
    assert env.observation_space.low[6] == -high and env.observation_space.high[6] == high
    obs, _ = env.reset(seed=2)
    raw, _ = twin.reset(seed=2)
    for _ in range(10):
        np.testing.assert_array_equal(obs[:6], raw)
        assert obs[6] == np.float32(sliding_feature(raw[None])[0]) and obs in env.observation_space
        obs, *_ = env.step(np.array([0.2], np.float32))
        raw, *_ = twin.step(np.array([0.2], np.float32))


def test_a_non_finite_observation_and_a_wrong_space_are_clear_errors():
    with pytest.raises(ValueError, match="non-finite"):
        sliding_feature(np.array([[np.nan, 0, 0, 0, 0, 1]]))
    import gymnasium as gym

    with pytest.raises(TypeError, match="at least 6 components"):
        SlidingVariableObservation(gym.make("Pendulum-v1"))  # 3 components


def test_a_non_finite_sliding_variable_is_a_clear_error(monkeypatch):
    """Where the regular form is singular (theta2 + theta3 cos q2 = 0, q2 near 2.59 rad,
    beyond any episode's q2 bound) sigma can overflow; a surface that returns inf there
    must give a ValueError, never an inf in the observation."""
    import agents.policies.sliding_obs as so

    class Singular:
        def sigma(self, x, w):
            return np.full(len(x), np.inf)

    monkeypatch.setattr(so, "design_surface", lambda: Singular())
    with pytest.raises(ValueError, match="singular"):
        so.sliding_feature(np.array([[np.pi / 2, 2.59, 0.0, 1.0, 0.0, 0.5]]))


def test_the_vector_wrapper_equals_the_single_one_across_autoresets():
    """DummyVecEnv of the single wrapper against VecSlidingVariable over the package's
    batched VecEnv: equal observations and terminal observations bit for bit over 100 steps
    of random actions (the batched env and DummyVecEnv agree on the task itself)."""
    n = 3
    single = DummyVecEnv([lambda: SlidingVariableObservation(PendubotTrackEnv(**SHORT))] * n)
    vec = VecSlidingVariable(PendubotSB3VecEnv(n, **SHORT))
    single.seed(7)
    vec.seed(7)
    ends = 0
    for _, dones, infos in assert_lockstep(single, vec, np.random.default_rng(0), 100):
        for i in np.flatnonzero(dones):
            assert infos[i]["terminal_observation"].shape == (7,)
            ends += 1
    assert ends >= 3 * n


@pytest.mark.parametrize(("stack", "integral"), [(1, False), (3, True)], ids=["alone", "all"])
def test_inputs_equal_the_training_pipelines_observations(stack, integral):
    """``env -> VecSlidingVariable -> [VecErrorIntegral] -> VecNormalize -> [VecFrameStack]``
    (frozen, non-trivial statistics) against :meth:`ObservationHistory.inputs` fed the raw
    observations and each step's dones: equal bit for bit over 60 steps across autoresets."""
    n = 4
    h = ObservationHistory(frame_stack=stack, integral=integral, sliding=True, leak_time=0.2)
    base = PendubotSB3VecEnv(n, **SHORT)
    rng = np.random.default_rng(4)
    venv, vn, d = frozen_pipeline(
        h, base, VecErrorIntegral if integral else VecSlidingVariable, rng
    )
    assert d == 7 + int(integral)
    venv.seed(5)
    ends, _, _ = assert_inputs_follow(h, venv, vn, rng, 60)
    assert ends >= n


def test_the_zoo_key_gives_the_feature_and_a_wrong_list_is_a_clear_error():
    h = ObservationHistory.from_hyperparams({"env_wrapper": SLIDING_WRAPPER}, 0.01)
    assert h == ObservationHistory(sliding=True)
    every = [FREQUENCY_WRAPPER, SLIDING_WRAPPER, INTEGRAL_WRAPPER]
    h = ObservationHistory.from_hyperparams({"env_wrapper": every}, 0.01)
    assert (h.frequency, h.sliding, h.integral) == (True, True, True) and h.frame_dim(6) == 9
    assert ObservationHistory.from_json(h.to_json()) == h
    # a record without the feature is the record of the models written before it existed
    assert "sliding" not in ObservationHistory(integral=True).to_json()
    for wrong in ([SLIDING_WRAPPER, FREQUENCY_WRAPPER], [INTEGRAL_WRAPPER, SLIDING_WRAPPER]):
        with pytest.raises(ValueError, match="before"):
            ObservationHistory.from_hyperparams({"env_wrapper": wrong}, 0.01)
    with pytest.raises(ValueError, match="twice"):
        ObservationHistory.from_hyperparams({"env_wrapper": [SLIDING_WRAPPER] * 2}, 0.01)
    with pytest.raises(ValueError, match=r"takes \['episode_alpha'\] here, got \['clip'\]"):
        ObservationHistory.from_hyperparams({"env_wrapper": {SLIDING_WRAPPER: {"clip": 1}}}, 0.01)
    with pytest.raises(ValueError, match="sliding must be a bool"):
        ObservationHistory(sliding=1)  # type: ignore[arg-type]


def test_a_trained_model_records_the_feature_and_acts_on_raw_observations(tmp_path):
    """pendubot train with the wrapper: the file records it and a 7-d space, and the loaded
    agent's action on a raw observation is the model's on the normalised, extended one."""
    from agents.rl.imitation import deterministic_action

    res = train_tiny_ppo(tmp_path / "run", SLIDING_WRAPPER)
    meta = read_metadata(res.model_path)
    assert meta["observation_history"]["sliding"] is True
    assert meta["observation_space"]["shape"] == [7]
    agent = load_agent("auto", res.model_path)
    assert isinstance(agent, SB3Agent) and agent.history is not None and agent.history.sliding
    obs, _ = PendubotTrackEnv(**V2_REWARD).reset(seed=3)
    action, _ = agent.predict(obs)
    extended = np.append(obs, np.float32(sliding_feature(obs[None])[0]))[None]
    x = extended if agent.normalize_obs is None else agent.normalize_obs(extended)
    expected = deterministic_action(agent.model, np.asarray(x, np.float32))
    np.testing.assert_array_equal(action, np.asarray(expected).reshape(-1))

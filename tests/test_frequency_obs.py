"""The reference-frequency observation: the single and vector wrappers append each episode's
alpha (the finished episode's in ``terminal_observation``), the inputs ``predict`` rebuilds are
the training pipeline's bit for bit, and a trained model is told each condition's alpha."""

from __future__ import annotations

import numpy as np
import pytest
from history_pipeline import (
    assert_inputs_follow,
    assert_lockstep,
    frozen_pipeline,
    varying_reference_pair,
)

from agents.outputs import UsageError
from agents.policies.frequency_obs import (
    FREQUENCY_HIGH,
    ReferenceFrequencyObservation,
    VecReferenceFrequency,
)
from agents.policies.integral_obs import VecErrorIntegral
from agents.policies.obs_history import FREQUENCY_WRAPPER, INTEGRAL_WRAPPER, ObservationHistory
from agents.policies.registry import make_policy
from agents.policies.sb3_models import SB3Agent, load_agent, read_metadata
from agents.rl.config import TrainOptions
from agents.rl.randomized_vec_env import RandomizedSB3VecEnv
from agents.rl.train import train
from pendubot_env.config import V2_REWARD
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.wrappers import ReferenceVariation

SHORT = {"episode_duration": 0.3, **V2_REWARD}  # 30 steps: several autoresets per run
ALPHAS = (0.15, 0.6)


def test_the_single_wrapper_appends_the_episodes_alpha_and_keeps_the_rest():
    """Over ReferenceVariation, each episode's observations end in the alpha it drew (in
    float32), inside the space; the first six components are the env's own."""
    env = ReferenceFrequencyObservation(ReferenceVariation(PendubotTrackEnv(**SHORT), alpha=ALPHAS))
    twin = ReferenceVariation(PendubotTrackEnv(**SHORT), alpha=ALPHAS)
    assert env.observation_space.shape == (7,)
    assert (env.observation_space.low[6], env.observation_space.high[6]) == (0.0, FREQUENCY_HIGH)
    seen = set()
    for ep in range(4):
        obs, info = env.reset(seed=10 + ep)
        raw, _ = twin.reset(seed=10 + ep)
        alpha = info["exo_params"].alpha
        seen.add(alpha)
        for _ in range(5):
            assert obs[6] == np.float32(alpha) and obs in env.observation_space
            np.testing.assert_array_equal(obs[:6], raw)
            a = np.array([0.3], np.float32)
            obs, *_ = env.step(a)
            raw, *_ = twin.step(a)
    assert len(seen) == 4  # four draws, four frequencies: the value is the episode's
    # reset's options["exo"] sets the episode's alpha directly, too
    told = ReferenceFrequencyObservation(PendubotTrackEnv())
    obs, _ = told.reset(options={"exo": {"alpha": 0.45}})
    assert obs[6] == np.float32(0.45)


def test_an_alpha_it_cannot_observe_and_an_env_without_exosystem_are_clear_errors():
    env = ReferenceFrequencyObservation(PendubotTrackEnv())
    with pytest.raises(ValueError, match=r"alpha must be in \(0, 10.0\] rad/s to be observed"):
        env.reset(options={"exo": {"alpha": 12.0}})
    import gymnasium as gym

    with pytest.raises(TypeError, match="needs a PendubotTrack env"):
        ReferenceFrequencyObservation(gym.make("Pendulum-v1"))


def test_the_vector_wrapper_equals_the_single_one_across_autoresets():
    """DummyVecEnv of the single wrapper against VecReferenceFrequency over a DummyVecEnv of the
    same envs (its get_attr path): equal observations and terminal observations bit for bit,
    while every row redraws its alpha at each of its autoresets."""
    single, vec = varying_reference_pair(
        ReferenceFrequencyObservation, VecReferenceFrequency, 3, ALPHAS, **SHORT
    )
    single.seed(7)
    vec.seed(7)
    seen = assert_lockstep(single, vec, np.random.default_rng(0), 100)
    ends = sum(int(np.sum(dones)) for _, dones, _ in seen)
    alphas = {float(a) for obs, _, _ in seen for a in obs[:, 6]}
    assert ends >= 9 and len(alphas) >= 9


def test_on_the_randomised_vec_env_a_block_end_keeps_the_old_alpha_in_the_terminal_observation():
    """RandomizedSB3VecEnv draws every group's alpha at each block's end: the returned
    observation carries the new alpha (its row_alpha), the terminal observation the old."""
    base = RandomizedSB3VecEnv(4, n_groups=2, alpha=ALPHAS, block_steps=7, **SHORT)
    venv = VecReferenceFrequency(base)
    venv.seed(1)
    obs = venv.reset()
    np.testing.assert_array_equal(obs[:, 6], base.row_alpha.astype(np.float32))
    blocks = 0
    for k in range(1, 30):
        old = base.row_alpha.copy()
        obs, _, dones, infos = venv.step(np.zeros((4, 1), np.float32))
        np.testing.assert_array_equal(obs[:, 6], base.row_alpha.astype(np.float32))
        for i in np.flatnonzero(dones):
            assert infos[i]["terminal_observation"][6] == np.float32(old[i])
        if k % 7 == 0:
            assert dones.all() and not np.array_equal(old, base.row_alpha)
            blocks += 1
    assert blocks == 4


@pytest.mark.parametrize(("stack", "integral"), [(1, False), (3, True)], ids=["alone", "all"])
def test_inputs_equal_the_training_pipelines_observations(stack, integral):
    """``env -> VecReferenceFrequency -> [VecErrorIntegral] -> VecNormalize -> [VecFrameStack]``
    (frozen, non-trivial statistics) against :meth:`ObservationHistory.inputs` fed the raw
    observations, each step's dones and each row's alpha: equal bit for bit over 60 steps
    across block ends, where alpha changes."""
    n = 4
    h = ObservationHistory(frame_stack=stack, integral=integral, frequency=True, leak_time=0.2)
    base = RandomizedSB3VecEnv(n, n_groups=2, alpha=ALPHAS, block_steps=11, **SHORT)
    rng = np.random.default_rng(4)
    venv, vn, d = frozen_pipeline(
        h, base, VecErrorIntegral if integral else VecReferenceFrequency, rng
    )
    assert d == 7 + int(integral)
    venv.seed(5)
    ends, state, raw = assert_inputs_follow(h, venv, vn, rng, 60, lambda: base.row_alpha)
    assert ends >= 5 * n  # block ends every 11 steps, where alpha changes
    with pytest.raises(ValueError, match="pass alpha"):
        h.inputs(raw, state, None, None)


def test_the_zoo_key_gives_the_frequency_and_a_wrong_list_is_a_clear_error():
    h = ObservationHistory.from_hyperparams({"env_wrapper": FREQUENCY_WRAPPER}, 0.01)
    assert h == ObservationHistory(frequency=True)
    both = [FREQUENCY_WRAPPER, {INTEGRAL_WRAPPER: {"leak_time": 2.0}}]
    h = ObservationHistory.from_hyperparams({"env_wrapper": both}, 0.01)
    assert (h.frequency, h.integral, h.leak_time) == (True, True, 2.0)
    assert h.frame_dim(6) == 8
    assert ObservationHistory.from_json(h.to_json()) == h
    # a record without the frequency is the record of the models written before it existed
    assert "frequency" not in ObservationHistory(integral=True).to_json()
    with pytest.raises(ValueError, match="before"):
        wrong = [INTEGRAL_WRAPPER, FREQUENCY_WRAPPER]
        ObservationHistory.from_hyperparams({"env_wrapper": wrong}, 0.01)
    with pytest.raises(ValueError, match="twice"):
        ObservationHistory.from_hyperparams({"env_wrapper": [FREQUENCY_WRAPPER] * 2}, 0.01)
    with pytest.raises(ValueError, match=r"takes \[\] here, got \['clip'\]"):
        ObservationHistory.from_hyperparams({"env_wrapper": {FREQUENCY_WRAPPER: {"clip": 1}}}, 0.01)
    with pytest.raises(ValueError, match="empty list"):
        ObservationHistory.from_hyperparams({"env_wrapper": []}, 0.01)
    with pytest.raises(ValueError, match="frequency must be a bool"):
        ObservationHistory(frequency=1)  # type: ignore[arg-type]


TINY = {"n_steps": 32, "batch_size": 64, "n_epochs": 1, "policy_kwargs": {"net_arch": [8, 8]},
        "env_kwargs": {"episode_duration": 0.5}, "env_wrapper": FREQUENCY_WRAPPER,
        "domain_randomization": {"alpha": list(ALPHAS), "groups": 2, "eval_plants": 1}}  # fmt: skip


def _opts(tmp_path, config):
    return TrainOptions(algo="ppo", out=tmp_path / "run", config=config, timesteps=256, n_envs=4,
                        eval_episodes=2, eval_freq=128, eval_duration=0.5,
                        progress_bar=False)  # fmt: skip


def test_a_trained_model_is_told_each_conditions_alpha(tmp_path):
    """pendubot train with the wrapper and reference variation: the file records the
    frequency and a 7-d space; load_agent's agent observes the training env's alpha (0.3);
    make_policy tells it the condition's, which reaches the network (other actions for the
    same observation) and equals the in-training evaluation policy given that alpha."""
    from agents.rl.imitation import RawObsPolicy

    res = train(_opts(tmp_path, dict(TINY)))
    meta = read_metadata(res.model_path)
    assert meta["observation_history"]["frequency"] is True
    assert meta["observation_space"]["shape"] == [7]
    agent = load_agent("auto", res.model_path)
    assert isinstance(agent, SB3Agent) and agent.alpha == 0.3
    slow = make_policy(f"ppo:{res.model_path}", alpha=0.15)
    fast = make_policy(f"ppo:{res.model_path}", alpha=0.6)
    # copies: the loaded agent keeps its own
    assert (slow.alpha, fast.alpha, agent.alpha) == (0.15, 0.6, 0.3)
    obs, _ = PendubotTrackEnv(**V2_REWARD).reset(seed=3)
    a_slow, _ = slow.predict(obs)
    a_fast, _ = fast.predict(obs)
    assert a_slow.shape == (1,) and a_slow[0] != a_fast[0]
    ref = RawObsPolicy(agent.model, agent.normalize_obs, history=agent.history, alpha=0.6)
    a_ref, _ = ref.predict(obs[None])
    np.testing.assert_array_equal(a_fast, a_ref.reshape(-1))
    with pytest.raises(ValueError, match="alpha must be in"):
        agent.with_task(alpha=float("nan"))


def test_without_an_alpha_range_the_wrapper_is_refused_before_any_file(tmp_path):
    cfg = {k: v for k, v in TINY.items() if k != "domain_randomization"}
    with pytest.raises(UsageError, match="needs domain_randomization with an alpha range"):
        train(_opts(tmp_path, cfg))
    assert not (tmp_path / "run").exists()

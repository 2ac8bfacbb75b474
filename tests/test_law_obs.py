"""The super-twisting law's terms as an observation: the appended ``s`` and ``u1 / tau_max``
are the expert's own feature and integral along the run (for the episode's alpha), the single
and vector wrappers agree bit for bit across autoresets and alpha changes, the inputs
``predict`` rebuilds are the training pipeline's, and ``pendubot train --bc`` clones through
the wrapper into a model that is told each condition's alpha."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from history_pipeline import (
    assert_inputs_follow,
    assert_lockstep,
    frozen_pipeline,
    varying_reference_pair,
)

from agents.outputs import UsageError
from agents.policies.integral_obs import VecErrorIntegral
from agents.policies.law_obs import SuperTwistingTermsObservation, VecSuperTwistingTerms
from agents.policies.obs_history import (
    FREQUENCY_WRAPPER,
    INTEGRAL_WRAPPER,
    LAW_WRAPPER,
    SLIDING_WRAPPER,
    ObservationHistory,
)
from agents.policies.registry import make_policy
from agents.policies.sb3_models import SB3Agent, load_agent, read_metadata
from agents.policies.sliding_obs import sliding_feature
from agents.rl.config import TrainOptions
from agents.rl.randomized_vec_env import RandomizedSB3VecEnv
from agents.rl.train import train
from agents.rl.vec_env import PendubotSB3VecEnv
from controllers.policy import SuperTwistingExpert
from pendubot_env.config import V2_REWARD
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.params import ExosystemParams

SHORT = {"episode_duration": 0.3, **V2_REWARD}  # 30 steps: several autoresets per run
ALPHAS = (0.15, 0.6)


def _expert(alpha: float) -> SuperTwistingExpert:
    """The package's expert, built here from its documented design (computed manifold, the
    paper's gains, implicit) rather than through the wrapper's bank."""
    return SuperTwistingExpert(
        manifold="computed", gains="paper", discretisation="implicit", alpha=alpha
    )


@pytest.mark.parametrize("alpha", [0.3, 0.6])
def test_the_terms_are_the_experts_own_feature_and_integral_along_its_run(alpha):
    """The expert acts on the env (from its own returned state) for 70 steps, across two
    autoresets: at every step the appended ``u1 / tau_max`` is, exactly, the integral the
    expert starts that step from, and ``s`` its feature, for the episode's alpha. Exact:
    both are the same float64 values cast to float32. At alpha 0.6 the terms of the 0.3
    design differ, so a wrapper that ignored the episode's alpha would fail."""
    exo = ExosystemParams(alpha=alpha)
    env = SuperTwistingTermsObservation(PendubotTrackEnv(exo=exo, **SHORT))
    expert, other = _expert(alpha), _expert(0.3)
    obs, _ = env.reset(seed=2)
    assert obs.shape == (8,) and obs in env.observation_space
    state, resets, mismatch = None, 0, 0.0
    for _ in range(70):
        u1 = 0.0 if state is None else float(np.asarray(state).reshape(-1)[0])
        assert obs[7] == np.float32(u1 / expert.tau_max)
        raw = obs[None, :6]
        assert obs[6] == np.float32(sliding_feature(raw, expert.surface)[0])
        mismatch = max(mismatch, abs(float(sliding_feature(raw, other.surface)[0]) - obs[6]))
        action, state = expert.predict(np.ascontiguousarray(raw), state=state)
        obs, _, terminated, truncated, _ = env.step(action.reshape(1))
        if terminated or truncated:
            obs, _ = env.reset()
            state, resets = None, resets + 1
    assert resets == 2
    assert (mismatch > 1e-3) == (alpha != 0.3)


def test_the_vector_wrapper_equals_the_single_one_across_autoresets_and_alphas():
    """DummyVecEnv of the single wrapper over ReferenceVariation envs (each autoreset draws an
    alpha) against VecSuperTwistingTerms over a DummyVecEnv of the same envs: equal
    observations, rewards, dones and terminal observations bit for bit over 100 steps of
    random actions; each reset row's integral column is 0."""
    single, vec = varying_reference_pair(
        SuperTwistingTermsObservation, VecSuperTwistingTerms, 3, ALPHAS, **SHORT
    )
    single.seed(7)
    vec.seed(7)
    seen = assert_lockstep(single, vec, np.random.default_rng(0), 100)
    ends = 0
    for obs, dones, infos in seen:
        assert np.all(obs[dones, 7] == 0.0)
        for i in np.flatnonzero(dones):
            assert infos[i]["terminal_observation"].shape == (8,)
        ends += int(np.sum(dones))
    assert ends >= 9
    assert np.abs(np.concatenate([o[:, 7] for o, _, _ in seen])).max() > 0.0  # it integrates


def test_on_the_randomised_vec_env_each_row_has_its_alphas_expert():
    """Over RandomizedSB3VecEnv (each group redraws alpha at a block's end): every row's
    terms are those of an expert designed for the row's row_alpha, threaded along that row
    independently here; a terminal observation's are the finished episode's."""
    n = 4
    base = RandomizedSB3VecEnv(n, n_groups=2, alpha=ALPHAS, block_steps=9, **SHORT)
    venv = VecSuperTwistingTerms(base)
    venv.seed(1)
    experts = {a: _expert(a) for a in (0.15, 0.3, 0.6)}

    def nearest(a):  # the randomised alphas are drawn in [0.15, 0.6]: build on demand
        a = float(a)
        if a not in experts:
            experts[a] = _expert(a)
        return experts[a]

    obs = venv.reset()
    u1 = np.zeros(n)
    rng = np.random.default_rng(3)
    blocks = 0
    for k in range(1, 28):
        alphas = base.row_alpha.copy()
        nexts = np.empty(n)
        for i in range(n):
            e = nearest(alphas[i])
            assert obs[i, 6] == np.float32(sliding_feature(obs[i : i + 1, :6], e.surface)[0])
            assert obs[i, 7] == np.float32(u1[i] / e.tau_max)
            _, st = e.predict(np.ascontiguousarray(obs[i : i + 1, :6]), state=u1[i : i + 1, None])
            nexts[i] = float(np.asarray(st).reshape(-1)[0])
        obs, _, dones, infos = venv.step(rng.uniform(-1, 1, (n, 1)).astype(np.float32))
        for i in np.flatnonzero(dones):
            assert infos[i]["terminal_observation"][7] == np.float32(nexts[i] / 4.0)
        u1 = np.where(dones, 0.0, nexts)
        blocks += int(k % 9 == 0)
    assert blocks == 3


@pytest.mark.parametrize(
    ("stack", "sliding", "integral"), [(1, False, False), (3, True, True)], ids=["alone", "all"]
)
def test_inputs_equal_the_training_pipelines_observations(stack, sliding, integral):
    """``env -> [VecSlidingVariable] -> VecSuperTwistingTerms -> [VecErrorIntegral] ->
    VecNormalize -> [VecFrameStack]`` (frozen, non-trivial statistics) over the randomised
    env against :meth:`ObservationHistory.inputs` fed the raw observations, each step's dones
    and each row's alpha: equal bit for bit over 60 steps across block ends."""
    n = 4
    h = ObservationHistory(
        frame_stack=stack, integral=integral, sliding=sliding, law=True, leak_time=0.2
    )
    base = RandomizedSB3VecEnv(n, n_groups=2, alpha=ALPHAS, block_steps=11, **SHORT)
    rng = np.random.default_rng(4)
    venv, vn, d = frozen_pipeline(
        h, base, VecErrorIntegral if integral else VecSuperTwistingTerms, rng
    )
    assert d == 8 + int(sliding) + int(integral)
    venv.seed(5)
    ends, state, raw = assert_inputs_follow(h, venv, vn, rng, 60, lambda: base.row_alpha)
    assert ends >= 5 * n
    assert np.abs(state.law_u1).max() > 0.0
    with pytest.raises(ValueError, match="pass alpha"):
        h.inputs(raw, state, None, None)


def test_bad_observations_spaces_and_zoo_lists_are_clear_errors():
    env = SuperTwistingTermsObservation(PendubotTrackEnv(**SHORT))
    env.reset(seed=0)
    from agents.policies.law_obs import law_terms

    with pytest.raises(ValueError, match="non-finite"):
        law_terms(np.array([[np.nan, 0, 0, 0, 0, 1]], np.float32), np.zeros(1), 0.3, env.bank)
    with pytest.raises(ValueError, match="alpha must be in"):
        law_terms(np.zeros((1, 6), np.float32), np.zeros(1), -1.0, env.bank)
    with pytest.raises(TypeError, match="needs a PendubotTrack env"):
        SuperTwistingTermsObservation(gym.make("Pendulum-v1"))
    with pytest.raises(TypeError, match="at least 6 components"):
        first4 = gym.wrappers.TransformObservation(
            PendubotTrackEnv(**SHORT), lambda o: o[:4], gym.spaces.Box(-1, 1, (4,))
        )
        SuperTwistingTermsObservation(first4)
    h = ObservationHistory.from_hyperparams(
        {"env_wrapper": [SLIDING_WRAPPER, LAW_WRAPPER, INTEGRAL_WRAPPER]}, 0.01, 3.5
    )
    assert (h.sliding, h.law, h.integral, h.tau_max, h.frame_dim(6)) == (True, True, True, 3.5, 10)
    assert ObservationHistory.from_json(h.to_json()) == h
    # records without the terms are the records of the models written before they existed
    assert not {"law", "tau_max"} & set(ObservationHistory(sliding=True).to_json())
    for wrong in ([LAW_WRAPPER, SLIDING_WRAPPER], [LAW_WRAPPER, FREQUENCY_WRAPPER],
                  [INTEGRAL_WRAPPER, LAW_WRAPPER]):  # fmt: skip
        with pytest.raises(ValueError, match="before"):
            ObservationHistory.from_hyperparams({"env_wrapper": wrong}, 0.01)
    with pytest.raises(ValueError, match="tau_max must be"):
        ObservationHistory(law=True, tau_max=float("nan"))


BC = {"n_steps": 16, "batch_size": 64, "policy_kwargs": {"net_arch": [16, 16]},
      "env_kwargs": {"episode_duration": 0.5}, "env_wrapper": LAW_WRAPPER,
      "bc": {"n_envs": 4, "steps_per_env": 100, "epochs": 2, "critic_warmup_steps": 0}}  # fmt: skip


def _bc_opts(tmp_path, **kw):
    base = {"algo": "ppo", "out": tmp_path / "run", "config": dict(BC), "bc": True,
            "timesteps": 0, "n_envs": 4, "eval_episodes": 2, "eval_freq": 64,
            "eval_duration": 0.5, "progress_bar": False}  # fmt: skip
    base.update(kw)
    return TrainOptions(**base)


def test_behaviour_cloning_through_the_wrapper_gives_an_agent_told_each_alpha(tmp_path):
    """``pendubot train --bc`` with the wrapper: the expert's data went through it (the
    clone's file records the terms and an 8-d space); the loaded agent's action on a raw
    observation is the model's on the normalised, extended one (the terms of its training
    alpha 0.3); make_policy's copy for alpha 0.6 acts with the 0.6 expert's terms."""
    from agents.rl.imitation import deterministic_action

    res = train(_bc_opts(tmp_path))
    meta = read_metadata(res.model_path)
    assert meta["observation_history"]["law"] is True
    assert meta["observation_history"]["tau_max"] == 4.0
    assert meta["observation_space"]["shape"] == [8]
    agent = load_agent("auto", res.model_path)
    assert isinstance(agent, SB3Agent) and agent.alpha == 0.3
    fast = make_policy(f"ppo:{res.model_path}", alpha=0.6)
    obs, _ = PendubotTrackEnv(**V2_REWARD).reset(seed=3)
    for policy, alpha in ((agent, 0.3), (fast, 0.6)):
        action, state = policy.predict(obs)
        s = sliding_feature(obs[None], _expert(alpha).surface)[0]
        extended = np.append(obs, np.float32([s, 0.0]))[None]  # u1 = 0 at a first observation
        x = agent.normalize_obs(extended)
        expected = deterministic_action(agent.model, np.asarray(x, np.float32))
        np.testing.assert_array_equal(action, np.asarray(expected).reshape(-1))
        assert state.law_u1.shape == (1,)


def test_a_frame_stack_with_expert_data_is_refused_before_any_file(tmp_path):
    cfg = {**BC, "frame_stack": 2}
    with pytest.raises(UsageError, match="frame_stack cannot be combined with --bc"):
        train(_bc_opts(tmp_path, config=cfg))
    assert not (tmp_path / "run").exists()


def test_the_batched_env_gives_the_wrapper_its_dt_and_torque_limit():
    """The expert behind the terms is the env's: another dt and tau_max reach it."""
    venv = VecSuperTwistingTerms(PendubotSB3VecEnv(2, dt=0.02, tau_max=3.0, **SHORT))
    assert (venv.bank.dt, venv.bank.tau_max) == (0.02, 3.0)
    assert venv.bank.expert(0.3).dt == 0.02 and venv.bank.expert(0.3).tau_max == 3.0

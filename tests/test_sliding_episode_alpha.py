"""The sliding feature designed for the episode's reference frequency (``episode_alpha``): the
appended ``|sigma|^(1/2) sign(sigma)`` is that of an independently built expert for the
episode's alpha (and the design feature's at 0.3), the single and vector wrappers agree bit
for bit across autoresets and alpha changes, terminal observations are the finished
episode's, the inputs ``predict`` rebuilds are the training pipeline's, and a trained model is
told each condition's alpha."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from history_pipeline import (
    assert_inputs_follow,
    assert_lockstep,
    frozen_pipeline,
    train_tiny_ppo,
    varying_reference_pair,
)

from agents.policies.obs_history import FREQUENCY_WRAPPER, SLIDING_WRAPPER, ObservationHistory
from agents.policies.registry import make_policy
from agents.policies.sb3_models import SB3Agent, load_agent, read_metadata
from agents.policies.sliding_obs import (
    SlidingVariableObservation,
    VecSlidingVariable,
    append_sliding,
    sliding_feature,
)
from agents.rl.randomized_vec_env import RandomizedSB3VecEnv
from controllers.policy import SuperTwistingExpert
from pendubot_env.config import V2_REWARD
from pendubot_env.env import PendubotTrackEnv
from pendubot_env.params import ExosystemParams

SHORT = {"episode_duration": 0.3, **V2_REWARD}  # 30 steps: several autoresets per run
ALPHAS = (0.15, 0.6)
EPISODE = {SLIDING_WRAPPER: {"episode_alpha": True}}


def _surface(alpha: float):
    """The sliding surface of the package's expert for ``alpha``, built here from its
    documented design (computed manifold, the paper's gains) rather than through a bank."""
    return SuperTwistingExpert(manifold="computed", gains="paper", alpha=alpha).surface


@pytest.mark.parametrize("alpha", [0.3, 0.6])
def test_the_feature_is_the_episodes_experts_and_the_design_ones_at_0_3(alpha):
    """Random torques for 70 steps across two autoresets: every appended value is, exactly,
    the feature on the surface of an expert built for the episode's alpha (the same float64
    cast to float32). At 0.3 it is the design feature bit for bit (an env at the design
    frequency sees no change); at 0.6 the design feature differs by more than 1e-3 on some
    step (the manifolds differ by O(alpha^2 - 0.3^2)), so a wrapper that ignored the
    episode's alpha would fail."""
    env = SlidingVariableObservation(
        PendubotTrackEnv(exo=ExosystemParams(alpha=alpha), **SHORT), episode_alpha=True
    )
    own, design = _surface(alpha), _surface(0.3)
    rng = np.random.default_rng(1)
    obs, _ = env.reset(seed=2)
    resets, gap = 0, 0.0
    for _ in range(70):
        raw = obs[None, :6]
        assert obs.shape == (7,) and obs in env.observation_space
        assert obs[6] == np.float32(sliding_feature(raw, own)[0])
        gap = max(gap, abs(float(sliding_feature(raw)[0]) - float(obs[6])))
        if alpha == 0.3:
            assert obs[6] == np.float32(sliding_feature(raw, design)[0])
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        if terminated or truncated:
            obs, _ = env.reset()
            resets += 1
    assert resets == 2
    assert (gap > 1e-3) == (alpha != 0.3)


def test_the_vector_wrapper_equals_the_single_one_across_autoresets_and_alphas():
    """DummyVecEnv of the single wrapper over ReferenceVariation envs (each autoreset draws
    an alpha) against VecSlidingVariable over a DummyVecEnv of the same envs: equal
    observations, rewards, dones and terminal observations bit for bit over 100 steps. The
    single wrapper computes a terminal observation before its env resets, so the match says
    that the vector form's is the finished episode's alpha."""
    single, vec = varying_reference_pair(
        partial(SlidingVariableObservation, episode_alpha=True),
        partial(VecSlidingVariable, episode_alpha=True),
        3,
        ALPHAS,
        **SHORT,
    )
    single.seed(7)
    vec.seed(7)
    seen = assert_lockstep(single, vec, np.random.default_rng(0), 100)
    assert sum(int(np.sum(d)) for _, d, _ in seen) >= 9
    met = {float(e.alpha) for e in vec.venv.get_attr("episode_exo")}
    assert vec.bank is not None and len(met) == 3  # drawn from the range, not the design's
    assert all(ALPHAS[0] <= a <= ALPHAS[1] for a in met)


def test_on_the_randomised_vec_env_each_row_has_its_alphas_surface():
    """Over RandomizedSB3VecEnv (each group redraws alpha at a block's end): every row's
    feature is on the surface of an expert for the row's row_alpha, and a done row's
    terminal observation on the finished episode's."""
    n = 4
    base = RandomizedSB3VecEnv(n, n_groups=2, alpha=ALPHAS, block_steps=9, **SHORT)
    venv = VecSlidingVariable(base, episode_alpha=True)
    venv.seed(1)
    surfaces: dict[float, object] = {}

    def surface(a):
        return surfaces.setdefault(float(a), _surface(float(a)))

    obs = venv.reset()
    rng = np.random.default_rng(3)
    drawn, terminal = set(), 0
    for _ in range(27):
        alphas = base.row_alpha.copy()
        drawn |= set(alphas.tolist())
        for i in range(n):
            assert obs[i, 6] == np.float32(sliding_feature(obs[i : i + 1], surface(alphas[i]))[0])
        obs, _, dones, infos = venv.step(rng.uniform(-1, 1, (n, 1)).astype(np.float32))
        for i in np.flatnonzero(dones):
            term = infos[i]["terminal_observation"]
            assert term[6] == np.float32(sliding_feature(term[None], surface(alphas[i]))[0])
            terminal += 1
    assert len(drawn) >= 4 and terminal >= n  # block ends redrew alpha, episodes ended


@pytest.mark.parametrize(("stack", "frequency"), [(1, False), (2, True)], ids=["alone", "all"])
def test_inputs_equal_the_training_pipelines_observations(stack, frequency):
    """``env -> [VecReferenceFrequency] -> VecSlidingVariable(episode_alpha) -> VecNormalize
    -> [VecFrameStack]`` (frozen, non-trivial statistics) over the randomised env against
    :meth:`ObservationHistory.inputs` fed the raw observations, the dones and each row's
    alpha: equal bit for bit over 60 steps across block ends; without alpha, a clear
    error."""
    n = 4
    h = ObservationHistory(
        frame_stack=stack, frequency=frequency, sliding=True, sliding_episode_alpha=True
    )
    assert h.needs_alpha
    base = RandomizedSB3VecEnv(n, n_groups=2, alpha=ALPHAS, block_steps=11, **SHORT)
    rng = np.random.default_rng(4)
    venv, vn, d = frozen_pipeline(h, base, VecSlidingVariable, rng)
    assert d == 7 + int(frequency)
    venv.seed(5)
    ends, state, raw = assert_inputs_follow(h, venv, vn, rng, 60, lambda: base.row_alpha)
    assert ends >= n
    with pytest.raises(ValueError, match="pass alpha"):
        h.inputs(raw, state, None, None)


def test_the_zoo_keyword_and_its_record():
    h = ObservationHistory.from_hyperparams({"env_wrapper": EPISODE}, 0.01)
    assert h == ObservationHistory(sliding=True, sliding_episode_alpha=True)
    assert h.to_json()["sliding_episode_alpha"] is True
    assert ObservationHistory.from_json(h.to_json()) == h
    both = ObservationHistory.from_hyperparams({"env_wrapper": [FREQUENCY_WRAPPER, EPISODE]}, 0.01)
    assert both.frequency and both.sliding_episode_alpha and both.frame_dim(6) == 8
    # off: the record of the models written before the option existed, and alpha not needed
    plain = ObservationHistory(sliding=True)
    assert "sliding_episode_alpha" not in plain.to_json() and not plain.needs_alpha
    with pytest.raises(ValueError, match="sliding_episode_alpha must be a bool"):
        bad = {SLIDING_WRAPPER: {"episode_alpha": "yes"}}
        ObservationHistory.from_hyperparams({"env_wrapper": bad}, 0.01)
    with pytest.raises(ValueError, match="option of the sliding feature"):
        ObservationHistory(sliding_episode_alpha=True)
    with pytest.raises(TypeError, match="episode_alpha must be a bool"):
        SlidingVariableObservation(PendubotTrackEnv(**SHORT), episode_alpha=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="both alpha and bank"):
        append_sliding(np.zeros((1, 6)), alpha=0.3)


def test_a_trained_model_is_told_each_conditions_alpha(tmp_path):
    """pendubot train with ``episode_alpha``: the file records it; the loaded agent acts, on a
    raw observation, as its network does on the observation extended by the feature of its
    training alpha 0.3, and make_policy's copy for 0.6 with 0.6's feature."""
    from agents.rl.imitation import deterministic_action

    res = train_tiny_ppo(tmp_path / "run", [EPISODE])
    meta = read_metadata(res.model_path)
    assert meta["observation_history"]["sliding_episode_alpha"] is True
    agent = load_agent("auto", res.model_path)
    assert isinstance(agent, SB3Agent) and agent.alpha == 0.3
    told = make_policy(f"ppo:{res.model_path}", alpha=0.6)
    obs, _ = PendubotTrackEnv(**V2_REWARD).reset(seed=3)
    for policy, alpha in ((agent, 0.3), (told, 0.6)):
        action, _ = policy.predict(obs)
        s = sliding_feature(obs[None], _surface(alpha))[0]
        extended = np.append(obs, np.float32(s))[None]
        x = extended if agent.normalize_obs is None else agent.normalize_obs(extended)
        expected = deterministic_action(agent.model, np.asarray(x, np.float32))
        np.testing.assert_array_equal(action, np.asarray(expected).reshape(-1))

"""Observation history (frame stack, error integral): the inputs that ``predict`` rebuilds
from raw observations are the training pipeline's observations, and a trained model carries
its history through ``pendubot train``, ``save_agent`` and ``load_agent``."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

from agents.evaluation.rollout import rollout
from agents.outputs import UsageError
from agents.policies.integral_obs import VecErrorIntegral
from agents.policies.obs_history import INTEGRAL_WRAPPER, ObservationHistory
from agents.policies.sb3_models import SB3Agent, load_agent, read_metadata
from agents.rl.config import TrainOptions
from agents.rl.train import train
from agents.rl.vec_env import PendubotSB3VecEnv
from pendubot_env.config import V2_REWARD
from pendubot_env.env import PendubotTrackEnv

SHORT = {"episode_duration": 0.3, **V2_REWARD}  # 30 steps: several autoresets per run


@pytest.mark.parametrize(
    ("stack", "integral", "leak"),
    [(1, True, 0.2), (3, False, 0.2), (3, True, 0.2), (1, True, None)],
    ids=["integral", "stack", "both", "true-integral"],
)
def test_inputs_equal_the_training_pipelines_observations_across_autoresets(stack, integral, leak):
    """The SB3 pipeline ``env -> VecErrorIntegral -> VecNormalize -> VecFrameStack`` (frozen,
    non-trivial statistics) against :meth:`ObservationHistory.inputs` fed the raw observations
    and each step's dones as ``episode_start``: equal bit for bit over 100 steps
    with 30-step episodes (both run the same float32/float64 operations in the same order);
    ``leak`` None is the integral without a leak."""
    n = 3
    h = ObservationHistory(frame_stack=stack, integral=integral, leak_time=leak, clip=0.5)
    base = PendubotSB3VecEnv(n, **SHORT)
    inner = VecErrorIntegral(base, leak_time=leak, clip=0.5) if integral else base
    vn = VecNormalize(inner, norm_reward=False, training=False)
    rng = np.random.default_rng(4)
    d = 6 + int(integral)
    vn.obs_rms.mean = rng.normal(0.0, 0.3, d)
    vn.obs_rms.var = rng.uniform(0.5, 2.0, d)
    venv = VecFrameStack(vn, stack) if stack > 1 else vn
    venv.seed(5)
    obs = venv.reset()
    raw = vn.get_original_obs()[:, :6]
    x, state = h.inputs(raw, None, None, vn.normalize_obs)
    np.testing.assert_array_equal(x, obs)
    assert x.shape == (n, stack * d)
    ends = 0
    for _ in range(100):
        obs, _, dones, _ = venv.step(rng.uniform(-1, 1, (n, 1)).astype(np.float32))
        # a done row's observation is the next episode's first: SB3's rollouts pass this
        # step's dones as the episode_start of the next predict
        x, state = h.inputs(vn.get_original_obs()[:, :6], state, dones, vn.normalize_obs)
        np.testing.assert_array_equal(x, obs)
        ends += int(dones.sum())
    assert ends >= 3 * n  # every row restarted at least three times


def test_the_zoo_keys_give_the_history_and_anything_else_is_a_clear_error():
    assert ObservationHistory.from_hyperparams({}, 0.01) is None
    assert ObservationHistory.from_hyperparams({"frame_stack": 4}, 0.01) == ObservationHistory(
        frame_stack=4
    )
    for form in (INTEGRAL_WRAPPER, [INTEGRAL_WRAPPER], {INTEGRAL_WRAPPER: None}):
        h = ObservationHistory.from_hyperparams({"env_wrapper": form}, 0.02)
        assert h == ObservationHistory(integral=True, dt=0.02)
    h = ObservationHistory.from_hyperparams(
        {"env_wrapper": [{INTEGRAL_WRAPPER: {"leak_time": 2.0, "clip": 0.3}}], "frame_stack": 2},
        0.01,
    )
    assert (h.frame_stack, h.integral, h.leak_time, h.clip) == (2, True, 2.0, 0.3)
    assert h.decay == pytest.approx(np.exp(-0.01 / 2.0), rel=1e-15)
    # leak_time null: the true integral, a decay of exactly 1, recorded as strict JSON
    h = ObservationHistory.from_hyperparams(
        {"env_wrapper": [{INTEGRAL_WRAPPER: {"leak_time": None}}]}, 0.01
    )
    assert h is not None and (h.integral, h.leak_time, h.decay) == (True, None, 1.0)
    record = json.loads(json.dumps(h.to_json(), allow_nan=False))
    assert record["leak_time"] is None and ObservationHistory.from_json(record) == h
    with pytest.raises(ValueError, match="or None for no leak"):
        ObservationHistory(integral=True, leak_time=float("inf"))
    with pytest.raises(ValueError, match=r"env_wrapper must be .agents\.policies\.integral_obs"):
        ObservationHistory.from_hyperparams({"env_wrapper": "gymnasium.wrappers.TimeLimit"}, 0.01)
    with pytest.raises(ValueError, match="takes \\['leak_time', 'clip'\\]"):
        ObservationHistory.from_hyperparams({"env_wrapper": {INTEGRAL_WRAPPER: {"dt": 1}}}, 0.01)
    for bad in (0, 1.5, True, "2"):
        with pytest.raises(ValueError, match="frame_stack must be an integer >= 1"):
            ObservationHistory(frame_stack=bad)
    with pytest.raises(ValueError, match="leak_time"):
        ObservationHistory(integral=True, leak_time=0.0)
    h = ObservationHistory(frame_stack=2)
    _, state = h.inputs(np.zeros((2, 6), np.float32), None, None, None)
    with pytest.raises(ValueError, match="state holds 2 rows, the observation 3"):
        h.inputs(np.zeros((3, 6), np.float32), state, None, None)


TINY = {"n_steps": 32, "batch_size": 64, "n_epochs": 1, "policy_kwargs": {"net_arch": [8, 8]},
        "env_kwargs": {"episode_duration": 0.5}, "frame_stack": 3,
        "env_wrapper": {INTEGRAL_WRAPPER: {"leak_time": 1.0}}}  # fmt: skip


def _opts(tmp_path, **kw):
    base = {"algo": "ppo", "out": tmp_path / "run", "config": dict(TINY), "timesteps": 128,
            "n_envs": 4, "eval_episodes": 2, "eval_freq": 64, "eval_duration": 0.5,
            "progress_bar": False}  # fmt: skip
    base.update(kw)
    return TrainOptions(**base)


def test_a_trained_history_model_loads_and_predicts_as_it_was_evaluated(tmp_path):
    """pendubot train with frame_stack 3 and the integral: the file records the history, the
    model's space is 3 x 7, load_agent's predict takes raw (6,) observations and threads its
    state (a rollout runs), and its actions equal those of the in-training evaluation policy
    (agents.rl.imitation.RawObsPolicy with the same history) over a whole episode."""
    from agents.rl.imitation import RawObsPolicy

    res = train(_opts(tmp_path))
    meta = read_metadata(res.model_path)
    assert meta["observation_history"] == {"frame_stack": 3, "integral": True,
                                           "leak_time": 1.0, "clip": 1.0, "dt": 0.01}  # fmt: skip
    assert meta["observation_space"]["shape"] == [21]
    assert len(meta["obs_normalization"]["mean"]) == 7  # one frame's statistics
    agent = load_agent("auto", res.model_path)
    assert isinstance(agent, SB3Agent) and agent.history is not None
    norm = agent.normalize_obs
    ref = RawObsPolicy(agent.model, norm, history=agent.history)
    env = PendubotTrackEnv(episode_duration=0.5, **V2_REWARD)
    obs, _ = env.reset(seed=2)
    s1 = s2 = None
    start = np.ones(1, bool)
    actions = []
    for _ in range(50):
        a1, s1 = agent.predict(obs, s1, start)
        a2, s2 = ref.predict(obs[None], s2, start)
        np.testing.assert_array_equal(a1, a2.reshape(-1))
        assert a1.shape == (1,)
        actions.append(float(a1[0]))
        start = np.zeros(1, bool)
        obs, _, term, trunc, _ = env.step(a1)
        if term or trunc:
            break
    # agents.evaluation.rollout threads the state the same way: the same torques (float32 actions
    # scaled to N m in float64)
    traj = rollout(PendubotTrackEnv(episode_duration=0.5, **V2_REWARD), agent, seed=2)
    np.testing.assert_allclose(traj.torque, np.array(actions) * traj.tau_max, rtol=1e-12)
    with pytest.raises(ValueError, match=r"shape \(6,\) or \(N, 6\)"):
        agent.predict(np.zeros(21, np.float32))


def test_a_history_record_that_does_not_match_the_space_is_refused(tmp_path):
    res = train(_opts(tmp_path))
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(res.model_path) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "pendubot.json":
                meta = json.loads(data)
                meta["observation_history"]["frame_stack"] = 2
                data = json.dumps(meta).encode()
            dst.writestr(item, data)
    with pytest.raises(ValueError, match=r"observation_space .* does not match"):
        read_metadata(bad)


@pytest.mark.parametrize(
    ("kw", "flag"),
    [({"bc": True}, "--bc"), ({"residual": 0.5}, "--residual"),
     ({"algo": "ppo_lstm"}, "--algo ppo_lstm")],
)  # fmt: skip
def test_a_stack_with_expert_data_a_history_with_a_residual_or_an_lstm_is_refused_before_any_file(
    tmp_path, kw, flag
):
    cfg = dict(TINY)
    if kw.get("algo") == "ppo_lstm":
        cfg["policy_kwargs"] = {"net_arch": [8]}
    with pytest.raises(UsageError, match=f"cannot be combined with {flag}"):
        train(_opts(tmp_path, config=cfg, **kw))
    assert not (tmp_path / "run").exists()

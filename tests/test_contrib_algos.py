"""The algorithm registry and sb3-contrib's RecurrentPPO, TQC and CrossQ: each trains with
``pendubot train``, loads through the safe loader and is scored by the package's evaluation.

Budgets are a few hundred env-steps: these tests check the plumbing, never learning."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

from agents import algos
from agents.algos import ALGO_NAMES, ALGORITHMS, get_algo
from agents.cli import main
from agents.evaluation.evaluate import run_conditions
from agents.evaluation.suite import quick_suite
from agents.policies import registry, sb3_models
from agents.policies.sb3_models import ALGOS, deterministic_action, load_agent
from agents.rl import callbacks, config, imitation, train
from agents.rl.config import TrainOptions, load_hyperparams

TINY = {
    "tqc": {"learning_starts": 50, "buffer_size": 1000, "batch_size": 32, "gradient_steps": 1,
            "policy_kwargs": {"net_arch": [8, 8], "n_critics": 2, "n_quantiles": 5},
            "env_kwargs": {"episode_duration": 0.5}},
    "crossq": {"learning_starts": 50, "buffer_size": 1000, "batch_size": 32, "gradient_steps": 1,
               "policy_kwargs": {"net_arch": [8, 8]}, "env_kwargs": {"episode_duration": 0.5}},
    "ppo_lstm": {"n_steps": 64, "batch_size": 64, "n_epochs": 1,
                 "policy_kwargs": {"net_arch": [8], "lstm_hidden_size": 8},
                 "env_kwargs": {"episode_duration": 0.5}},
}  # fmt: skip
CONTRIB = sorted(TINY)


def _obs(n: int = 4) -> np.ndarray:
    rng = np.random.default_rng(3)
    obs = rng.uniform(-0.3, 0.3, size=(n, 6)).astype(np.float32)
    obs[:, 0] += np.float32(np.pi / 2)
    return obs


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("contrib")
    out = {}
    for algo in CONTRIB:
        opts = TrainOptions(
            algo=algo, out=d / algo, config=TINY[algo], timesteps=128, n_envs=2,
            eval_episodes=1, eval_freq=64, eval_duration=0.5, progress_bar=False,
        )  # fmt: skip
        out[algo] = train.train(opts).model_path
    return out


@pytest.mark.parametrize("algo", CONTRIB)
def test_trains_loads_and_predicts_like_the_sb3_model(trained, algo):
    path = trained[algo]
    agent = load_agent(algo, path)
    assert agent.algo == algo and isinstance(agent.model, get_algo(algo).sb3_class())
    assert load_agent("auto", path).algo == algo
    cfg = json.loads((path.parent / "config.json").read_text())
    assert cfg["algo"] == algo and set(cfg["hyperparams"]) <= set(cfg["sources"])
    # the safe loader's model acts as SB3's own (unsafe, cloudpickle) load of the same file
    native = ALGOS[algo].load(path, device="cpu")
    obs = _obs()
    starts = np.ones(len(obs), bool)
    action, state = agent.predict(obs, state=None, episode_start=starts)
    expected, native_state = native.predict(
        agent.normalize_obs(obs), state=None, episode_start=starts, deterministic=True
    )
    np.testing.assert_array_equal(action, expected)
    assert action.shape == (4, 1) and np.all(np.abs(action) <= 1.0)
    if algo == "ppo_lstm":
        # the LSTM state is what predict threads: (h, c), one row per observation
        assert state is not None and len(state) == 2 and state[0].shape[1] == len(obs)
        np.testing.assert_array_equal(state[0], native_state[0])
        again, _ = agent.predict(obs, state=state, episode_start=np.zeros(4, bool))
        # with memory the same observation can give another action (here it does)
        assert not np.array_equal(again, action)
    else:
        assert state is None
        np.testing.assert_array_equal(deterministic_action(agent.model, agent.normalize_obs(obs)),
                                      expected)  # fmt: skip


@pytest.mark.parametrize("algo", CONTRIB)
def test_scored_by_the_same_evaluation(trained, algo, tmp_path, capsys):
    suite = quick_suite()
    res = run_conditions(f"{algo}:{trained[algo]}", suite.conditions[:1], duration=1.0)
    assert len(res) == 1 and res[0].policy == f"{algo}:{trained[algo]}"
    # 1 s is inside the metrics' transient window: the torque is scored, the RMS is not
    assert 0.0 < res[0].metrics["peak_torque"] <= 4.0
    out = tmp_path / "ev.json"
    rc = main(["evaluate", "--policy", f"{algo}:{trained[algo]}", "--episodes", "1",
               "--json", str(out)])  # fmt: skip
    assert rc == 0 and out.is_file()
    assert algo in capsys.readouterr().out


def test_recurrent_algorithms_refuse_behaviour_cloning(tmp_path):
    with pytest.raises(ValueError, match="--bc does not support ppo_lstm"):
        TrainOptions(algo="ppo_lstm", out=tmp_path, bc=True)
    with pytest.raises(ValueError, match="prefill needs an off-policy"):
        TrainOptions(algo="ppo_lstm", out=tmp_path, prefill=10)
    TrainOptions(algo="tqc", out=tmp_path, prefill=10)  # off-policy: accepted


def test_one_registry_is_used_everywhere():
    """No module but agents/algos.py lists algorithms: the others take the registry's names
    (an ``ast`` scan for a literal tuple/list/dict of algorithm names elsewhere)."""
    assert registry.SB3_ALGOS == ALGO_NAMES == tuple(ALGORITHMS)
    assert set(ALGOS) == set(ALGORITHMS)
    assert {"ppo", "sac", "td3", "tqc", "crossq", "ppo_lstm"} | {
        "sbx_sac",
        "sbx_td3",
        "sbx_tqc",
        "sbx_crossq",
    } == set(ALGO_NAMES)
    names = set(ALGO_NAMES)
    for mod in (sb3_models, registry, imitation, config, callbacks, train):
        tree = ast.parse(Path(mod.__file__).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Tuple | ast.List | ast.Set):
                elts = {e.value for e in node.elts if isinstance(e, ast.Constant)}
                assert len(elts & names) < 2, (mod.__name__, node.lineno)
            if isinstance(node, ast.Name) and node.id in {"PPO", "SAC", "TD3"}:
                raise AssertionError(f"{mod.__name__}:{node.lineno} names {node.id}")
    # each entry has a hyperparameter file with both env ids, and an importable class
    for spec in ALGORITHMS.values():
        assert (config.HYPERPARAMS_DIR / spec.hyperparams).is_file()
        for env_id in ("PendubotTrack-v0", "PendubotTrack-v1"):
            hp, _ = load_hyperparams(spec.name, env_id=env_id)
            assert hp.get("policy", spec.policy) == spec.policy
        assert spec.policy in spec.sb3_class().policy_aliases
    with pytest.raises(ValueError, match="algo must be one of"):
        algos.get_algo("dqn")

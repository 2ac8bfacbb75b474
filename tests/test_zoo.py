"""RL Zoo interoperability: the hyperparameter files are the Zoo's YAML, the Zoo trains from
them in a subprocess, and the model it writes loads with ``load_agent`` and evaluates with
``pendubot evaluate --policy ppo:PATH``."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.running_mean_std import RunningMeanStd

from agents.algos import ALGORITHMS
from agents.cli import main
from agents.policies.sb3_models import load_agent
from agents.rl.config import HYPERPARAMS_DIR, load_hyperparams, read_config
from agents.zoo import (
    entry_to_yaml,
    parse_entry,
    policy_kwargs_from_zoo,
    policy_kwargs_to_zoo,
    read_hyperparams_file,
    read_vecnormalize,
)
from pendubot_env import ENV_ID, ENV_ID_V1, ENV_ID_V2

ROOT = Path(__file__).resolve().parents[1]


def zoo_train(conf: Path, cwd: Path, algo: str = "ppo", n: int = 2000) -> Path:
    """``python -m rl_zoo3.train`` as a user runs it; returns the model it saved."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", algo, "--env", ENV_ID,
           "--gym-packages", "pendubot_env", "--conf-file", str(conf), "-n", str(n),
           "--log-folder", str(cwd / "logs"), "--seed", "0", "--eval-freq", "-1"]  # fmt: skip
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (model,) = (cwd / "logs" / algo).glob(f"{ENV_ID}_*/{ENV_ID}.zip")
    return model


@pytest.mark.slow
def test_the_zoo_trains_from_our_file_and_its_model_loads_and_evaluates(tmp_path, capsys):
    model = zoo_train(HYPERPARAMS_DIR / "ppo.yml", tmp_path)
    agent = load_agent("ppo", model)
    assert agent.metadata["env_id"] == ENV_ID and agent.metadata["algo"] == "ppo"
    # the Zoo used the v0 entry: its policy_kwargs and env_kwargs, reward-only normalisation
    hp, _ = load_hyperparams("ppo", env_id=ENV_ID)
    assert agent.metadata["policy_kwargs"] == hp["policy_kwargs"]
    assert agent.metadata["env_kwargs"] == hp["env_kwargs"]
    assert agent.metadata["obs_normalization"] is None
    assert agent.model.num_timesteps >= 2000
    # the safe loader gives SB3's own (unsafe) load of the Zoo's file, action for action
    obs = np.array([[1.5, 0.1, 0, 0, 0, 1], [1.6, -0.2, 0.3, 0, 0.5, 0.8]], np.float32)
    expected = PPO.load(model, device="cpu").predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(agent.predict(obs)[0], expected)
    rc = main(["evaluate", "--policy", f"ppo:{model}", "--episodes", "1"])
    assert rc == 0 and "success_rate" in capsys.readouterr().out


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_every_file_is_the_zoos_dialect(algo):
    """What the Zoo does to an entry (``eval`` of policy_kwargs with ``nn`` in scope) gives
    the values we parse without ``eval``."""
    for env_id, (raw, sources) in read_hyperparams_file(
        HYPERPARAMS_DIR / ALGORITHMS[algo].hyperparams
    ).items():
        assert env_id in (ENV_ID, ENV_ID_V1, ENV_ID_V2)
        ours = parse_entry(raw, env_id)
        if isinstance(raw.get("policy_kwargs"), str):
            zoo = eval(raw["policy_kwargs"], {"nn": th.nn, "dict": dict})  # the Zoo's way
            names = {"relu": th.nn.ReLU, "tanh": th.nn.Tanh}
            mine = dict(ours["policy_kwargs"])
            if "activation_fn" in mine:
                mine["activation_fn"] = names[mine["activation_fn"]]
            assert mine == zoo
        assert set(raw) == set(sources) and all(sources.values())


def test_policy_kwargs_are_parsed_without_eval():
    s = "dict(log_std_init=-2, ortho_init=False, activation_fn=nn.ReLU, net_arch=[64, 64])"
    pk = policy_kwargs_from_zoo(s)
    assert pk == {"log_std_init": -2, "ortho_init": False, "activation_fn": "relu",
                  "net_arch": [64, 64]}  # fmt: skip
    assert policy_kwargs_from_zoo(policy_kwargs_to_zoo(pk)) == pk
    for bad in ("__import__('os').system('true')", "dict(a=open('x'))", "[1, 2]", "dict(**x)"):
        with pytest.raises(ValueError, match="policy_kwargs"):
            policy_kwargs_from_zoo(bad)


@pytest.mark.parametrize(
    "expr",
    [
        "__import__('os').system('touch pwned').ReLU",  # the Zoo evals this string
        "os.ReLU",
        "x.nn.ReLU",
        "torch.nn.functional.ReLU",
        "nn.Module.ReLU",
    ],
)
def test_only_nn_and_torch_nn_activation_classes_are_accepted(expr):
    with pytest.raises(ValueError, match="unsupported expression"):
        policy_kwargs_from_zoo(f"dict(activation_fn={expr})")
    for ok in ("nn.ReLU", "torch.nn.ReLU"):
        assert policy_kwargs_from_zoo(f"dict(activation_fn={ok})") == {"activation_fn": "relu"}


def test_an_entry_written_reads_back_with_its_sources(tmp_path):
    hp, sources = load_hyperparams("sac", env_id=ENV_ID_V1)
    hp = {**hp, "learning_rate": 1e-05, "train_freq": [1, "episode"]}
    sources = {**sources, "learning_rate": "ours: tuned # trial 3"}
    path = tmp_path / "best.yml"
    path.write_text(entry_to_yaml(ENV_ID_V1, hp, sources, header="a header\nof two lines"))
    ((raw, back_sources),) = read_hyperparams_file(path).values()
    assert parse_entry(raw, "x") == hp and back_sources == sources
    # pendubot train --config takes the entry of its --env from such a file
    assert read_config(path, ENV_ID_V1) == hp
    with pytest.raises(ValueError, match="none for PendubotTrack-v0"):
        read_config(path, ENV_ID)


def test_vecnormalize_statistics_are_read_without_unpickling_code(tmp_path):
    rms = RunningMeanStd(shape=(6,))
    rms.update(np.random.default_rng(0).normal(1.0, 2.0, (50, 6)))
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ENV_ID)]), clip_obs=7.0)
    venv.obs_rms = rms
    venv.save(str(tmp_path / "vn.pkl"))
    got = read_vecnormalize(tmp_path / "vn.pkl")
    assert got["norm_obs"] and got["clip_obs"] == 7.0
    np.testing.assert_array_equal(got["mean"], rms.mean)
    np.testing.assert_array_equal(got["var"], rms.var)

    class Evil:
        def __reduce__(self):
            return (os.system, ("touch " + str(tmp_path / "pwned"),))

    (tmp_path / "evil.pkl").write_bytes(pickle.dumps({"norm_obs": Evil()}))
    with pytest.raises(ValueError, match="VecNormalize"):
        read_vecnormalize(tmp_path / "evil.pkl")
    assert not (tmp_path / "pwned").exists()

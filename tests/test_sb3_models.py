"""Saving and loading SB3 agents: round trip, observation normalisation, clear errors, and
one evaluation path for the expert and an SB3 model."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.running_mean_std import RunningMeanStd

import pendubot_env  # noqa: F401  (registers the env)
from agents.evaluation.evaluate import run_conditions
from agents.evaluation.metrics import MetricsConfig, compute_metrics
from agents.evaluation.rollout import rollout
from agents.evaluation.suite import quick_suite
from agents.policies.sb3_models import (
    METADATA_NAME,
    PredictOnlyOptimizer,
    deterministic_action,
    load_agent,
    read_metadata,
    save_agent,
    shipped_agents,
)
from pendubot_env import ENV_ID

ALGOS = {"ppo": PPO, "sac": SAC, "td3": TD3}


def _model(algo: str, env_id: str = ENV_ID, seed: int = 0):
    env = gym.make(env_id)
    kw = {"n_steps": 16, "batch_size": 16} if algo == "ppo" else {"buffer_size": 100}
    return ALGOS[algo](
        "MlpPolicy", env, seed=seed, device="cpu",
        policy_kwargs={"net_arch": [8, 8], "activation_fn": th.nn.Tanh}, **kw,
    )  # fmt: skip


def _obs(n: int = 5) -> np.ndarray:
    rng = np.random.default_rng(3)
    obs = rng.uniform(-0.3, 0.3, size=(n, 6)).astype(np.float32)
    obs[:, 0] += np.float32(np.pi / 2)
    return obs


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> dict[str, tuple[object, Path]]:
    d = tmp_path_factory.mktemp("models")
    out = {}
    for algo in ALGOS:
        m = _model(algo)
        out[algo] = (m, save_agent(m, d / algo, algo=algo, env_kwargs={"episode_duration": 10.0}))
    return out


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_round_trip_predicts_exactly_like_the_model(saved, algo):
    model, path = saved[algo]
    agent = load_agent(algo, path)
    obs = _obs()
    expected = model.predict(obs, deterministic=True)[0]
    action, state = agent.predict(obs, state=None, episode_start=np.ones(5, bool))
    np.testing.assert_array_equal(action, expected)
    assert action.dtype == np.float32 and action.shape == (5, 1) and state is None
    single = agent.predict(obs[0])[0]
    np.testing.assert_array_equal(single, model.predict(obs[0], deterministic=True)[0])
    assert single.shape == (1,)
    assert load_agent("auto", path).algo == algo
    assert agent.env_kwargs == {"episode_duration": 10.0}


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_deterministic_action_equals_predict(saved, algo):
    model, _ = saved[algo]
    obs = _obs(7)
    np.testing.assert_array_equal(
        deterministic_action(model, obs), model.predict(obs, deterministic=True)[0]
    )


def _same_state(a, b) -> bool:
    """Two optimiser state dicts equal, tensors by value."""
    if isinstance(a, th.Tensor) or isinstance(b, th.Tensor):
        return isinstance(a, th.Tensor) and isinstance(b, th.Tensor) and th.equal(a, b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_state(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same_state(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def test_a_loaded_models_optimiser_keeps_the_saved_state_and_refuses_to_step(tmp_path):
    """load_agent builds no torch optimiser (its import of torch._dynamo was most of the
    load): the placeholder holds the saved state as it was (a trained model's Adam moments),
    gives it back for a save, refuses to step, and the model's policy_kwargs stay the saved
    ones (no optimiser class in them, so save_agent writes the same metadata)."""
    model = _model("ppo")
    model.learn(16)  # one update: Adam's moments are in the state
    saved_state = model.policy.optimizer.state_dict()
    assert saved_state["state"], "the optimiser should have stepped"
    agent = load_agent("ppo", save_agent(model, tmp_path / "ppo", algo="ppo", env_kwargs={}))
    opt = agent.model.policy.optimizer
    assert isinstance(opt, PredictOnlyOptimizer)
    assert _same_state(opt.state_dict(), saved_state)
    assert not _same_state(opt.state_dict(), {"state": {}, "param_groups": []})
    for refused in (opt.step, opt.zero_grad):
        with pytest.raises(RuntimeError, match="only predicts"):
            refused()
    assert agent.model.policy_kwargs == {"net_arch": [8, 8], "activation_fn": th.nn.Tanh}


def test_loading_a_ppo_model_does_not_import_torch_dynamo(saved):
    """A fresh interpreter that loads a PPO model and predicts with it has not imported
    torch._dynamo (1.2 CPU s, which torch's optimiser constructor pulls in)."""
    _, path = saved["ppo"]
    code = (
        "import sys, numpy as np\n"
        "from agents.policies.sb3_models import load_agent\n"
        f"agent = load_agent('ppo', {str(path)!r})\n"
        "agent.predict(np.zeros((3, 6), np.float32) + np.float32(0.1))\n"
        "print('torch' in sys.modules, 'torch._dynamo' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True False", out.stdout + out.stderr


def test_observation_normalisation_is_applied_to_raw_observations(tmp_path):
    model = _model("ppo")
    rms = RunningMeanStd(shape=(6,))
    rms.mean = np.array([1.5, 0.1, -0.2, 0.3, 0.0, 0.5])
    rms.var = np.array([0.04, 0.09, 1.0, 4.0, 0.5, 0.5])
    path = save_agent(model, tmp_path / "m.zip", algo="ppo", env_kwargs={}, obs_rms=rms,
                      clip_obs=5.0, epsilon=1e-8)  # fmt: skip
    agent = load_agent("ppo", path)
    obs = _obs()
    normed = np.clip((obs - rms.mean) / np.sqrt(rms.var + 1e-8), -5.0, 5.0).astype(np.float32)
    np.testing.assert_array_equal(
        agent.predict(obs)[0], model.predict(normed, deterministic=True)[0]
    )
    # and the normalisation matters: the raw observation gives another action
    assert not np.array_equal(agent.predict(obs)[0], model.predict(obs, deterministic=True)[0])


def test_run_directory_path_and_missing_suffix_are_accepted(saved, tmp_path):
    _, path = saved["ppo"]
    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_bytes(path.read_bytes())
    assert load_agent("ppo", run).path == run / "model.zip"
    assert load_agent("ppo", str(run / "model")).path == run / "model.zip"


def test_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        load_agent("ppo", tmp_path / "nope.zip")


def test_unknown_or_wrong_algo(saved):
    _, path = saved["ppo"]
    with pytest.raises(ValueError, match="algo must be one of"):
        load_agent("dqn", path)
    with pytest.raises(ValueError, match="holds a ppo model, not sac"):
        load_agent("sac", path)


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9])
def test_truncated_file_is_a_clear_value_error(saved, tmp_path, fraction):
    _, path = saved["sac"]
    data = path.read_bytes()
    bad = tmp_path / "trunc.zip"
    bad.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(ValueError, match=r"truncated|corrupt"):
        load_agent("sac", bad)


def test_corrupt_member_is_detected_by_its_crc(saved, tmp_path):
    _, path = saved["ppo"]
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("policy.pth")
    data = bytearray(path.read_bytes())
    # flip one byte inside the compressed data of policy.pth (after its local header)
    pos = info.header_offset + 30 + len(info.filename) + len(info.extra) + info.compress_size // 2
    data[pos] ^= 0xFF
    bad = tmp_path / "corrupt.zip"
    bad.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"corrupt|truncated"):
        load_agent("ppo", bad)


def test_plain_sb3_zip_without_metadata_is_refused(tmp_path):
    model = _model("td3")
    model.save(tmp_path / "plain.zip")
    with pytest.raises(ValueError, match=f"no {METADATA_NAME}"):
        load_agent("td3", tmp_path / "plain.zip")


def _rewrite_metadata(src: Path, dst: Path, **changes) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == METADATA_NAME:
                meta = json.loads(data)
                meta.update(changes)
                data = json.dumps(meta).encode()
            zout.writestr(item, data)


def test_other_env_version_is_refused(saved, tmp_path):
    _, path = saved["ppo"]
    # v1 and v2 exist now (so their models load); a version the package does not provide is
    # refused
    bad = tmp_path / "v9.zip"
    _rewrite_metadata(path, bad, env_id="PendubotTrack-v9")
    with pytest.raises(ValueError, match="PendubotTrack-v9"):
        load_agent("ppo", bad)
    for version in ("v1", "v2"):
        good = tmp_path / f"{version}.zip"
        _rewrite_metadata(path, good, env_id=f"PendubotTrack-{version}")
        assert load_agent("ppo", good).metadata["env_id"] == f"PendubotTrack-{version}"


def test_model_of_another_env_is_refused(tmp_path):
    model = _model("ppo", env_id="Pendulum-v1")
    path = save_agent(model, tmp_path / "pendulum.zip", algo="ppo", env_kwargs={})
    with pytest.raises(ValueError, match="observation_space"):
        load_agent("ppo", path)


def test_unknown_pickled_entry_is_refused(saved, tmp_path):
    _, path = saved["ppo"]
    bad = tmp_path / "pickled.zip"
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "data":
                d = json.loads(data)
                d["surprise"] = {":type:": "<class 'os.system'>", ":serialized:": "gAR9lC4="}
                data = json.dumps(d).encode()
            zout.writestr(item, data)
    with pytest.raises(ValueError, match="refusing to unpickle"):
        load_agent("ppo", bad)


def _rewrite_member(src: Path, dst: Path, member: str, change) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            zout.writestr(item, change(data) if item.filename == member else data)
    return dst


def test_a_malicious_pickle_in_the_weights_is_a_one_line_value_error(saved, tmp_path):
    import os
    import pickle

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {tmp_path / 'pwned'}",))

    _, path = saved["ppo"]
    bad = _rewrite_member(path, tmp_path / "evil.zip", "policy.pth", lambda _: pickle.dumps(Evil()))
    # before: a traceback ending in pickle.UnpicklingError (weights_only blocked the code)
    with pytest.raises(ValueError, match="refusing to unpickle"):
        load_agent("ppo", bad)
    assert not (tmp_path / "pwned").exists()


@pytest.mark.parametrize("value", ["cuda:7", "cpu", 3])
def test_sb3_data_with_a_device_entry_is_refused(saved, tmp_path, value):
    def add_device(data: bytes) -> bytes:
        return json.dumps({**json.loads(data), "device": value}).encode()

    _, path = saved["sac"]
    bad = _rewrite_member(path, tmp_path / "device.zip", "data", add_device)
    # before: AttributeError (or AssertionError: "Torch not compiled with CUDA enabled")
    with pytest.raises(ValueError, match="'device', which SB3 never saves"):
        load_agent("sac", bad)


def test_a_model_file_error_is_one_line_with_exit_code_2(saved, tmp_path, capsys):
    from agents.cli import main

    _, path = saved["ppo"]
    bad = _rewrite_member(
        path, tmp_path / "evil.zip", "policy.pth", lambda _: b"\x80\x04cos\nsystem\n."
    )
    assert main(["evaluate", "--policy", f"ppo:{bad}", "--episodes", "1"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln]
    assert len(err) == 1 and "refusing to unpickle" in err[0], err


def _normalized(tmp_path: Path, **changes) -> Path:
    model = _model("ppo")
    rms = RunningMeanStd(shape=(6,))
    good = save_agent(model, tmp_path / "good.zip", algo="ppo", env_kwargs={}, obs_rms=rms)
    norm = read_metadata(good)["obs_normalization"]
    return _rewrite_metadata_to(good, tmp_path / "bad.zip", obs_normalization={**norm, **changes})


def _rewrite_metadata_to(src: Path, dst: Path, **changes) -> Path:
    _rewrite_metadata(src, dst, **changes)
    return dst


@pytest.mark.parametrize(
    "changes",
    [
        {"clip_obs": float("nan")},
        {"clip_obs": -1.0},
        {"var": [-1.0] + [1.0] * 5},
        {"var": [float("nan")] * 6},
        {"mean": [float("inf")] + [0.0] * 5},
        {"var": [0.0] * 6, "epsilon": 0.0},
    ],
    ids=["nan-clip", "negative-clip", "negative-var", "nan-var", "inf-mean", "zero-std"],
)
def test_bad_normalisation_statistics_are_refused_at_load(tmp_path, changes):
    # before: they loaded, and predict() returned NaN for every observation
    with pytest.raises(ValueError, match="obs_normalization"):
        load_agent("ppo", _normalized(tmp_path, **changes))


def test_a_zoo_vecnormalize_with_nan_statistics_is_refused_at_load(tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    run = tmp_path / "ppo" / f"{ENV_ID}_1"
    (run / ENV_ID).mkdir(parents=True)
    _model("ppo").save(run / f"{ENV_ID}.zip")
    (run / ENV_ID / "args.yml").write_text(f"algo: ppo\nenv: {ENV_ID}\n")
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ENV_ID)]))
    venv.obs_rms.mean = np.full(6, np.nan)
    venv.save(str(run / ENV_ID / "vecnormalize.pkl"))
    with pytest.raises(ValueError, match="mean and var must be finite"):
        load_agent("ppo", run / f"{ENV_ID}.zip")


def test_read_metadata_records_env_and_policy(saved):
    _, path = saved["sac"]
    meta = read_metadata(path)
    assert meta["env_id"] == ENV_ID
    assert meta["algo"] == "sac"
    assert meta["policy_kwargs"]["activation_fn"] == "tanh"
    assert meta["observation_space"]["shape"] == [6]


def test_check_compatible(saved):
    agent = load_agent("ppo", saved["ppo"][1])
    agent.check_compatible(0.01, 4.0)
    with pytest.raises(ValueError, match="dt"):
        agent.check_compatible(0.001, 4.0)
    with pytest.raises(ValueError, match="tau_max"):
        agent.check_compatible(0.01, 2.0)


def test_shipped_agents_load_and_act():
    shipped = shipped_agents()
    # PPO and the methods the sweep does not train; the off-policy agents are SB3's (sac, td3)
    # or, once shipped from a sweep, SBX's (benchmarks.ship_agents retires the SB3 ones)
    assert {"ppo", "bc", "bc+ppo", "bc+dagger", "residual"} <= set(shipped)
    assert {"sac", "sbx_sac"} & set(shipped) and {"td3", "sbx_td3"} & set(shipped)
    for name, path in shipped.items():
        assert path.is_file(), name
        agent = load_agent("auto", path)
        action = agent.predict(_obs())[0]
        assert action.shape == (5, 1) and np.all(np.abs(action) <= 1.0), name


def test_expert_and_sb3_model_go_through_the_same_evaluation_path(saved):
    """``run_conditions`` scores an SB3 zip and the expert alike, and for the SB3 agent its
    batched result equals a single-env rollout scored by the same metrics (exactly: the
    batched kernel is bit-equal to the env, and the policy is deterministic)."""
    _, path = saved["ppo"]
    suite = quick_suite()
    cond = suite.conditions[0]
    kw = {"duration": suite.duration, "dt": suite.dt}
    res_sb3 = run_conditions(f"ppo:{path}", [cond], **kw)[0]
    res_exp = run_conditions("expert", [cond], **kw)[0]
    assert set(res_sb3.metrics) == set(res_exp.metrics)
    assert res_exp.metrics["success"]  # the expert tracks the nominal condition
    env = gym.make(ENV_ID, episode_duration=suite.duration)
    traj = rollout(env, load_agent("ppo", path), options={"state": cond.x0, "exo_state": cond.w0})
    single = compute_metrics(traj, MetricsConfig())
    for key, value in res_sb3.metrics.items():
        assert single[key] == pytest.approx(value, rel=1e-12, abs=1e-12), key

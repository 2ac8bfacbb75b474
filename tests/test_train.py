"""``pendubot train``: tiny-budget smoke runs, the run directory, seeded determinism, options.

Budgets are a few hundred env-steps: these tests check the plumbing, never learning."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch as th

from agents.algos import ALGO_NAMES
from agents.cli import main
from agents.policies.sb3_models import load_agent
from agents.rl.callbacks import eval_starts, evaluate_starts
from agents.rl.config import (
    HYPERPARAMS_DIR,
    TrainOptions,
    load_bc_config,
    load_hyperparams,
    read_config,
    vec_train_schedule,
)
from agents.rl.train import train
from agents.zoo import read_hyperparams_file
from pendubot_env import ENV_ID, ENV_ID_V1, ENV_ID_V2
from pendubot_env.config import V2_REWARD

ROOT = Path(__file__).resolve().parents[1]

TINY = {
    "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 1,
            "policy_kwargs": {"net_arch": [8, 8]}, "env_kwargs": {"episode_duration": 0.5}},
    "sac": {"learning_starts": 50, "buffer_size": 1000, "batch_size": 32, "gradient_steps": 1,
            "policy_kwargs": {"net_arch": [8, 8]}, "env_kwargs": {"episode_duration": 0.5}},
    "td3": {"learning_starts": 50, "buffer_size": 1000, "batch_size": 32, "gradient_steps": 1,
            "policy_kwargs": {"net_arch": [8, 8]}, "env_kwargs": {"episode_duration": 0.5}},
}  # fmt: skip
TINY_BC = {"n_envs": 2, "steps_per_env": 50, "epochs": 2}


def _opts(tmp_path: Path, algo: str, name: str, **kw) -> TrainOptions:
    cfg = dict(TINY[algo])
    cfg["bc"] = TINY_BC
    base = {"timesteps": 256, "n_envs": 2 if algo == "ppo" else 1, "eval_episodes": 1,
            "eval_freq": 128, "eval_duration": 0.5, "progress_bar": False}  # fmt: skip
    base.update(kw)
    return TrainOptions(algo=algo, out=tmp_path / name, config=cfg, **base)


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_smoke_training_writes_a_complete_run_directory(tmp_path, algo):
    res = train(_opts(tmp_path, algo, algo))
    run = res.run_dir
    for name in ("model.zip", "best_model.zip", "config.json", "env_spec.json",
                 "eval_curve.json", "monitor.csv", "summary.json"):  # fmt: skip
        assert (run / name).is_file(), name
    # every file of the run is readable as its neighbours are (the monitor log, written in
    # place under a temporary name, was left 0600)
    modes = {name: (run / name).stat().st_mode & 0o777 for name in ("monitor.csv", "config.json")}
    assert modes["monitor.csv"] == modes["config.json"], modes
    assert res.rl_env_steps >= 256
    config = json.loads((run / "config.json").read_text())
    assert config["algo"] == algo and config["method"] == algo
    # every hyperparameter has a recorded source
    assert set(config["hyperparams"]) <= set(config["sources"])
    spec = json.loads((run / "env_spec.json").read_text())
    # v2 by default: its reward, then the entry's (here --config's) env kwargs
    assert spec["env_id"] == ENV_ID_V2
    assert spec["train_env_kwargs"] == {**V2_REWARD, "episode_duration": 0.5}
    curve = json.loads((run / "eval_curve.json").read_text())
    steps = [c["env_steps"] for c in curve]
    assert steps[0] == 0 and steps == sorted(steps) and len(steps) >= 3
    # the monitor records the env's info keys at each episode end
    header = (run / "monitor.csv").read_text().splitlines()[1]
    assert "tracking_error" in header and "termination_reason" in header
    agent = load_agent(algo, run / "model.zip")
    assert agent.metadata["extra"]["rl_env_steps"] == res.rl_env_steps
    a = agent.predict(np.array([1.5, 0.1, 0, 0, 0, 1], np.float32))[0]
    assert a.shape == (1,) and abs(float(a[0])) <= 1.0


def test_ppo_saves_vecnormalize_with_the_run(tmp_path):
    res = train(_opts(tmp_path, "ppo", "p"))
    # the v1 PPO entry normalises observations and rewards (measured: q1's mean is 1.35,
    # the velocities' std about 2): the obs statistics travel in the model
    assert (res.run_dir / "vecnormalize.pkl").is_file()
    assert load_agent("ppo", res.model_path).metadata["obs_normalization"] is not None
    # the v0 entry normalises rewards only (unchanged): no obs statistics in the model
    v0 = train(_opts(tmp_path, "ppo", "p0", env_id=ENV_ID))
    assert load_agent("ppo", v0.model_path).metadata["obs_normalization"] is None
    spec = json.loads((v0.run_dir / "env_spec.json").read_text())
    assert spec["env_id"] == ENV_ID and spec["train_env_kwargs"] == {"episode_duration": 0.5}
    assert load_agent("ppo", v0.model_path).metadata["env_id"] == ENV_ID


def test_obs_normalisation_statistics_travel_with_the_model(tmp_path):
    opts = _opts(tmp_path, "ppo", "n")
    cfg = dict(opts.config, normalize={"norm_obs": True, "norm_reward": False})
    res = train(TrainOptions(**{**opts.__dict__, "config": cfg}))
    norm = load_agent("ppo", res.model_path).metadata["obs_normalization"]
    assert norm is not None and len(norm["mean"]) == 6
    # statistics of visited states: q1 is near pi/2 on average
    assert abs(norm["mean"][0] - np.pi / 2) < 0.5


def test_bc_alone_and_bc_plus_ppo(tmp_path):
    bc = train(_opts(tmp_path, "ppo", "bc", timesteps=0, bc=True))
    assert bc.rl_env_steps == 0 and bc.expert_env_steps == 2 * 50
    assert json.loads((bc.run_dir / "config.json").read_text())["method"] == "bc"
    assert len(bc.eval_curve) == 1 and bc.eval_curve[0]["env_steps"] == 100
    ft = train(_opts(tmp_path, "ppo", "ft", bc=True))
    assert ft.eval_curve[0]["env_steps"] == 100  # the curve counts the expert's env-steps
    assert load_agent("auto", ft.model_path).metadata["extra"]["method"] == "bc+ppo"
    # fine-tuning a clone runs at bc.yml's step size, recorded with its source
    cfg = json.loads((ft.run_dir / "config.json").read_text())
    assert cfg["hyperparams"]["learning_rate"] == load_bc_config().finetune_learning_rate
    assert cfg["sources"]["learning_rate"].startswith("bc.yml")


def test_the_clone_keeps_the_normalisation_it_was_fitted_on(tmp_path):
    """BC sets the observation statistics from the expert data before cloning, and the
    fine-tuning keeps them (``freeze_normalization``): the BC-alone and the BC + PPO runs of
    one seed see the same expert data, so their saved statistics are equal, bit for bit,
    and are the data's mean (q1 near pi/2), not VecNormalize's initial 0 / 1. With the
    statistics left to update, PPO's rollouts move them."""
    bc = train(_opts(tmp_path, "ppo", "bc", timesteps=0, bc=True))
    ft = train(_opts(tmp_path, "ppo", "ft", bc=True))
    nb = load_agent("ppo", bc.model_path).metadata["obs_normalization"]
    nf = load_agent("ppo", ft.model_path).metadata["obs_normalization"]
    assert abs(nb["mean"][0] - np.pi / 2) < 0.5 and nb["var"] != [1.0] * 6
    assert nf["mean"] == nb["mean"] and nf["var"] == nb["var"]
    opts = _opts(tmp_path, "ppo", "free", bc=True)
    cfg = dict(opts.config, bc={**TINY_BC, "freeze_normalization": False})
    free = train(TrainOptions(**{**opts.__dict__, "config": cfg}))
    assert load_agent("ppo", free.model_path).metadata["obs_normalization"]["mean"] != nb["mean"]


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_prefill(tmp_path, algo):
    opts = _opts(tmp_path, algo, "pf", prefill=100)
    cfg = {k: v for k, v in opts.config.items() if k != "learning_starts"}
    res = train(TrainOptions(**{**opts.__dict__, "config": cfg}))
    cfg = json.loads((res.run_dir / "config.json").read_text())
    assert cfg["method"] == f"{algo}+prefill" and cfg["hyperparams"]["learning_starts"] == 0
    assert res.expert_env_steps == 100


def _params(model_path: Path) -> list[th.Tensor]:
    return [p.detach().clone() for p in load_agent("auto", model_path).model.policy.parameters()]


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_training_is_deterministic_given_the_seed(tmp_path, algo):
    a = train(_opts(tmp_path, algo, "a", seed=3))
    b = train(_opts(tmp_path, algo, "b", seed=3))
    c = train(_opts(tmp_path, algo, "c", seed=4))
    pa, pb, pc = _params(a.model_path), _params(b.model_path), _params(c.model_path)
    assert all(th.equal(x, y) for x, y in zip(pa, pb, strict=True))
    assert not all(th.equal(x, y) for x, y in zip(pa, pc, strict=True))
    assert a.eval_curve[-1]["mean_return"] == b.eval_curve[-1]["mean_return"]


def test_cli_train(tmp_path, capsys):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({**TINY["ppo"], "bc": TINY_BC}))
    out = tmp_path / "cli"
    rc = main(["train", "--algo", "ppo", "--timesteps", "128", "--n-envs", "2", "--seed", "1",
               "--config", str(cfg), "--out", str(out), "--eval-episodes", "1", "--eval-duration",
               "0.5", "--no-progress"])  # fmt: skip
    assert rc == 0
    assert "held-out eval" in capsys.readouterr().out
    assert (out / "model.zip").is_file()
    capsys.readouterr()
    assert main(["train", "--algo", "ppo", "--config", str(cfg), "--out", str(out)]) == 2
    assert "already holds a previous train run" in capsys.readouterr().err


def test_hyperparameter_files_cite_a_source_for_every_value():
    for algo in ALGO_NAMES:
        for env_id in (ENV_ID, ENV_ID_V1, ENV_ID_V2):
            hp, sources = load_hyperparams(algo, env_id=env_id)
            assert set(hp) == set(sources), (algo, env_id)
            assert all(s.startswith(("Zoo", "ours", "SB3")) for s in sources.values()), algo
    ((bc, sources),) = read_hyperparams_file(HYPERPARAMS_DIR / "bc.yml").values()
    assert set(bc) == set(sources) and all(sources.values())
    assert load_bc_config().expert_discretisation == "implicit"
    # the JSON dialect is gone: one format, the Zoo's
    assert not list(HYPERPARAMS_DIR.glob("*.json"))


def test_ppo_defaults_are_the_fast_batched_set_up():
    """The default (v2) PPO entry is the set-up measured in docs/rl.md: 256 batched envs, 64-step
    rollouts, obs and reward normalisation, 10-s episodes; with pendubot tune's best trial
    for lr, minibatches (2 per rollout), GAE, entropy and log_std_init (v1's entry keeps
    the earlier set-up's: lr 3e-4, 4 minibatches, log_std_init -1)."""
    v1, _ = load_hyperparams("ppo", env_id=ENV_ID_V1)
    assert v1["policy_kwargs"]["log_std_init"] == -1.0 and v1["learning_rate"] == 3e-4
    hp, sources = load_hyperparams("ppo")
    assert hp["n_envs"] == 256 and hp["n_steps"] == 64 and hp["batch_size"] == 8192
    assert (hp["n_epochs"], hp["gamma"], hp["clip_range"]) == (10, 0.99, 0.2)
    assert hp["learning_rate"] == "lin_0.00097405125185842"  # tuned 9.74e-4, linear to 0
    assert hp["n_timesteps"] == 4_500_000  # the stability study's budget
    assert hp["normalize"] == {"norm_obs": True, "norm_reward": True}
    pk = hp["policy_kwargs"]
    assert pk["log_std_init"] == pytest.approx(-0.27, abs=0.005) and pk["activation_fn"] == "tanh"
    assert pk["net_arch"] == {"pi": [64, 64], "vf": [64, 64]}
    assert hp["env_kwargs"] == {"episode_duration": 10.0}
    # a rollout is 2 minibatches
    assert hp["n_envs"] * hp["n_steps"] == 2 * hp["batch_size"]
    assert "pendubot tune's best trial" in sources["learning_rate"]


def test_the_tuned_ppo_defaults_are_the_studys_export():
    """Every value the study tuned is the entry's, to the digit (the learning rate as the start
    of its linear decay): the default cannot drift
    from the study its comments cite (benchmarks/results/tune/best_ppo.yml, written by
    benchmarks/tune_study.py)."""
    export = read_config(ROOT / "benchmarks/results/tune/best_ppo.yml", "PendubotTrack-v2")
    hp, _ = load_hyperparams("ppo")
    for key in ("batch_size", "gae_lambda", "ent_coef", "n_steps", "gamma", "n_epochs",
                "clip_range", "policy_kwargs"):  # fmt: skip
        assert hp[key] == export[key], key
    # the stability study (docs/rl.md, "Stable learning") anneals the tuned learning rate
    # linearly to 0 from the study's value, to the digit, over 4.5M env-steps instead of 3M
    assert hp["learning_rate"] == f"lin_{export['learning_rate']}"
    assert (export["n_timesteps"], hp["n_timesteps"]) == (3_000_000, 4_500_000)


def test_off_policy_schedule_keeps_gradient_steps_per_transition():
    assert vec_train_schedule(8, 8, 1) == (8, 8)
    for n in (2, 4, 8, 16, 64, 256):
        f, g = vec_train_schedule(8, 8, n)
        assert f >= 1 and g / (f * n) == pytest.approx(1.0, rel=0.5 / 8)  # rounding of f
    assert vec_train_schedule(8, 2, 4) == (2, 2)  # 1/4 gradient step per transition
    assert vec_train_schedule([4, "step"], 4, 2) == ((2, "step"), 4)
    assert vec_train_schedule([1, "episode"], -1, 8) == ((1, "episode"), -1)
    assert vec_train_schedule(8, -1, 4) == (2, -1)
    with pytest.raises(ValueError, match="train_freq"):
        vec_train_schedule([1, "minute"], 1, 2)


def test_sac_with_several_envs_scales_its_schedule(tmp_path):
    res = train(_opts(tmp_path, "sac", "s4", n_envs=4))
    cfg = json.loads((res.run_dir / "config.json").read_text())
    # TINY: train_freq 16 env-steps (the entry's), gradient_steps 1 -> 4 vector steps of 4
    # envs, 1 gradient step: still one per 16 transitions
    assert cfg["vec_schedule"] == {"train_freq": 4, "gradient_steps": 1}
    assert cfg["update_to_data"] == pytest.approx(1 / 16)


def test_bad_options_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown ppo hyperparameter"):
        load_hyperparams("ppo", {"learning_rat": 1e-3})
    with pytest.raises(ValueError, match="algo must be one of"):
        TrainOptions(algo="dqn", out=tmp_path)
    with pytest.raises(ValueError, match="prefill needs an off-policy"):
        TrainOptions(algo="ppo", out=tmp_path, prefill=10)
    with pytest.raises(ValueError, match="only makes sense with bc"):
        TrainOptions(algo="ppo", out=tmp_path, timesteps=0)
    with pytest.raises(ValueError, match="seed"):
        TrainOptions(algo="ppo", out=tmp_path, seed=-1)
    with pytest.raises(ValueError, match="env_id"):
        TrainOptions(algo="ppo", out=tmp_path, env_id="PendubotTrack-v9")
    with pytest.raises(ValueError, match="normalize"):
        train(TrainOptions(algo="ppo", out=tmp_path / "x", timesteps=64,
                           config={"normalize": "yes"}, progress_bar=False))  # fmt: skip


def test_tensorboard_event_file_holds_the_tracking_metrics(tmp_path):
    """``--tensorboard`` writes the episode return, the held-out tracking RMS, the success
    and termination rates; TensorBoard's own event reader reads them back, at the env-steps
    of ``eval_curve.json`` (an untrained policy's RMS is inf: no episode reaches the
    steady-state window; it is logged as inf)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    res = train(_opts(tmp_path, "ppo", "tb", tensorboard=True))
    (events,) = (res.run_dir / "tb").rglob("events.out.tfevents.*")
    acc = EventAccumulator(str(events.parent))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    want = {"rollout/ep_rew_mean", "eval/rms_error_median", "eval/success_rate",
            "eval/terminated_rate", "eval/mean_return"}  # fmt: skip
    assert want <= tags, tags
    curve = json.loads((res.run_dir / "eval_curve.json").read_text())
    for key in ("rms_error_median", "success_rate", "terminated_rate"):
        logged = {e.step: e.value for e in acc.Scalars(f"eval/{key}")}
        expected = {c["timesteps"]: c[key] for c in curve}
        assert set(logged) == set(expected), key
        # float32 in the event file; JSON writes inf as null
        for step, value in logged.items():
            want = math.inf if expected[step] is None else expected[step]
            assert value == pytest.approx(want, rel=1e-6), (key, step)
    assert all(np.isfinite(e.value) for e in acc.Scalars("rollout/ep_rew_mean"))


def test_console_output_is_a_bar_and_one_line_per_evaluation_or_nothing(tmp_path, capsys):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps(TINY["ppo"]))
    common = [
        "train",
        "--algo",
        "ppo",
        "--timesteps",
        "256",
        "--n-envs",
        "2",
        "--config",
        str(cfg),
        "--eval-episodes",
        "1",
        "--eval-duration",
        "0.5",
        "--eval-freq",
        "128",
    ]
    assert main([*common, "--out", str(tmp_path / "loud")]) == 0
    err = capsys.readouterr().err
    curve = json.loads((tmp_path / "loud" / "eval_curve.json").read_text())
    lines = [ln for ln in err.splitlines() if ln.startswith("eval @")]
    assert len(lines) == len(curve) >= 3
    assert lines[-1].startswith(f"eval @ {curve[-1]['env_steps']:,} env-steps: RMS ")
    assert "success" in lines[-1] and "env-steps/s" in lines[-1]
    assert "step/s" in err or "it/s" in err or "%|" in err  # the tqdm bar
    assert main([*common, "--out", str(tmp_path / "quiet"), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert len(captured.out.splitlines()) == 1  # the final summary


@pytest.mark.parametrize("env_id", [ENV_ID, ENV_ID_V2])
def test_held_out_return_is_the_trained_versions_reward(env_id):
    """The return that ranks checkpoints (and draws the learning curves' return panel) is
    the one of the env version being trained: the batched held-out evaluation agrees with
    the registered env's own episode from the same start, under the same controller. A v0
    reward in a v2 run (as before) differs by more than a third of the return here, far
    beyond the tolerance, which is float32-observation rounding carried over 200 steps."""
    import gymnasium as gym

    from agents.policies.registry import make_policy
    from pendubot_env import ENV_KWARGS

    kwargs = {**ENV_KWARGS[env_id], "episode_duration": 2.0}
    x0, w0 = eval_starts(1, kwargs)
    held = evaluate_starts(make_policy("expert"), x0, w0, kwargs)
    env = gym.make(env_id, episode_duration=2.0)
    obs, _ = env.reset(seed=0, options={"state": x0[0], "exo_state": w0[0]})
    policy, state, start, total, done = make_policy("expert"), None, True, 0.0, False
    while not done:
        act, state = policy.predict(obs[None], state, np.array([start]), deterministic=True)
        obs, r, term, trunc, _ = env.step(act[0])
        total, start, done = total + float(r), False, term or trunc
    assert held["mean_return"] == pytest.approx(total, rel=1e-6)

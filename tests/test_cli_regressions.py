"""Regressions found by probing the command line, one test (or parameter) per finding: user errors,
sizes, nonsense runs, strict JSON, labels, atomic model saves and the listed inconsistencies.

The fault-injection tests (SIGINT, file-size limits, reruns, unusable paths) are in
``tests/test_cli_faults.py``.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import pendubot_env
from agents.cli import main
from agents.policies.registry import make_policy

ROOT = Path(__file__).resolve().parents[1]

TINY_PPO = {
    "n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": {"net_arch": [8, 8]},
    "env_kwargs": {"episode_duration": 0.5},
}  # fmt: skip
FAST = ["--eval-episodes", "1", "--eval-duration", "0.5", "--no-progress"]


def _strict(text: str):
    def refuse(name: str) -> None:
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory) -> Path:
    """A tiny PPO run trained at dt = 0.01 (the default)."""
    from agents.rl.config import TrainOptions
    from agents.rl.train import train

    out = tmp_path_factory.mktemp("model") / "cli"
    train(TrainOptions(algo="ppo", out=out, timesteps=128, n_envs=2, config=TINY_PPO,
                       eval_episodes=1, eval_duration=0.5, progress_bar=False))  # fmt: skip
    return out


@pytest.fixture
def files(tmp_path) -> dict[str, Path]:
    d = {
        "text": tmp_path / "text.txt",
        "bad": tmp_path / "bad.json",
        "unknown": tmp_path / "unknown.json",
        "lr": tmp_path / "lr.json",
        "nsteps": tmp_path / "nsteps.json",
        "tiny": tmp_path / "tiny.json",
    }
    d["text"].write_text("hello\n")
    d["bad"].write_text("{bad")
    d["unknown"].write_text('{"learning_rat": 1}')
    d["lr"].write_text(json.dumps({**TINY_PPO, "learning_rate": -1}))
    d["nsteps"].write_text(json.dumps({**TINY_PPO, "n_steps": 0}))
    d["tiny"].write_text(json.dumps(TINY_PPO))
    return d


# --------------------------------------------------------------- user errors: exit 2
USER_ERRORS = {
    "train-timesteps": ["train", "--algo", "ppo", "--timesteps", "-5"],
    "train-n-envs": ["train", "--algo", "ppo", "--n-envs", "0"],
    "train-seed": ["train", "--algo", "ppo", "--seed", "-1"],
    "train-threads": ["train", "--algo", "ppo", "--threads", "0"],
    "train-eval-duration": ["train", "--algo", "ppo", "--eval-duration", "nan"],
    "train-config-missing": ["train", "--algo", "ppo", "--config", "{tmp}/nope.json"],
    "train-config-not-json": ["train", "--algo", "ppo", "--config", "{bad}"],
    "train-config-unknown-key": ["train", "--algo", "ppo", "--config", "{unknown}"],
    "train-learning-rate": ["train", "--algo", "ppo", "--timesteps", "64", "--config", "{lr}"],
    "train-n-steps": ["train", "--algo", "ppo", "--timesteps", "64", "--config", "{nsteps}"],
    "train-dagger-without-bc": ["train", "--algo", "ppo", "--dagger", "2", "--timesteps", "64",
                                "--config", "{tiny}"],
    "robustness-sweep-missing": ["robustness", "--sweep", "{tmp}/nope.json", "--policy", "zero"],
    "robustness-sweep-not-json": ["robustness", "--sweep", "{bad}", "--policy", "zero"],
    "robustness-policy-unknown": ["robustness", "--quick", "--policy", "nope"],
    "robustness-policy-text-file": ["robustness", "--quick", "--policy", "ppo:{text}"],
    "robustness-duplicate-policy": ["robustness", "--quick", "--policy", "zero", "zero",
                                    "--no-progress"],
    "reproduce-dt-40": ["reproduce", "--dt", "40"],
    "evaluate-dt-100": ["evaluate", "--dt", "100", "--episodes", "1"],
    "compare-policy-unknown": ["compare", "--quick", "--policy", "nope", "--grid", "0"],
    "roa-duplicate-policy": ["roa", "--policy", "zero", "zero", "--grid", "3"],
}  # fmt: skip


@pytest.mark.parametrize("name", list(USER_ERRORS))
def test_user_errors_are_one_line_with_exit_code_2_and_leave_nothing(
    name, tmp_path, files, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out" / "run"
    fmt = {"tmp": tmp_path, **{k: str(v) for k, v in files.items()}}
    argv = [a.format(**fmt) for a in USER_ERRORS[name]]
    if argv[0] in ("train", "robustness", "reproduce", "compare", "roa"):
        argv += ["--out", str(out)]
    if argv[0] == "train":  # the case's own options come last and win
        argv = [argv[0], *FAST, *argv[1:]]
    capsys.readouterr()
    assert main(argv) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith(f"pendubot {argv[0]}: error: "), err
    # a failed run leaves no (empty) output directory behind
    assert not (tmp_path / "out").exists()


def test_a_failed_run_leaves_no_empty_output_directory(tmp_path, capsys):
    out = tmp_path / "new" / "dir"
    assert main(["compare", "--quick", "--policy", "nope", "--out", str(out)]) == 2
    assert not (tmp_path / "new").exists()


# ------------------------------------------------------------- unbounded inputs: exit 2
@pytest.mark.parametrize(
    "args, limit",
    [
        (["evaluate", "--episodes", "99999999999999999999"], "the limit is"),
        (["reproduce", "--dt", "1e-12", "--out", "o"], "the limit is"),
        (["roa", "--policy", "zero", "--grid", "100000", "--out", "o"], "grid <= 500"),
    ],
    ids=["evaluate-episodes", "reproduce-dt", "roa-grid"],
)
def test_unbounded_inputs_are_refused_up_front_with_the_size(tmp_path, args, limit):
    # a subprocess with a timeout: before the fix these ran out of memory or forever
    res = subprocess.run([sys.executable, "-m", "agents.cli", *args], cwd=tmp_path,
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert res.returncode == 2, res.stderr[-2000:]
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and limit in lines[0] and "GB" in lines[0], lines


# ------------------------------------------- hyperparameters that fail or never end: exit 2
#: A tiny YAML entry; each case below changes one value of it.
TINY_YAML = {**TINY_PPO, "n_timesteps": 64}
BAD_HYPERPARAMS = {
    # before the fix: torch RuntimeError, OverflowError, ValueError mid-training (a run
    # marked failed), MemoryError, MemoryError, training until killed (three), exit 0
    "net_arch-negative": ({"policy_kwargs": {"net_arch": [-5]}}, "net_arch.pi[0]"),
    "n_timesteps-inf": ({"n_timesteps": float("inf")}, "n_timesteps must be finite"),
    "gamma-nan": ({"gamma": float("nan")}, "gamma must be finite"),
    "n_steps-1e12": ({"n_steps": 10**12}, "the limit is"),
    "frame_stack-1e8": ({"frame_stack": 10**8}, "the limit is"),
    "n_epochs-1e9": ({"n_epochs": 10**9}, "n_epochs must be an integer >= 1 and <= 1,000"),
    "n_timesteps-1e30": ({"n_timesteps": 1e30}, "<= 1,000,000,000"),
    "n_timesteps-negative": ({"n_timesteps": -100}, "n_timesteps must be an integer >= 1"),
    "gamma-above-1": ({"gamma": 1.5}, "gamma must be in [0, 1]"),
    "episode_duration-1e300": ({"env_kwargs": {"episode_duration": 1e300}}, "episode_duration"),
    "substeps-1e9": ({"env_kwargs": {"substeps": 10**9}}, "substeps must be an integer in"),
}


@pytest.mark.parametrize("name", list(BAD_HYPERPARAMS))
def test_hyperparameters_that_fail_or_never_end_are_refused_before_any_work(name, tmp_path, capsys):
    import yaml

    change, message = BAD_HYPERPARAMS[name]
    config = tmp_path / "bad.yml"
    config.write_text(yaml.safe_dump({**TINY_YAML, **change}))
    out = tmp_path / "out" / "run"
    capsys.readouterr()
    rc = main(["train", "--algo", "ppo", *FAST, "--n-envs", "2", "--config", str(config),
               "--out", str(out)])  # fmt: skip
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2, err
    assert len(err) == 1 and err[0].startswith("pendubot train: error: "), err
    assert message in err[0], err
    assert not (tmp_path / "out").exists()


def test_a_training_budget_beyond_the_limit_is_refused(tmp_path, files, capsys):
    out = tmp_path / "run"
    rc = main(["train", "--algo", "ppo", *FAST, "--timesteps", "1" + "0" * 30, "--config",
               str(files["tiny"]), "--out", str(out)])  # fmt: skip
    assert rc == 2
    assert "timesteps must be an integer >= 0 and <= 1,000,000,000" in capsys.readouterr().err
    assert not out.exists()


# ---------------------------------------------------------------- nonsense runs
def test_evaluate_warns_when_an_agent_runs_at_another_dt(model_dir, capsys):
    assert main(["evaluate", "--policy", f"ppo:{model_dir}", "--dt", "0.02", "--episodes",
                 "1"]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert "warning" in err and "trained at dt = 0.01, not 0.02" in err
    assert err.count("warning") == 1


def test_train_spaces_evaluations_over_the_steps_really_run(tmp_path):
    from agents.rl.config import TrainOptions
    from agents.rl.train import train

    # PPO with 8 envs x 64 steps runs 512 env-steps for a budget of 10: the default
    # evaluation period was 10 // 20 -> 1, one evaluation per vector step (66 here, 513
    # with the default hyperparameters); it must stay about 20
    res = train(TrainOptions(algo="ppo", out=tmp_path / "r", timesteps=10, n_envs=8,
                             config=TINY_PPO, eval_episodes=1, eval_duration=0.5,
                             progress_bar=False))  # fmt: skip
    assert res.rl_env_steps == 512
    assert 2 <= len(res.eval_curve) <= 23, len(res.eval_curve)


# ------------------------------------------------------------------- strict JSON
def test_train_outputs_are_strict_json(model_dir):
    for name in ("summary.json", "eval_curve.json", "config.json", "env_spec.json"):
        _strict((model_dir / name).read_text())
    # the tiny run never tracks: its RMS error is infinite, written as null
    summary = _strict((model_dir / "summary.json").read_text())
    assert summary["final_eval"]["rms_error_median"] is None


# ---------------------------------------------------------------------- labels
def test_sb3_policies_from_directories_of_the_same_name_get_distinct_maps(
    model_dir, tmp_path, capsys
):
    a, b = tmp_path / "a" / "cli", tmp_path / "b" / "cli"
    for d in (a, b):
        d.mkdir(parents=True)
        shutil.copy(model_dir / "model.zip", d / "model.zip")
    out = tmp_path / "roa"
    assert main(["roa", "--policy", f"ppo:{a}/model.zip", f"ppo:{b}/model.zip", "--grid", "3",
                 "--duration", "3", "--tail", "1", "--out", str(out)]) == 0  # fmt: skip
    maps = sorted(p.name for p in out.glob("roa_*.npz"))
    assert len(maps) == 2, maps
    rows = [ln for ln in (out / "roa.md").read_text().splitlines() if ln.startswith("| ppo")]
    assert len(rows) == 2 and rows[0].split("|")[1] != rows[1].split("|")[1], rows


def test_the_same_model_under_two_spellings_is_refused(model_dir, capsys):
    rc = main(["roa", "--policy", f"ppo:{model_dir}", f"ppo:{model_dir}/model.zip",
               "--grid", "3", "--out", str(model_dir.parent / "x")])  # fmt: skip
    assert rc == 2
    assert "given as" in capsys.readouterr().err


# ----------------------------------------------------------------- atomic model saves
def test_an_interrupted_save_agent_keeps_the_previous_model(model_dir, tmp_path, monkeypatch):
    from agents.policies.sb3_models import load_agent, save_agent

    agent = load_agent("ppo", model_dir / "model.zip")
    target = tmp_path / "best_model.zip"
    shutil.copy(model_dir / "model.zip", target)
    good = target.read_bytes()

    def interrupted(self, *args, **kwargs):
        raise KeyboardInterrupt  # between the SB3 zip and its pendubot.json

    monkeypatch.setattr(zipfile.ZipFile, "writestr", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_agent(agent.model, target, algo="ppo", env_kwargs={})
    monkeypatch.undo()
    assert target.read_bytes() == good
    assert load_agent("ppo", target).metadata["extra"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best_model.zip"]


# ------------------------------------------------------------------ inconsistencies
def test_sb3_predict_on_a_nan_observation_raises_like_the_expert(model_dir):
    from agents.policies.sb3_models import load_agent

    obs = np.full((1, 6), np.nan, dtype=np.float32)
    with pytest.raises(ValueError, match="finite"):
        make_policy("expert").predict(obs)
    with pytest.raises(ValueError, match="finite"):
        load_agent("ppo", model_dir).predict(obs)


@pytest.mark.parametrize("name", ["expert", "expert-paper", "first-order-smc"])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_expert_acts_on_an_empty_batch(name, dtype):
    action, state = make_policy(name).predict(np.zeros((0, 6), dtype=dtype))
    assert action.shape == (0, 1) and action.dtype == np.float32
    assert np.asarray(state).shape == (0, 1)


def test_shipped_agents_are_found_by_file_name_too():
    from agents.policies.registry import check_distinct, policy_label
    from agents.policies.sb3_models import shipped_agents

    assert shipped_agents()["bc+dagger"].name == "bc_dagger.zip"
    by_file = make_policy("shipped:bc_dagger")
    assert by_file is make_policy("shipped:bc+dagger")  # the same cached agent
    label = "bc+dagger (shipped)"
    assert policy_label("shipped:bc_dagger") == policy_label("shipped:bc+dagger") == label
    with pytest.raises(ValueError, match="given as"):
        check_distinct(["shipped:bc+dagger", "shipped:bc_dagger.zip"])


def test_pendubot_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    # the installed metadata, pyproject.toml and pendubot_env.__version__ say the same release
    # (an editable install's metadata is refreshed by pip install -e .)
    pyproject = (ROOT / "pyproject.toml").read_text()
    version = re.search(r'^version = "([^"]+)"$', pyproject, re.M).group(1)
    assert capsys.readouterr().out.strip() == f"pendubot {version}"
    assert pendubot_env.__version__ == version

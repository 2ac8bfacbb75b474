"""``pendubot tune``: workers sharing one study (SQLite, and a PostgreSQL server started here),
pruning, storage errors, and the exported best trial read by ``pendubot train`` and the Zoo.

Trials are a few hundred env-steps: these tests check the plumbing, never learning."""

from __future__ import annotations

import glob
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import optuna
import pytest
from test_zoo import zoo_train

from agents.cli import main
from agents.policies.sb3_models import load_agent
from agents.rl.config import load_hyperparams, read_config
from agents.rl.tune import export_best, trial_score, tune
from pendubot_env import ENV_ID

ROOT = Path(__file__).resolve().parents[1]
TINY = {"n_epochs": 1, "policy_kwargs": {"net_arch": [8, 8]},
        "env_kwargs": {"episode_duration": 0.5}}  # fmt: skip
FAST = ["--timesteps", "256", "--n-envs", "2", "--evals", "2", "--eval-episodes", "1"]


def _cfg(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps(TINY))
    return path


def _worker(tmp_path: Path, storage: str, study: str, trials: int) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "agents.cli", "tune", "--algo", "ppo", "--env", ENV_ID,
           "--trials", str(trials), "--storage", storage, "--study", study, "--out",
           str(tmp_path / "trials"), "--config", str(_cfg(tmp_path)), "--pruner", "none",
           *FAST]  # fmt: skip
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip


def _two_workers_share_one_study(tmp_path: Path, storage: str) -> None:
    procs = [_worker(tmp_path, storage, "shared", 2) for _ in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-3000:]
    study = optuna.load_study(study_name="shared", storage=storage)
    trials = study.trials
    # four trials, none lost, none run twice: numbers 0..3, each with its own run directory
    assert sorted(t.number for t in trials) == [0, 1, 2, 3]
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in trials)
    dirs = [t.user_attrs["run_dir"] for t in trials]
    assert len(set(dirs)) == 4
    for t in trials:
        assert Path(t.user_attrs["run_dir"]).name == f"trial_{t.number:04d}"
        assert (Path(t.user_attrs["run_dir"]) / "model.zip").is_file()
    assert sorted(p.name for p in (tmp_path / "trials").iterdir()) == [
        f"trial_{i:04d}" for i in range(4)
    ]


@pytest.mark.slow
def test_two_workers_share_one_sqlite_study(tmp_path):
    _two_workers_share_one_study(tmp_path, f"sqlite:///{tmp_path / 'study.db'}")


def _postgres_bin() -> Path | None:
    found = shutil.which("initdb")
    if found:
        return Path(found).parent
    debian = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))  # the Debian package's
    return Path(debian[-1]).parent if debian else None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def postgres_url() -> Iterator[str]:
    """A PostgreSQL server on 127.0.0.1 in a temporary data directory (as ``nobody`` when
    we are root: initdb refuses root). CI installs the server (.ci/run); elsewhere a machine
    without one skips, and CI (``CI`` set) fails instead."""
    bindir = _postgres_bin()
    if bindir is None:
        if os.environ.get("CI"):
            pytest.fail("PostgreSQL's initdb is missing: .ci/run should have installed it")
        pytest.skip("no PostgreSQL server binaries (initdb) on this machine")
    # not under pytest's tmp_path: its parents are private to root, and the server runs as
    # nobody; mkdtemp's directory is private to its owner (nobody, below)
    base = Path(tempfile.mkdtemp(prefix="pendubot-pg-"))
    prefix: list[str] = []
    if os.geteuid() == 0:
        shutil.chown(base, "nobody")
        prefix = ["runuser", "-u", "nobody", "--"]
    data, port = base / "data", _free_port()

    def pg(*args: str) -> None:
        subprocess.run([*prefix, *args], check=True, capture_output=True, timeout=120)

    pg(str(bindir / "initdb"), "-D", str(data), "-A", "trust", "-U", "postgres", "--no-sync")
    opts = f"-p {port} -k {base} -c listen_addresses=127.0.0.1 -c fsync=off"
    pg(str(bindir / "pg_ctl"), "-D", str(data), "-l", str(base / "log"), "-w", "-o", opts,
       "start")  # fmt: skip
    try:
        yield f"postgresql+psycopg2://postgres@127.0.0.1:{port}/postgres"
    finally:
        pg(str(bindir / "pg_ctl"), "-D", str(data), "-m", "immediate", "-w", "stop")
        shutil.rmtree(base, ignore_errors=True)


@pytest.mark.slow
def test_two_workers_share_one_postgresql_study(tmp_path, postgres_url):
    """The multi-machine set-up of docs/rl.md, with both workers on this machine."""
    _two_workers_share_one_study(tmp_path, postgres_url)


def test_a_pruned_trial_is_recorded_as_pruned(tmp_path):
    # every score is <= 1, so a threshold of 2 prunes at the first reported evaluation
    study = tune(
        "ppo", trials=1, out=tmp_path / "t", env_id=ENV_ID, timesteps=512, n_envs=2,
        evals=4, eval_episodes=1, config=TINY, pruner=optuna.pruners.ThresholdPruner(lower=2.0),
        quiet=True,
    )  # fmt: skip
    (trial,) = study.trials
    assert trial.state == optuna.trial.TrialState.PRUNED
    # one evaluation reported (the one that pruned it), as step 1, and training stopped
    assert list(trial.intermediate_values) == [1]
    assert trial.user_attrs["rl_env_steps"] < 512
    assert (Path(trial.user_attrs["run_dir"]) / "model.zip").is_file()
    with pytest.raises(ValueError, match="no complete trial"):
        export_best(study, tmp_path / "x.yml", algo="ppo", env_id=ENV_ID)


@pytest.mark.parametrize("url", ["notaurl", "postgresql://u@127.0.0.1:1/db", "mysql://x@y/z"])
def test_a_bad_storage_url_is_a_one_line_error(tmp_path, capsys, url):
    out = tmp_path / "never"
    rc = main(["tune", "--algo", "ppo", "--trials", "1", "--storage", url, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("pendubot tune: error: cannot open storage")
    assert not out.exists()


def _err_line(capsys) -> str:
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("pendubot tune: error: "), lines
    return lines[0]


@pytest.mark.slow
def test_a_second_study_into_the_same_out_is_refused_before_it_runs(tmp_path, capsys):
    out, cfg = tmp_path / "t", str(_cfg(tmp_path))
    args = ["tune", "--algo", "ppo", "--env", ENV_ID, "--trials", "1", "--out", str(out),
            "--config", cfg, "--pruner", "none", "--quiet", *FAST]  # fmt: skip
    assert main([*args, "--study", "first"]) == 0
    capsys.readouterr()
    # before: an Optuna traceback, a FAIL trial in study "second" (on trial_0000), exit 2
    assert main([*args, "--study", "second"]) == 2
    assert "not trials of study 'second'" in _err_line(capsys)
    storage = f"sqlite:///{out / 'study.db'}"
    assert optuna.get_all_study_names(storage) == ["first"]
    # the same study resumes into its own directory
    assert main([*args, "--study", "first"]) == 0
    assert sorted(p.name for p in out.glob("trial_*")) == ["trial_0000", "trial_0001"]


def test_export_only_from_a_missing_study_writes_nothing(tmp_path, capsys):
    out = tmp_path / "new" / "t"
    rc = main(["tune", "--algo", "ppo", "--trials", "0", "--out", str(out), "--export",
               str(tmp_path / "exp" / "best.yml")])  # fmt: skip
    assert rc == 2
    assert "does not exist" in _err_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no directory, no .db


@pytest.mark.parametrize("name", ["", "   "])
def test_an_empty_study_name_is_refused(tmp_path, capsys, name):
    out = tmp_path / "t"
    assert main(["tune", "--algo", "ppo", "--trials", "1", "--study", name, "--out",
                 str(out), *FAST]) == 2  # fmt: skip
    assert "--study must be a non-empty name" in _err_line(capsys)
    assert not out.exists()


def test_bad_hyperparameters_are_refused_before_the_study_opens(tmp_path, capsys):
    bad = tmp_path / "bad.yml"
    bad.write_text("gamma: .nan\nn_timesteps: -100\n")
    out = tmp_path / "t"
    assert main(["tune", "--algo", "ppo", "--trials", "1", "--config", str(bad), "--out",
                 str(out), *FAST]) == 2  # fmt: skip
    assert "gamma must be finite" in _err_line(capsys)
    assert not out.exists()


@pytest.mark.slow
def test_the_best_trial_exports_for_train_and_the_zoo(tmp_path, capsys):
    export = tmp_path / "best.yml"
    rc = main(["tune", "--algo", "ppo", "--env", ENV_ID, "--trials", "2", "--out",
               str(tmp_path / "t"), "--config", str(_cfg(tmp_path)), "--export", str(export),
               "--sampler-seed", "0", *FAST])  # fmt: skip
    assert rc == 0
    printed = capsys.readouterr().out
    assert "2 trials (2 complete)" in printed and f"wrote {export}" in printed
    study = optuna.load_study(study_name=f"pendubot-ppo-{ENV_ID}",
                              storage=f"sqlite:///{tmp_path / 't' / 'study.db'}")  # fmt: skip
    best = study.best_trial
    assert best.value == max(t.value for t in study.trials)
    assert best.value == pytest.approx(trial_score(best.user_attrs["best_eval"], 1))
    # pendubot train reads the entry: the trial's hyperparameters, tuned ones tagged
    hp = read_config(export, ENV_ID)
    assert hp == best.user_attrs["hyperparams"]
    assert hp["learning_rate"] == best.params["learning_rate"]
    # every sampled key's comment names the trial, also where the value equals the default
    text = export.read_text()
    for key in ("learning_rate", "gamma", "n_steps", "batch_size", "clip_range", "n_epochs"):
        (line,) = [ln for ln in text.splitlines() if ln.startswith(f"  {key}:")]
        assert f"pendubot tune, study pendubot-ppo-{ENV_ID}, trial {best.number}" in line, line
    assert "max_grad_norm: 0.5  # Zoo" in text  # not tuned: its source stays
    rc = main(["train", "--algo", "ppo", "--env", ENV_ID, "--config", str(export),
               "--timesteps", "64", "--n-envs", "2", "--out", str(tmp_path / "tr"),
               "--eval-episodes", "1", "--eval-duration", "0.5", "--quiet"])  # fmt: skip
    assert rc == 0
    cfg = json.loads((tmp_path / "tr" / "config.json").read_text())
    assert cfg["hyperparams"]["learning_rate"] == best.params["learning_rate"]
    # ... and so does the Zoo
    model = zoo_train(export, tmp_path, n=64)
    agent = load_agent("ppo", model)
    assert agent.metadata["policy_kwargs"]["log_std_init"] == best.params["log_std_init"]


def _finished_study(algo: str, hyperparams: dict, user_attrs: dict) -> optuna.Study:
    """An in-memory study holding one complete trial of ``algo`` with these attributes, as
    :func:`tune` records one (no training)."""
    from agents.algos import get_algo

    if get_algo(algo).replay_buffer:
        params = {"learning_rate": 1e-3, "gamma": 0.99, "width": 32, "train_freq": 4,
                  "batch_size": 64, "tau": 0.01}  # fmt: skip
    else:
        params = {"learning_rate": 1e-3, "gamma": 0.99, "width": 32, "n_steps": 64,
                  "minibatches": 4, "gae_lambda": 0.95, "n_epochs": 5, "clip_range": 0.2,
                  "ent_coef": 1e-4, "log_std_init": -1.0}  # fmt: skip
    dists = {k: optuna.distributions.CategoricalDistribution([v]) for k, v in params.items()}
    study = optuna.create_study(study_name="s", direction="maximize")
    study.add_trial(optuna.trial.create_trial(
        params=params, distributions=dists, value=0.5,
        user_attrs={"hyperparams": hyperparams, "rl_env_steps": 512, **user_attrs},
    ))  # fmt: skip
    return study


@pytest.mark.parametrize("recorded", ["with the trial", "in its run directory", "nowhere"])
def test_the_export_holds_the_n_envs_the_trial_trained_on(tmp_path, recorded):
    """A PPO trial trained on 2 envs, the v0 entry saying 8: the export says 2, and its
    batch_size is the trial's (sampled as 64 x 2 / 4 minibatches = 32 for 2 envs), so that
    ``pendubot train --config`` collects the trial's rollout of 64 x 2. The envs are recorded
    with the trial (a study of this version), or only in the trial's run directory (a study
    recorded before: its hyperparams hold the entry's 8), or nowhere: then the entry's 8
    stays and the header says that it may not be the trial's. (The export used to say 8 in
    every case.)"""
    entry, _ = load_hyperparams("ppo", env_id=ENV_ID)
    assert entry["n_envs"] == 8  # the entry differs from the trial's 2
    hp = {**entry, "n_steps": 64, "batch_size": 32}  # as an old study recorded them
    run_dir = tmp_path / "trial_0000"
    attrs: dict = {"run_dir": str(run_dir)}
    if recorded == "with the trial":
        hp["n_envs"] = 2
        attrs["train_options"] = {"n_envs": 2, "timesteps": 512, "seed": 3, "eval_freq": 256,
                                  "eval_episodes": 1}  # fmt: skip
    elif recorded == "in its run directory":
        run_dir.mkdir()
        (run_dir / "config.json").write_text(json.dumps({"n_envs": 2, "hyperparams": hp}))
    export = tmp_path / "best.yml"
    export_best(_finished_study("ppo", hp, attrs), export, algo="ppo", env_id=ENV_ID)
    got = read_config(export, ENV_ID)
    text = export.read_text()
    assert got["batch_size"] == 32 and got["n_steps"] == 64
    if recorded == "nowhere":
        assert got["n_envs"] == 8
        assert "n_envs below is the entry's, maybe not the trial's" in text
        return
    assert got["n_envs"] == 2 and "maybe not the trial's" not in text
    (line,) = [ln for ln in text.splitlines() if ln.startswith("  n_envs:")]
    assert "the envs the trials of study s trained on" in line, line
    repeat = ("# pendubot train --algo ppo --env PendubotTrack-v0 --config THIS --timesteps 512 "
              "--seed 3 --eval-freq 256 --eval-episodes 1")  # fmt: skip
    assert (repeat in text.splitlines()) is (recorded == "with the trial"), text


@pytest.mark.parametrize("n_envs", [1, 4])
def test_an_off_policy_export_says_where_the_zoo_learns_less_per_transition(tmp_path, n_envs):
    """td3 on ``n_envs`` envs: the Zoo counts train_freq and gradient_steps in vector steps,
    so on 4 envs it makes 4 times fewer gradient steps per transition than the trial (the
    header says so); on one env the two agree (no note)."""
    entry, _ = load_hyperparams("td3", env_id=ENV_ID)
    hp = {**entry, "n_envs": n_envs, "train_freq": 4, "gradient_steps": 4}
    attrs = {"train_options": {"n_envs": n_envs, "timesteps": 512, "seed": 0,
                               "eval_freq": 256, "eval_episodes": 1}}  # fmt: skip
    export = tmp_path / "best.yml"
    export_best(_finished_study("td3", hp, attrs), export, algo="td3", env_id=ENV_ID)
    assert read_config(export, ENV_ID)["n_envs"] == n_envs
    note = "under the Zoo this entry makes about 4 times fewer gradient steps per transition"
    assert (note in " ".join(export.read_text().split())) is (n_envs == 4)


def test_the_exported_entry_repeats_the_best_trial(tmp_path):
    """A real study on 2 envs (the v0 entry says 8), then ``pendubot train --config EXPORT``
    with the options of the export's header and no --n-envs: the run trains on the trial's
    envs with its hyperparameters, batch_size n_steps x 2 / minibatches, and its held-out
    evaluations are the trial's to the bit (the same computation in one process), wall
    times aside. (The export used to say n_envs 8: the run collected 4 times the trial's
    rollout with its batch_size.)"""
    import shlex

    study = tune(
        "ppo", trials=1, out=tmp_path / "t", env_id=ENV_ID, timesteps=256, n_envs=2,
        evals=2, eval_episodes=1, config=TINY, pruner="none", sampler_seed=0, quiet=True,
    )  # fmt: skip
    (trial,) = study.trials
    export = tmp_path / "best.yml"
    export_best(study, export, algo="ppo", env_id=ENV_ID)
    hp = read_config(export, ENV_ID)
    assert hp["n_envs"] == 2
    assert hp["batch_size"] == max(1, hp["n_steps"] * 2 // trial.params["minibatches"])
    (line,) = [ln for ln in export.read_text().splitlines() if ln.startswith("# pendubot train")]
    argv = shlex.split(line.removeprefix("# pendubot "))
    assert "--n-envs" not in argv
    argv[argv.index("THIS")] = str(export)
    assert main([*argv, "--out", str(tmp_path / "again"), "--quiet", "--no-progress"]) == 0
    runs = [Path(trial.user_attrs["run_dir"]), tmp_path / "again"]
    trial_cfg, again = (json.loads((r / "config.json").read_text()) for r in runs)
    for key in ("n_envs", "timesteps", "seed"):
        assert again[key] == trial_cfg[key], key
    assert again["n_envs"] == 2
    # the trial's config.json keeps the entry's n_envs among its hyperparams (the run's is
    # its top-level n_envs); every other hyperparameter is the trial's
    drop = {"n_envs"}
    assert {k: v for k, v in again["hyperparams"].items() if k not in drop} == {
        k: v for k, v in trial_cfg["hyperparams"].items() if k not in drop
    }
    curves = [json.loads((r / "eval_curve.json").read_text()) for r in runs]
    steps = [rec["timesteps"] for rec in curves[0]]
    assert steps[0] == 0 and steps[-1] == 256  # the untrained policy's to the trained one's
    for rec in (*curves[0], *curves[1]):
        del rec["wall_time"]
    assert curves[1] == curves[0]


@pytest.mark.slow  # one trial of a real SBX (JAX) training with its evaluations: 30-60 s
def test_a_study_of_an_sbx_algorithm_runs_and_exports_its_best_trial(tmp_path, capsys):
    """The smallest study of sbx_td3: one trial of 256 env-steps on one env. It completes; the
    sampled space is its SB3 twin's, ``tau`` included; the export reads back as the trial's
    hyperparameters and names the Zoo's algorithm under SBX (``td3``); the trial's model
    loads as sbx_td3 with its step count."""
    cfg = tmp_path / "tiny.json"
    cfg.write_text(json.dumps({"learning_starts": 100, "buffer_size": 1000,
                               "env_kwargs": {"episode_duration": 0.5}}))  # fmt: skip
    export = tmp_path / "best.yml"
    rc = main(["tune", "--algo", "sbx_td3", "--env", ENV_ID, "--trials", "1", "--out",
               str(tmp_path / "t"), "--config", str(cfg), "--export", str(export),
               "--sampler-seed", "0", "--timesteps", "256", "--n-envs", "1", "--evals", "2",
               "--eval-episodes", "1"])  # fmt: skip
    assert rc == 0
    assert "1 trials (1 complete)" in capsys.readouterr().out
    study = optuna.load_study(study_name=f"pendubot-sbx_td3-{ENV_ID}",
                              storage=f"sqlite:///{tmp_path / 't' / 'study.db'}")  # fmt: skip
    (trial,) = study.trials
    assert set(trial.params) == {"learning_rate", "gamma", "width", "train_freq",
                                 "batch_size", "tau"}  # fmt: skip
    hp = read_config(export, ENV_ID)
    assert hp == trial.user_attrs["hyperparams"] and hp["tau"] == trial.params["tau"]
    text = export.read_text()
    assert "the Zoo under SBX (its train_sbx.py) --algo td3 --conf-file THIS" in text
    agent = load_agent("sbx_td3", Path(trial.user_attrs["run_dir"]) / "model.zip")
    assert agent.model.num_timesteps == trial.user_attrs["rl_env_steps"] == 256


@pytest.mark.parametrize("algo", ["sbx_sac", "sbx_td3", "sbx_tqc", "sbx_crossq"])
def test_an_sbx_algorithm_samples_its_twins_space(algo):
    """The same hyperparameters sampled for the SBX algorithm as for its SB3 twin (``tau``
    was left out for the SBX ones)."""
    from agents.algos import get_algo
    from agents.rl.config import load_hyperparams
    from agents.rl.tune import sample_hyperparams

    params = {"learning_rate": 1e-3, "gamma": 0.99, "width": 32, "train_freq": 4,
              "batch_size": 64, "tau": 0.01}  # fmt: skip
    keys = {}
    for name in (algo, algo.removeprefix("sbx_")):
        base, _ = load_hyperparams(name, env_id=ENV_ID)
        trial = optuna.trial.FixedTrial(params)
        keys[name] = set(sample_hyperparams(trial, get_algo(name), base, 1))
    assert keys[algo] == keys[algo.removeprefix("sbx_")]
    assert ("tau" in keys[algo]) is (algo != "sbx_crossq")  # CrossQ has no target networks


def test_the_score_orders_success_then_rms_then_return():
    def rec(success, rms, ret=0.0):
        return {"success_rate": success, "rms_error_median": rms, "mean_return": ret}

    e = 8
    ordered = [  # worst to best, by hand
        rec(0.0, float("inf"), -1e9), rec(0.0, float("inf"), 100.0),
        rec(0.0, float("inf"), 2900.0), rec(0.0, 3.0), rec(0.0, 0.01), rec(1 / 8, float("inf")),
        rec(1 / 8, 0.5), rec(7 / 8, 0.02), rec(1.0, 50.0), rec(1.0, 0.003),
    ]  # fmt: skip
    scores = [trial_score(r, e) for r in ordered]
    assert scores == sorted(scores) and len(set(scores)) == len(scores)
    assert scores[-1] < 1.0 and scores[0] > -1.0 / e


def test_a_journal_file_storage_holds_the_study(tmp_path):
    url = f"journal:{tmp_path / 'j' / 'study.log'}"
    study = tune(
        "ppo", trials=1, out=tmp_path / "t", storage=url, env_id=ENV_ID, timesteps=128,
        n_envs=2, evals=1, eval_episodes=1, config=TINY, pruner="none", quiet=True,
    )  # fmt: skip
    assert (tmp_path / "j" / "study.log").is_file()
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    again = optuna.load_study(study_name=study.study_name, storage=JournalStorage(
        JournalFileBackend(str(tmp_path / "j" / "study.log"))))  # fmt: skip
    assert [t.state for t in again.trials] == [optuna.trial.TrialState.COMPLETE]

"""Fault injection for the ``pendubot`` command line, through ``subprocess``.

Each test runs the real CLI (``python -m agents.cli``, with this interpreter and this
process's environment, so ``PYTHONPATH`` and the installed package are the same) on a tiny
budget and hurts it: SIGINT during ``train``, a file-size limit (``RLIMIT_FSIZE``, what
``ulimit -f`` sets) during ``compare`` and ``train``, a rerun into a used directory, an
unwritable directory, an output path that is a file. Afterwards every file left behind must
be complete, and a user mistake must be one line on stderr with exit code 2.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

# the documented values (docs/cli.md), spelled out so that a change is a visible failure
EXIT_USAGE, EXIT_OUTPUT, EXIT_INTERRUPTED = 2, 3, 130
MANIFEST_NAME, TMP_PREFIX = "run_manifest.json", ".pendubot-tmp-"

TINY_PPO = {
    "n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": {"net_arch": [8, 8]},
    "env_kwargs": {"episode_duration": 0.5},
}  # fmt: skip
TRAIN_FAST = ["--eval-episodes", "1", "--eval-duration", "0.5", "--no-progress", "--n-envs", "2"]
#: Generous wall-clock limit of one CLI run (the tiny runs take 5-15 s on one core).
TIMEOUT = 240


def _cli(
    args: Sequence[str], *, cwd: Path, preexec: Callable[[], None] | None = None,
    env: dict[str, str] | None = None, timeout: float = TIMEOUT,
) -> subprocess.CompletedProcess[str]:  # fmt: skip
    return subprocess.run(
        [sys.executable, "-m", "agents.cli", *args], cwd=cwd, capture_output=True, text=True,
        timeout=timeout, preexec_fn=preexec, env=env,
    )  # fmt: skip


def _one_line(stderr: str) -> str:
    """The only non-progress-bar line of stderr (tqdm writes carriage-returned bars)."""
    lines = [ln for ln in stderr.replace("\r", "\n").splitlines() if ln.strip() and "%|" not in ln]
    assert len(lines) == 1, stderr
    return lines[0]


def _fsize_limit(nbytes: int) -> Callable[[], None]:
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return limit


def _sigint_default() -> None:
    # nohup ignores SIGHUP, and the command rightly leaves an ignored SIGHUP alone; a shell
    # may start background jobs with SIGINT ignored (the command stops on it all the same:
    # test_sigint_stops_train_also_where_it_came_ignored). Restore the defaults, as a child
    # started from a terminal has them.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)


def _assert_complete(directory: Path) -> list[str]:
    """Every file under ``directory`` is complete for its type; no temporary file is left."""
    names = []
    for p in sorted(directory.rglob("*")):
        if p.is_dir():
            continue
        names.append(p.name)
        assert not p.name.startswith(TMP_PREFIX), f"temporary file left behind: {p}"
        data = p.read_bytes()
        if p.suffix == ".json":
            json.loads(data, parse_constant=_no_constant)
        elif p.suffix == ".png":
            assert data.startswith(b"\x89PNG") and data.endswith(b"IEND\xaeB`\x82"), p
        elif p.suffix == ".npz":
            with np.load(p) as z:
                for k in z.files:
                    assert z[k] is not None  # reads and CRC-checks the member
        elif p.suffix == ".zip":
            with zipfile.ZipFile(p) as z:
                assert z.testzip() is None, p
                assert "pendubot.json" in z.namelist(), p
        elif p.suffix in (".csv", ".md"):
            assert data.endswith(b"\n"), p
    return names


def _no_constant(name: str) -> None:
    raise AssertionError(f"non-strict JSON constant {name}")


@pytest.fixture
def tiny_config(tmp_path: Path) -> Path:
    cfg = tmp_path / "tiny.json"
    cfg.write_text(json.dumps(TINY_PPO))
    return cfg


def test_the_documented_constants_are_the_modules():
    from agents import outputs

    assert (outputs.EXIT_USAGE, outputs.EXIT_OUTPUT, outputs.EXIT_INTERRUPTED) == (2, 3, 130)
    assert (outputs.MANIFEST_NAME, outputs.TMP_PREFIX) == (MANIFEST_NAME, TMP_PREFIX)


# ----------------------------------------------------------------------------- SIGINT
@pytest.mark.slow
def test_sigint_during_train_saves_a_loadable_model(tmp_path, tiny_config):
    from agents.policies.sb3_models import load_agent

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "agents.cli", "train", "--algo", "ppo", "--timesteps", "10000000",
         "--config", str(tiny_config), "--out", str(out), "--eval-freq", "256", *TRAIN_FAST],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_sigint_default,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + TIMEOUT
        # the first evaluation is written when learning starts: interrupt the learning
        while not (out / "eval_curve.json").exists() and proc.poll() is None:
            assert time.monotonic() < deadline, "training did not start"
            time.sleep(0.2)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=TIMEOUT)
    finally:
        proc.kill()
    assert proc.returncode == EXIT_INTERRUPTED, stderr
    line = _one_line(stderr)
    assert line.startswith("pendubot train: interrupted") and "model.zip" in line
    assert "Traceback" not in stderr
    names = _assert_complete(out)
    assert {"model.zip", "summary.json", "config.json", "monitor.csv"} <= set(names)
    agent = load_agent("ppo", out / "model.zip")
    assert agent.metadata["extra"]["rl_env_steps"] > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    assert summary["rl_env_steps"] == agent.metadata["extra"]["rl_env_steps"]
    assert json.loads((out / MANIFEST_NAME).read_text())["status"] == "interrupted"


# --------------------------------------------------------------------- file-size limits
def test_file_size_limit_during_compare_leaves_no_partial_file(tmp_path):
    out = tmp_path / "cmp"
    # 20 kB: the tables and JSON fit, the plots (30-50 kB) do not
    res = _cli(["compare", "--quick", "--policy", "zero", "--grid", "3", "--out", str(out)],
               cwd=tmp_path, preexec=_fsize_limit(20_000))  # fmt: skip
    assert res.returncode == EXIT_OUTPUT, res.stderr
    line = _one_line(res.stderr)
    assert line.startswith("pendubot compare: error:") and "File too large" in line
    names = _assert_complete(out)
    assert "summary.md" in names  # written before the limit was hit, and complete
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["status"] == "failed"


@pytest.mark.slow
def test_file_size_limit_during_train_leaves_no_partial_file(tmp_path, tiny_config):
    out = tmp_path / "run"
    # 12 kB: config.json and env_spec.json fit, best_model.zip (about 20 kB) does not
    args = ["train", "--algo", "ppo", "--timesteps", "128", "--config", str(tiny_config),
            "--out", str(out), *TRAIN_FAST]  # fmt: skip
    res = _cli(args, cwd=tmp_path, preexec=_fsize_limit(12_000))
    assert res.returncode == EXIT_OUTPUT, res.stderr
    line = _one_line(res.stderr)
    assert line.startswith("pendubot train: error:") and "File too large" in line
    names = _assert_complete(out)
    assert "config.json" in names and "best_model.zip" not in names


# ------------------------------------------------------------------------- reruns
@pytest.mark.slow
def test_rerun_into_a_used_directory_is_refused_and_overwrite_removes_stale_files(tmp_path):
    out = tmp_path / "cmp"
    base = ["compare", "--quick", "--grid", "3", "--out", str(out)]
    first = _cli([*base, "--policy", "zero", "linear-regulator"], cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert (out / "roa_linear-regulator.npz").is_file()
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    again = _cli([*base, "--policy", "zero"], cwd=tmp_path)
    assert again.returncode == EXIT_USAGE
    assert "--overwrite" in _one_line(again.stderr)
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before  # untouched
    third = _cli([*base, "--policy", "zero", "--overwrite"], cwd=tmp_path)
    assert third.returncode == 0, third.stderr
    names = set(_assert_complete(out))
    # the previous run's map of linear-regulator is gone: the directory holds one run
    assert not any("linear-regulator" in n for n in names), names
    assert names == set(json.loads((out / MANIFEST_NAME).read_text())["files"]) | {MANIFEST_NAME}


@pytest.mark.slow
def test_train_refuses_a_directory_holding_an_interrupted_run(tmp_path, tiny_config):
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text('{"from": "an interrupted run"}')
    (out / "best_model.zip").write_bytes(b"previous best model")
    res = _cli(["train", "--algo", "ppo", "--timesteps", "128", "--config", str(tiny_config),
                "--out", str(out), *TRAIN_FAST], cwd=tmp_path)  # fmt: skip
    assert res.returncode == EXIT_USAGE, res.stderr
    assert "already holds" in _one_line(res.stderr)
    assert (out / "best_model.zip").read_bytes() == b"previous best model"
    assert json.loads((out / "config.json").read_text()) == {"from": "an interrupted run"}


def _previous_run(out: Path, files: list[str]) -> None:
    """A finished run in ``out`` whose manifest lists ``files`` (as a hostile one could)."""
    out.mkdir(parents=True, exist_ok=True)
    manifest = {"command": "compare", "status": "complete", "files": files}
    (out / MANIFEST_NAME).write_text(json.dumps(manifest))


def test_overwrite_never_follows_a_symlink_out_of_the_directory(tmp_path):
    from agents.outputs import OutputDir

    outside = tmp_path / "outside"
    (outside / "subdir").mkdir(parents=True)
    (outside / "file.txt").write_text("keep\n")
    (outside / "subdir" / "data.txt").write_text("keep\n")
    out = tmp_path / "run"
    out.mkdir()
    (out / "link").symlink_to("../outside")
    _previous_run(out, ["link/file.txt", "link/subdir", "link/./subdir/data.txt"])
    with OutputDir(out, command="compare", overwrite=True) as run:
        run.write_text("summary.md", "new run\n")
    assert (outside / "file.txt").read_text() == "keep\n"
    assert (outside / "subdir" / "data.txt").read_text() == "keep\n"
    # the link itself is inside --out: listed, it is removed as a link, its target stays
    _previous_run(out, ["link", "summary.md"])
    with OutputDir(out, command="compare", overwrite=True) as run:
        run.write_text("summary.md", "third run\n")
    assert not (out / "link").exists() and (outside / "file.txt").is_file()


@pytest.mark.parametrize("entry", [".", "./", "./."])
def test_overwrite_never_removes_the_run_directory_itself(tmp_path, entry):
    from agents.outputs import OutputDir

    out = tmp_path / "run"
    _previous_run(out, [entry, "old.md"])
    (out / "old.md").write_text("the previous run's\n")
    (out / "notes.txt").write_text("not the run's\n")
    with OutputDir(out, command="compare", overwrite=True) as run:
        run.write_text("summary.md", "new run\n")
    assert (out / "notes.txt").read_text() == "not the run's\n"
    assert not (out / "old.md").exists()
    assert json.loads((out / MANIFEST_NAME).read_text())["status"] == "complete"


def _train_argv(out: Path, config: Path, seed: int, timesteps: int = 256) -> list[str]:
    return ["train", "--algo", "ppo", "--timesteps", str(timesteps), "--seed", str(seed),
            "--config", str(config), "--out", str(out), *TRAIN_FAST]  # fmt: skip


def _popen(args: Sequence[str], cwd: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "agents.cli", *args], cwd=cwd, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, preexec_fn=_sigint_default,
    )  # fmt: skip


@pytest.mark.slow
def test_two_concurrent_runs_into_one_directory_one_is_refused(tmp_path, tiny_config):
    from agents.policies.sb3_models import read_metadata

    out = tmp_path / "run"
    first = _popen(_train_argv(out, tiny_config, seed=1), tmp_path)
    time.sleep(0.3)
    second = _popen(_train_argv(out, tiny_config, seed=2), tmp_path)
    results = {}
    for seed, proc in ((1, first), (2, second)):
        _, err = proc.communicate(timeout=TIMEOUT)
        results[seed] = (proc.returncode, err)
    codes = sorted(code for code, _ in results.values())
    assert codes == [0, EXIT_USAGE], results
    ((refused, err),) = [(s, e) for s, (c, e) in results.items() if c == EXIT_USAGE]
    line = _one_line(err)
    assert "in use by another pendubot run" in line or "already holds" in line, line
    winner = 3 - refused
    # one run's files only: the model, the summary and the config are the winner's
    _assert_complete(out)
    assert read_metadata(out / "model.zip")["extra"]["seed"] == winner
    assert json.loads((out / "config.json").read_text())["seed"] == winner
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["status"] == "complete" and f"{winner}" in manifest["argv"]
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []


@pytest.mark.slow
def test_a_running_run_refuses_a_second_one_even_with_overwrite(tmp_path):
    from agents.outputs import LOCK_NAME, OutputDir, UsageError

    out = tmp_path / "run"
    with OutputDir(out, command="compare") as run:
        run.write_text("summary.md", "running\n")
        held = f"in use by another pendubot run \\(pid {os.getpid()}\\)"
        for overwrite in (False, True):
            with pytest.raises(UsageError, match=held):
                OutputDir(out, command="compare", overwrite=overwrite)
        # another process too (flock is per open file; the CLI is another process)
        res = _cli(["compare", "--quick", "--policy", "zero", "--grid", "3", "--out", str(out),
                    "--overwrite"], cwd=tmp_path)  # fmt: skip
        assert res.returncode == EXIT_USAGE, res.stderr
        assert "in use by another pendubot run" in _one_line(res.stderr)
        assert (out / "summary.md").read_text() == "running\n"
    # released when the run ends; a lock file left by a killed run does not count
    assert not (out / LOCK_NAME).exists()
    (out / LOCK_NAME).write_text("12345\n")
    with OutputDir(out, command="compare", overwrite=True) as run:
        run.write_text("summary.md", "next\n")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_during_train_save_as_ctrl_c_does(tmp_path, tiny_config, sig):
    from agents.policies.sb3_models import load_agent

    out = tmp_path / "run"
    proc = _popen([*_train_argv(out, tiny_config, seed=0, timesteps=10_000_000),
                   "--eval-freq", "256"], tmp_path)  # fmt: skip
    try:
        deadline = time.monotonic() + TIMEOUT
        while not (out / "eval_curve.json").exists() and proc.poll() is None:
            assert time.monotonic() < deadline, "training did not start"
            time.sleep(0.2)
        time.sleep(1.0)
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=TIMEOUT)
    finally:
        proc.kill()
    assert proc.returncode == EXIT_INTERRUPTED, stderr
    line = _one_line(stderr)
    assert line.startswith("pendubot train: interrupted") and "model.zip" in line
    names = _assert_complete(out)  # no .pendubot-tmp-monitor.csv left
    assert {"model.zip", "summary.json", "monitor.csv"} <= set(names)
    assert load_agent("ppo", out / "model.zip").metadata["extra"]["rl_env_steps"] > 0
    assert json.loads((out / "summary.json").read_text())["interrupted"] is True
    assert json.loads((out / MANIFEST_NAME).read_text())["status"] == "interrupted"


@pytest.mark.parametrize(
    ("sig", "code"), [(signal.SIGINT, EXIT_INTERRUPTED), (signal.SIGHUP, 0)], ids=["INT", "HUP"]
)
def test_an_ignored_sigint_interrupts_every_command_an_ignored_sighup_not(monkeypatch, sig, code):
    """In process, a command that signals itself with ``sig`` while SIGINT and SIGHUP came
    ignored (a script's ``nohup pendubot ... &``): SIGINT interrupts it (exit 130), SIGHUP
    stays ignored as ``nohup`` asked (the command ends, 0); both are ignored again after."""
    import types

    from agents import cli

    def run(args: object) -> int:
        os.kill(os.getpid(), sig)
        for _ in range(100):  # the handler runs in the main thread between two bytecodes
            time.sleep(0.01)
        return 0

    fake = types.ModuleType("pendubot_fake_command")
    fake.add_arguments = lambda parser: None  # type: ignore[attr-defined]
    fake.run = run  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, fake.__name__, fake)
    monkeypatch.setitem(cli.SUBCOMMANDS, "fake", (fake.__name__, "signals itself"))
    before = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGHUP)}
    try:
        assert cli.main(["fake"]) == code
        assert signal.getsignal(signal.SIGINT) == signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


@pytest.mark.slow  # a training cut short, then resumed to its end: 20-60 s
def test_sigint_stops_train_also_where_it_came_ignored(tmp_path, tiny_config):
    """``kill -INT`` of ``pendubot train`` started as a script's ``pendubot train ... &``
    starts it (a shell without job control ignores SIGINT in its background commands): the
    command stops as on Ctrl-C, exit 130, every file complete and a checkpoint that
    ``--resume`` continues to the budget's end. (It used to keep the inherited ignore and
    train to the end, exit 0.)"""
    out = tmp_path / "run"
    # 12,800 env-steps (whole rollouts of 64 x 2): without the fix the run would end some
    # seconds after its first checkpoint (at 1,280); with it the interrupt comes well before
    args = [*_train_argv(out, tiny_config, seed=0, timesteps=12_800), "--eval-freq", "1280"]
    # a shell that ignores SIGINT, as one without job control does for `... &`, then execs
    # the command (the same process: the signal goes to the command alone)
    ignoring = ["sh", "-c", 'trap "" INT; exec "$@"', "sh", sys.executable, "-m", "agents.cli"]
    latest = out / "checkpoint" / "latest.json"
    proc = subprocess.Popen([*ignoring, *args], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        deadline = time.monotonic() + TIMEOUT
        while not latest.exists():
            assert proc.poll() is None and time.monotonic() < deadline, "no checkpoint appeared"
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=TIMEOUT)
    finally:
        proc.kill()
    assert proc.returncode == EXIT_INTERRUPTED, stderr
    assert _one_line(stderr).startswith("pendubot train: interrupted"), stderr
    _assert_complete(out)  # no temporary file left, every JSON and model whole
    summary = json.loads((out / "summary.json").read_text())
    saved = json.loads(latest.read_text())["state"]["rl_env_steps"]
    assert summary["interrupted"] is True and 0 < saved < 12_800
    assert json.loads((out / MANIFEST_NAME).read_text())["status"] == "interrupted"

    again = _cli([*args, "--resume"], cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is False and summary["rl_env_steps"] == 12_800
    assert not (out / "checkpoint").exists()  # a complete run drops its checkpoint
    steps = [r["timesteps"] for r in summary["eval_curve"]]
    assert steps[0] == 0 and steps == sorted(steps)  # one curve across the two runs


@pytest.mark.slow
def test_sigterm_during_tune_leaves_no_trial_running(tmp_path, tiny_config):
    import optuna

    out = tmp_path / "tune"
    # a multiple of every sampled rollout (n_steps 32-128 x 2 envs): no "whole rollouts" note
    proc = _popen(["tune", "--algo", "ppo", "--trials", "1", "--timesteps", "10240000",
                   "--evals", "10000", "--n-envs", "2", "--eval-episodes", "1", "--config",
                   str(tiny_config), "--out", str(out), "--pruner", "none"], tmp_path)  # fmt: skip
    trial = out / "trial_0000"
    try:
        deadline = time.monotonic() + TIMEOUT
        while not (trial / "eval_curve.json").exists() and proc.poll() is None:
            assert time.monotonic() < deadline, "the trial did not start"
            time.sleep(0.2)
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=TIMEOUT)
    finally:
        proc.kill()
    assert proc.returncode == EXIT_INTERRUPTED, stderr
    assert _one_line(stderr).startswith("pendubot tune: interrupted"), stderr
    (t,) = optuna.load_study(study_name="pendubot-ppo-PendubotTrack-v2",
                             storage=f"sqlite:///{out / 'study.db'}").trials  # fmt: skip
    assert t.state != optuna.trial.TrialState.RUNNING
    _assert_complete(trial)
    assert json.loads((trial / "summary.json").read_text())["interrupted"] is True
    assert json.loads((trial / MANIFEST_NAME).read_text())["status"] == "interrupted"


# ---------------------------------------------------------------- unusable outputs
#: As root, run the child without the capabilities that bypass permission bits
#: (``setpriv`` from util-linux), so that a mode-0555 directory is unwritable for it too.
_NO_DAC = ["setpriv", "--bounding-set", "-dac_override,-dac_read_search",
           "--inh-caps", "-dac_override,-dac_read_search", "--"]  # fmt: skip


def _unprivileged(args: Sequence[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    prefix = _NO_DAC if os.geteuid() == 0 else []
    return subprocess.run(
        [*prefix, sys.executable, "-m", "agents.cli", *args], cwd=cwd, capture_output=True,
        text=True, timeout=TIMEOUT,
    )  # fmt: skip


@pytest.mark.parametrize(
    "args",
    [
        ["evaluate", "--episodes", "1", "--json", "{ro}/x.json"],
        ["compare", "--quick", "--policy", "zero", "--grid", "3", "--out", "{ro}/cmp"],
        ["roa", "--policy", "zero", "--grid", "3", "--duration", "3", "--tail", "1",
         "--out", "{ro}/roa"],
        ["reproduce", "--dt", "0.01", "--out", "{ro}"],
    ],
    ids=["evaluate", "compare", "roa", "reproduce"],
)  # fmt: skip
def test_unwritable_directory_is_a_one_line_error_before_any_work(tmp_path, args):
    if os.geteuid() == 0 and shutil.which("setpriv") is None:
        pytest.fail("running as root needs setpriv (util-linux) to drop CAP_DAC_OVERRIDE")
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    try:
        t0 = time.perf_counter()
        res = _unprivileged([a.format(ro=ro) for a in args], cwd=tmp_path)
        elapsed = time.perf_counter() - t0
    finally:
        os.chmod(ro, 0o755)
    assert res.returncode == EXIT_USAGE, res.stderr
    assert "not writable" in _one_line(res.stderr)
    assert list(ro.iterdir()) == []
    # checked before any simulation: well under the time of one (numba compiles, 30 s runs)
    assert elapsed < 60, elapsed


@pytest.mark.parametrize(
    "args",
    [
        ["evaluate", "--episodes", "1", "--json", "{f}"],  # a file: replaced, so use a dir
        ["evaluate", "--episodes", "1", "--json", "{f}/x.json"],
        ["compare", "--quick", "--policy", "zero", "--grid", "3", "--out", "{f}"],
        ["roa", "--policy", "zero", "--grid", "3", "--duration", "3", "--tail", "1",
         "--out", "{f}"],
        ["robustness", "--quick", "--policy", "zero", "--no-progress", "--out", "{f}"],
        ["reproduce", "--out", "{f}/sub"],
        ["train", "--algo", "ppo", "--timesteps", "128", "--out", "{f}"],
    ],
    ids=["evaluate-dir", "evaluate-under-file", "compare", "roa", "robustness", "reproduce",
         "train"],
)  # fmt: skip
def test_output_path_that_is_a_file_is_a_one_line_error(tmp_path, args):
    f = tmp_path / "a_file"
    f.write_text("not a directory\n")
    d = tmp_path / "a_dir"
    d.mkdir()
    argv = [a.format(f=d if args[0] == "evaluate" and a == "{f}" else f) for a in args]
    res = _cli(argv, cwd=tmp_path)
    assert res.returncode == EXIT_USAGE, res.stderr
    line = _one_line(res.stderr)
    assert line.startswith(f"pendubot {args[0]}: error:")
    assert "not a directory" in line or "is a file" in line or "is a directory" in line
    assert f.read_text() == "not a directory\n"
    assert list(d.iterdir()) == []

"""``pendubot sweep`` and what it rests on: resumable training (``pendubot train --resume``),
the grid of jobs on Dask, the report's statistics.

The training budgets are a few hundred env-steps: these tests check the plumbing, never
learning."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from stable_baselines3.common.callbacks import BaseCallback
from tiny_runs import RUN, TINY
from training_callbacks import InterruptAt

from agents.rl.config import TrainOptions
from agents.rl.train import TrainingInterrupted, train


class Watch(BaseCallback):
    """The step count at the start and the learning rate the optimiser has at the end."""

    def _on_training_start(self) -> None:
        self.start = int(self.model.num_timesteps)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self.lr = (
            float(self.model.policy.optimizer.param_groups[0]["lr"])
            if hasattr(self.model.policy, "optimizer")
            else float(self.model.actor.optimizer.param_groups[0]["lr"])
        )


def _opts(out: Path, algo: str, **kw) -> TrainOptions:
    return TrainOptions(algo=algo, out=out, config=TINY[algo], **{**RUN, **kw})


@pytest.mark.parametrize("algo", ["ppo", "td3"])
def test_an_interrupted_run_resumes_its_step_count_and_schedule(tmp_path, algo):
    full_watch = Watch()
    full = train(_opts(tmp_path / "full", algo), callbacks=[full_watch])
    with pytest.raises(TrainingInterrupted) as exc:
        train(_opts(tmp_path / "cut", algo), callbacks=[InterruptAt(300)])
    assert exc.value.result.rl_env_steps >= 300
    latest = json.loads((tmp_path / "cut" / "checkpoint" / "latest.json").read_text())
    saved = latest["state"]["rl_env_steps"]
    # saved at the start of the rollout the interrupt cut short: whole rollouts only
    assert 0 < saved <= 300 and saved % (128 if algo == "ppo" else 8) == 0
    watch = Watch()
    res = train(_opts(tmp_path / "cut", algo, resume=True), callbacks=[watch])
    assert watch.start == saved  # the step count goes on
    assert res.rl_env_steps == full.rl_env_steps == 512  # ... to the same total
    # the learning-rate schedule goes on too: its last value is the uninterrupted run's
    # (a schedule started afresh for the remaining steps would end elsewhere)
    assert watch.lr == pytest.approx(full_watch.lr)
    steps = [r["timesteps"] for r in res.eval_curve]
    assert steps == sorted(steps) and steps[0] == 0  # one curve, the evaluations before kept
    assert not (tmp_path / "cut" / "checkpoint").exists()  # a complete run keeps none
    names = json.loads((tmp_path / "cut" / "run_manifest.json").read_text())["files"]
    assert "checkpoint" not in names and "model.zip" in names
    # one monitor.csv: the episodes before the interruption, then the resumed run's
    lines = (tmp_path / "cut" / "monitor.csv").read_text().splitlines()
    full_lines = (tmp_path / "full" / "monitor.csv").read_text().splitlines()
    assert sum(ln.startswith("#") for ln in lines) == 1 and lines[1] == full_lines[1]
    times = [float(ln.split(",")[2]) for ln in lines[2:]]
    assert len(times) >= len(full_lines) - 2 and times == sorted(times)


def test_resume_restores_the_replay_buffer_and_the_normalisation(tmp_path):
    cfg = {**TINY["td3"], "normalize": True}
    opts = TrainOptions(algo="td3", out=tmp_path / "r", config=cfg, **RUN)
    with pytest.raises(TrainingInterrupted):
        train(opts, callbacks=[InterruptAt(200)])
    latest = json.loads((tmp_path / "r" / "checkpoint" / "latest.json").read_text())
    saved = latest["state"]["rl_env_steps"]
    seen = {}

    class Look(BaseCallback):
        def _on_training_start(self) -> None:
            seen["pos"] = self.model.replay_buffer.pos
            seen["count"] = float(self.model.get_vec_normalize_env().obs_rms.count)

        def _on_step(self) -> bool:
            return True

    train(
        TrainOptions(algo="td3", out=tmp_path / "r", config=cfg, **RUN, resume=True),
        callbacks=[Look()],
    )
    assert seen["pos"] == saved == 192  # the transitions up to the checkpoint, one env
    assert seen["count"] > 150  # the statistics of those steps, not a fresh start


def test_a_resumed_run_takes_the_lock_and_a_killed_holder_leaves_it_free(tmp_path):
    """A live process holding the run's lock refuses the resumed run (nothing changed); once
    it is killed (SIGKILL: no clean-up, its lock file stays with its pid) the kernel has
    released its ``flock``, and the resumed run takes the lock and goes on."""
    import os
    import subprocess
    import sys

    from agents.outputs import LOCK_NAME, RunInUseError

    out = tmp_path / "r"
    with pytest.raises(TrainingInterrupted):
        train(_opts(out, "ppo"), callbacks=[InterruptAt(300)])
    before = (out / "checkpoint" / "latest.json").read_text()
    code = (
        "import sys, time; from pathlib import Path; from agents.outputs import _take_lock; "
        "_take_lock(Path(sys.argv[1])); print('locked', flush=True); time.sleep(600)"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        with pytest.raises(RunInUseError, match=f"pid {holder.pid}"):
            train(_opts(out, "ppo", resume=True))
    finally:
        holder.kill()
        holder.wait()
    assert (out / "checkpoint" / "latest.json").read_text() == before
    assert (out / LOCK_NAME).read_text().strip() == str(holder.pid)  # stale, not held
    seen = {}

    class Holder(BaseCallback):
        def _on_training_start(self) -> None:
            seen["pid"] = (out / LOCK_NAME).read_text().strip()

        def _on_step(self) -> bool:
            return True

    res = train(_opts(out, "ppo", resume=True), callbacks=[Holder()])
    assert seen["pid"] == str(os.getpid()) and res.rl_env_steps == 512
    assert not (out / LOCK_NAME).exists()  # released at the end


def test_a_resume_is_refused_if_another_run_wrote_there_meanwhile(tmp_path):
    """The checkpoint is read before the lock is taken: a run that entered the directory in
    between (its manifest rewritten) makes the resumed run stop at the lock, unwritten."""
    from agents.outputs import OutputDir, UsageError

    out = tmp_path / "r"
    with OutputDir(out, command="train") as first:
        first.write_text("a.txt", "1\n")
    resumed = OutputDir(out, command="train", resume=True)
    with OutputDir(out, command="train", resume=True) as other:
        other.write_text("a.txt", "2\n")
    manifest = (out / "run_manifest.json").read_text()
    with pytest.raises(UsageError, match="changed while this run was being set up"), resumed:
        pass
    assert (out / "run_manifest.json").read_text() == manifest  # untouched
    with OutputDir(out, command="train", resume=True) as again:  # set up afresh: goes on
        assert again.files == ["a.txt"]


def test_resume_of_a_complete_run_is_refused(tmp_path):
    from agents.cli import main

    train(_opts(tmp_path / "done", "ppo", timesteps=128))
    code = main(["train", "--algo", "ppo", "--out", str(tmp_path / "done"), "--resume"])
    assert code == 2


# ------------------------------------------------------------------------------ the grid
def _spec(out: Path, **kw):
    from agents.rl.sweep import SweepSpec

    base = {
        "algos": ("ppo",),
        "seeds": (0, 1),
        "out": out,
        "timesteps": 512,
        "config": {"ppo": TINY["ppo"]},
        "eval_episodes": 1,
        "eval_freq": 128,
        "eval_duration": 0.5,
        "suite": "quick",
    }
    return SweepSpec(**{**base, **kw})


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--algos", "ppo,dqn", "--seeds", "0"], "--algos"),
        (["--algos", "ppo,ppo", "--seeds", "0"], "duplicate ppo"),
        (["--algos", "ppo", "--seeds", "0,1,0"], "duplicate 0"),
        (["--algos", "ppo", "--seeds", "0,x"], "--seeds"),
        (["--algos", "ppo", "--seeds", "0", "--scheduler", "tcp://127.0.0.1:9"], "cannot connect"),
        (["--algos", "ppo", "--seeds", "0", "--scheduler", "127.0.0.1"], "tcp://HOST:PORT"),
        (["--algos", "ppo", "--seeds", "0", "--timesteps", "0"], "--timesteps"),
        (["--algos", "ppo", "--seeds", "0", "--workers", "0"], "--workers"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_before_any_job(tmp_path, capsys, args, message):
    from agents.cli import main

    out = tmp_path / "sweep"
    assert main(["sweep", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("pendubot sweep: error:") and message in err
    assert not out.exists()  # nothing written


def test_an_out_holding_another_grid_is_refused(tmp_path, capsys):
    from agents.cli import main
    from agents.rl.sweep import GRID_FILE

    out = tmp_path / "sweep"
    out.mkdir()
    grid = _spec(out, seeds=(0,)).identity()
    (out / GRID_FILE).write_text(json.dumps(grid))
    before = (out / GRID_FILE).read_text()
    code = main(
        [
            "sweep",
            "--algos",
            "ppo",
            "--seeds",
            "0,1",
            "--timesteps",
            "512",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    # more seeds would be welcome; PPO's default hyperparameters are not the grid's tiny ones
    assert "another grid" in err and "hyperparameters of ppo" in err and "seeds" not in err
    assert (out / GRID_FILE).read_text() == before and sorted(out.iterdir()) == [out / GRID_FILE]
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("x")
    assert main(["sweep", "--algos", "ppo", "--seeds", "0", "--out", str(tmp_path / "other")]) == 2


def test_two_commands_adding_seeds_at_once_both_keep_theirs(tmp_path):
    """Two commands start on one directory together: each checked it before the other wrote
    (both read seeds 0 and 1). Written from those readings, the later write would drop the
    other's seed (what happened with seeds 3 and 4 started together); write_grid merges the
    file as it is when it writes."""
    from agents.rl.sweep import GRID_FILE, check_out, write_grid

    out = tmp_path / "sweep"
    write_grid(out, _spec(out, seeds=(0, 1)).identity())
    three, four = _spec(out, seeds=(3,)).identity(), _spec(out, seeds=(4,)).identity()
    stale = check_out(out, four)  # the second command's reading, before the first writes
    assert stale["jobs"] == {"ppo": [0, 1, 4]}
    write_grid(out, three)
    assert write_grid(out, four)["jobs"] == {"ppo": [0, 1, 3, 4]}
    assert json.loads((out / GRID_FILE).read_text())["jobs"] == {"ppo": [0, 1, 3, 4]}


def test_write_grid_waits_for_the_directory_s_lock(tmp_path):
    """The read-merge-write runs under the directory's flock: while another process (here a
    second descriptor, which flock treats alike) holds it, write_grid waits, and then merges
    what the holder wrote."""
    import fcntl
    import os
    import threading

    from agents.rl.sweep import GRID_FILE, GRID_LOCK, write_grid

    out = tmp_path / "sweep"
    write_grid(out, _spec(out, seeds=(0,)).identity())
    fd = os.open(out / GRID_LOCK, os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX)
    done = threading.Event()
    worker = threading.Thread(
        target=lambda: (write_grid(out, _spec(out, seeds=(2,)).identity()), done.set())
    )
    worker.start()
    assert not done.wait(0.5)  # blocked on the lock
    grid = json.loads((out / GRID_FILE).read_text())
    grid["jobs"]["ppo"].append(1)  # the holder's own write
    (out / GRID_FILE).write_text(json.dumps(grid))
    os.close(fd)
    worker.join(10)
    assert done.is_set()
    assert json.loads((out / GRID_FILE).read_text())["jobs"] == {"ppo": [0, 1, 2]}


def test_a_directory_grows_by_seeds_and_algorithms_but_keeps_its_settings(tmp_path):
    from agents.outputs import UsageError
    from agents.rl.sweep import GRID_FILE, RESULT_FILE, check_out, run_sweep

    out = tmp_path / "sweep"
    first = _spec(out, seeds=(0, 2))
    out.mkdir()
    (out / GRID_FILE).write_text(json.dumps(first.identity()))
    wider = _spec(out, algos=("ppo", "td3"), seeds=(1, 2), config=TINY)
    merged = check_out(out, wider.identity())
    assert merged["jobs"] == {"ppo": [0, 1, 2], "td3": [1, 2]}
    assert merged["algos"] == ["ppo", "td3"] and merged["seeds"] == [0, 1, 2]
    assert set(merged["hyperparameters"]) == {"ppo", "td3"}
    # adding jobs leaves the identity (the Dask key) of the jobs already there alone
    assert {j.grid for j in first.jobs(first.identity()) if j.algo == "ppo"} == {
        j.grid for j in wider.jobs(wider.identity()) if j.algo == "ppo"
    }
    for change, what in (
        ({"timesteps": 1024}, "budget"),
        ({"eval_episodes": 2}, "eval"),
        ({"config": {"ppo": {**TINY["ppo"], "n_epochs": 2}}}, "hyperparameters of ppo"),
    ):
        with pytest.raises(UsageError, match=f"another grid .*{what}"):
            check_out(out, _spec(out, **change).identity())
    # a run with only finished jobs records the wider grid without starting a cluster
    for job in wider.jobs(wider.identity()):
        job.run_dir.mkdir(parents=True, exist_ok=True)
        (job.run_dir / RESULT_FILE).write_text(
            json.dumps({"status": "complete", "algo": job.algo, "seed": job.seed})
        )
    assert run_sweep(wider, workers=1).count("complete", skipped=True) == 4
    assert json.loads((out / GRID_FILE).read_text())["jobs"] == merged["jobs"]


def test_a_rerun_trains_no_finished_job_and_starts_no_cluster(tmp_path):
    from agents.rl.sweep import GRID_FILE, RESULT_FILE, run_sweep

    spec = _spec(tmp_path / "sweep")
    identity = spec.identity()
    spec.out.mkdir()
    (spec.out / GRID_FILE).write_text(json.dumps(identity))
    for job in spec.jobs(identity):
        job.run_dir.mkdir(parents=True)
        (job.run_dir / RESULT_FILE).write_text(
            json.dumps({"status": "complete", "algo": job.algo, "seed": job.seed})
        )
    outcome = run_sweep(spec, workers=2)
    assert outcome.count("complete", skipped=True) == 2 and outcome.count("complete") == 2
    assert outcome.wall_time < 5.0  # no Dask cluster was started for nothing


def test_the_wall_clock_budget_ends_a_run_as_planned(tmp_path):
    import time

    from agents.rl.sweep import SweepCallback

    res = train(
        _opts(tmp_path / "r", "ppo", timesteps=4096),
        callbacks=[SweepCallback(deadline=time.perf_counter())],
    )
    assert res.rl_env_steps < 4096 and not res.interrupted
    assert res.final_eval  # evaluated and saved as at its planned end


@pytest.mark.slow  # a Dask grid of real trainings: 30-120 s
def test_a_grid_completes_when_a_worker_dies_mid_job_and_failed_jobs_are_recorded(tmp_path):
    """Two local workers; one is killed (SIGKILL) once its job has a checkpoint: the scheduler
    runs the job again on the restarted worker, which resumes it; every job has exactly one
    result. td3's jobs fail (0 RK4 substeps, which the env refuses when the job builds it;
    hyperparameters that checks.py refuses never start a job) and are recorded, the others go
    on."""
    import os
    import signal
    import time

    from agents.evaluation.suite import quick_suite
    from agents.rl.sweep import RESULT_FILE, run_sweep

    spec = _spec(
        tmp_path / "sweep",
        algos=("ppo", "td3"),
        timesteps=1536,
        config={"ppo": TINY["ppo"], "td3": {**TINY["td3"], "env_kwargs": {"substeps": 0}}},
    )
    killed = {}

    def kill_one(client, futures):
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            cuts = [
                s
                for s in (0, 1)
                if (spec.out / "ppo" / f"s{s}" / "checkpoint" / "latest.json").exists()
            ]
            if cuts:
                key = next(f.key for f in futures if f.key.endswith(f"ppo-s{cuts[0]}"))
                for addr, keys in client.processing().items():
                    if key in keys:
                        pid = client.run(os.getpid, workers=[addr])[addr]
                        os.kill(pid, signal.SIGKILL)
                        killed["seed"] = cuts[0]
                        return
            time.sleep(0.05)

    t0 = time.monotonic()
    outcome = run_sweep(spec, workers=2, client_hook=kill_one)
    elapsed = time.monotonic() - t0
    assert killed, "no job was killed mid-way"
    by_job = {(r["algo"], r["seed"]): r for r in outcome.results}
    assert len(outcome.results) == len(by_job) == 4  # one result per job
    for seed in (0, 1):
        res = json.loads((spec.out / "ppo" / f"s{seed}" / RESULT_FILE).read_text())
        assert res["status"] == "complete" and res["rl_env_steps"] == 1536
        assert (spec.out / "ppo" / f"s{seed}" / "model.zip").is_file()
        assert len(res["curve"]) >= 2 and res["final"] and res["best"]
        # both models scored on every condition of the quick suite, by category
        scored = res["suite"]
        assert scored["suite"].endswith("-quick") and set(scored) == {"suite", "final", "best"}
        for which in ("final", "best"):
            assert set(scored[which]) == {"nominal", "reference", "plant", "all"}
            assert scored[which]["all"]["episodes"] == len(quick_suite().conditions)
            assert 0.0 <= scored[which]["nominal"]["success_rate"] <= 1.0
    assert by_job[("ppo", killed["seed"])]["resumed_from"] > 0  # resumed, not restarted
    for seed in (0, 1):
        res = json.loads((spec.out / "td3" / f"s{seed}" / RESULT_FILE).read_text())
        assert res["status"] == "failed" and res["error"] and "\n" not in res["error"]
    # a guard against a grid that waits forever for the killed job, not a speed claim: the
    # test takes about 60 s on a quiet machine and up to 170 s with both cores loaded
    assert elapsed < 600, elapsed


def _sweep_argv(out: Path, timesteps: int, seeds: str = "0") -> list[str]:
    """The command line of a td3 sweep on one worker into ``out``."""
    import sys

    return [sys.executable, "-m", "agents.cli", "sweep", "--algos", "td3", "--seeds", seeds,
            "--timesteps", str(timesteps), "--workers", "1", "--eval-episodes", "1",
            "--suite", "none", "--out", str(out), "--quiet"]  # fmt: skip


def _signal_at_first_checkpoint(argv, cwd: Path, out: Path, send) -> tuple:
    """Start the command; once a job of ``out`` has a checkpoint, ``send(proc)``; wait for
    the end. That job's run directory, its checkpoint's RL env-steps at the signal, the
    return code and stderr."""
    import subprocess
    import time

    proc = subprocess.Popen(
        argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 240
        while not (found := sorted(out.glob("td3/s*/checkpoint/latest.json"))):
            assert proc.poll() is None and time.monotonic() < deadline, "no checkpoint appeared"
            time.sleep(0.1)
        first = json.loads(found[0].read_text())["state"]["rl_env_steps"]
        send(proc)
        _, stderr = proc.communicate(timeout=180)
    finally:
        proc.kill()
    return found[0].parents[1], first, proc.returncode, stderr


@pytest.mark.slow  # a Dask grid of real trainings: 30-120 s
def test_sigterm_checkpoints_the_running_job_and_the_same_command_completes_it(tmp_path):
    """The real command in a child process, SIGTERM once its job has a checkpoint (what a
    batch scheduler or ``timeout`` sends): the command line's main turns it into Ctrl-C, the
    worker's job checkpoints and returns, the command exits 130 saying so; the same command
    then resumes the job from that checkpoint to its end."""
    import signal
    import subprocess

    out = tmp_path / "sweep"
    argv = _sweep_argv(out, 2000)
    run, first, rc, stderr = _signal_at_first_checkpoint(
        argv, tmp_path, out, lambda proc: proc.send_signal(signal.SIGTERM)
    )
    latest = run / "checkpoint" / "latest.json"
    assert rc == 130, stderr
    saved = json.loads(latest.read_text())["state"]["rl_env_steps"]
    assert (
        f"interrupted; 1 job(s) interrupted with a checkpoint (td3 s0 at {saved:,} env-steps), "
        "0 not started: run the same command to resume"
    ) in stderr
    assert 0 < first <= saved < 2000 and not (run / "result.json").exists()
    assert json.loads((run / "summary.json").read_text())["interrupted"] is True
    assert json.loads((run / "run_manifest.json").read_text())["status"] == "interrupted"
    assert not (run / ".pendubot-lock").exists()  # the job's run released its lock

    again = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=240)
    assert again.returncode == 0, again.stderr
    res = json.loads((run / "result.json").read_text())
    assert res["status"] == "complete" and res["resumed_from"] == saved
    assert res["rl_env_steps"] == 2000 and (run / "model.zip").is_file()
    assert res["suite"] == {}  # --suite none
    assert not (run / "checkpoint").exists()
    steps = [r["timesteps"] for r in res["curve"]]
    assert steps[0] == 0 and steps == sorted(steps)  # one curve across the two runs


@pytest.mark.slow  # a Dask grid of a real training: 30-90 s
def test_sigint_to_the_command_alone_checkpoints_also_where_it_came_ignored(tmp_path):
    """``kill -INT`` of the command's process alone, started as a script's ``pendubot sweep
    ... &`` starts it (a shell without job control ignores SIGINT in its background
    commands): the command stops as on SIGTERM, exit 130. (It used to keep the inherited
    ignore and train to the end.) Two jobs on one worker: the running one is checkpointed, the
    queued one never starts, and the closing line counts each as what it is."""
    import signal

    out = tmp_path / "sweep"
    # 4,000 env-steps: without the fix the first job would end a few seconds after its first
    # checkpoint; with it the interrupt comes well before
    # a shell that ignores SIGINT, as one without job control does for `... &`, then execs
    # the command (the same process: the signal goes to the command alone)
    ignoring = ["sh", "-c", 'trap "" INT; exec "$@"', "sh", *_sweep_argv(out, 4000, "0,1")]
    run, first, rc, stderr = _signal_at_first_checkpoint(
        ignoring, tmp_path, out, lambda proc: proc.send_signal(signal.SIGINT)
    )
    assert rc == 130, stderr
    saved = json.loads((run / "checkpoint" / "latest.json").read_text())["state"]["rl_env_steps"]
    assert 0 < first <= saved < 4000 and not (run / "result.json").exists()
    assert json.loads((run / "run_manifest.json").read_text())["status"] == "interrupted"
    assert (
        f"interrupted; 1 job(s) interrupted with a checkpoint (td3 {run.name} at {saved:,} "
        "env-steps), 1 not started: run the same command to resume"
    ) in stderr
    other = out / "td3" / ("s1" if run.name == "s0" else "s0")
    assert not (other / "checkpoint").exists()  # the queued job never trained


def test_the_interrupt_summary_counts_each_job_as_what_it_is(tmp_path):
    """By hand: 6 jobs; 2 complete (one before), one interrupted with a checkpoint at 1,216
    env-steps, one interrupted before any, one queued, one without an answer; a queued job
    returns "not started" (run_job with a stop request, as the worker runs it)."""
    from agents.rl import sweep

    job = _spec(tmp_path / "sweep").jobs(_spec(tmp_path / "sweep").identity())[0]
    try:
        sweep.request_stop("client")
        queued = sweep.run_job(job)
    finally:
        sweep.clear_stop()
    assert queued["status"] == "not started" and queued["checkpoint_steps"] is None
    assert not job.run_dir.exists()  # nothing written for it
    results = [
        {"status": "complete", "skipped": True},
        {"status": "complete", "skipped": False},
        {"status": "interrupted", "algo": "td3", "seed": 3, "checkpoint_steps": 1216},
        {"status": "interrupted", "algo": "td3", "seed": 4, "checkpoint_steps": None},
        queued,
    ]
    summary = sweep.SweepOutcome(results, 0.0, interrupted=True).stopped_summary(6)
    assert summary == (
        "1 job(s) interrupted with a checkpoint (td3 s3 at 1,216 env-steps), 1 interrupted "
        "before their first checkpoint, 1 not started, 1 still running when the wait ended"
    )
    two = sweep.SweepOutcome([queued, queued], 0.0).stopped_summary(2)
    assert two == "0 job(s) interrupted with a checkpoint, 2 not started"


def test_the_commands_stop_request_wins_over_a_workers_own():
    """A signal to the whole process group (Ctrl-C) reaches the local workers with the
    command: the worker's own stop would hand its job back to the closing scheduler, over
    and over, until the command gave up waiting (two minutes, the job counted as not
    checkpointed); the command's request, which follows, turns it into ``interrupted``."""
    from agents.rl import sweep

    try:
        sweep.request_stop("worker")
        sweep.request_stop("client")
        assert sweep._STOP["reason"] == "client"
        sweep.request_stop("worker")  # the worker's signal after the command's request
        assert sweep._STOP["reason"] == "client"
    finally:
        sweep.clear_stop()


# ------------------------------------------------------------------------------ statistics
def test_iqm_and_probability_of_improvement_by_hand():
    import numpy as np

    from agents.rl.sweep_report import interval_estimate, iqm, probability_of_improvement

    assert iqm(np.arange(1.0, 9.0)) == 4.5  # the middle half of 1..8: mean(3, 4, 5, 6)
    assert iqm(np.array([0.0, 1, 2, 3, 100])) == 2.0  # one cut off each end of five
    assert iqm(np.array([[1.0, 2], [3, 4], [5, 6], [7, 8]])) == 4.5  # all runs and tasks
    # 3 of 4 pairs better, one tie: (1 + 1 + 1 + 0.5) / 4
    assert probability_of_improvement([2.0, 3.0], [1.0, 2.0], reps=100)[0] == 0.875
    assert probability_of_improvement([1.0, 1.0], [1.0, 1.0], reps=100) == (0.5, 0.5, 0.5)
    point, lo, hi = interval_estimate(np.arange(1.0, 9.0), reps=5000)
    assert point == 4.5 and 1.0 < lo < 4.5 < hi < 8.0
    assert interval_estimate(np.full(5, 0.25), reps=100) == (0.25, 0.25, 0.25)
    # a run that never reached a steady state (infinite RMS) is a valid order statistic
    point, lo, hi = interval_estimate(-np.array([0.1, 0.2, np.inf, 0.3]), reps=2000)
    assert point == -0.25 and hi <= -0.1 and lo == -np.inf


def _synthetic(out: Path, finals: dict[str, list[float]], best_offset: float = 0.5) -> None:
    from agents.rl.sweep import GRID_FILE, RESULT_FILE

    seeds = list(range(len(next(iter(finals.values())))))
    out.mkdir()
    grid = {"algos": list(finals), "seeds": seeds, "budget": {"kind": "timesteps", "value": 100}}
    (out / GRID_FILE).write_text(json.dumps(grid))
    for algo, values in finals.items():
        for seed, v in zip(seeds, values, strict=True):

            def rec(x, steps):
                return {
                    "env_steps": steps,
                    "success_rate": x / 10,
                    "mean_return": x,
                    "rms_error_median": 1.0 / (1 + x),
                }

            curve = [rec(0.0, 0), rec(v + best_offset, 50), rec(v, 100)]
            res = {
                "status": "complete",
                "algo": algo,
                "seed": seed,
                "final": curve[-1],
                "best": curve[1],
                "curve": curve,
            }
            (out / algo / f"s{seed}").mkdir(parents=True)
            (out / algo / f"s{seed}" / RESULT_FILE).write_text(json.dumps(res))
    (out / "td3" / "s9").mkdir(parents=True)  # a failed job outside the grid is ignored


def test_the_report_of_known_results(tmp_path, capsys):
    import csv

    from agents.cli import main

    out = tmp_path / "sweep"
    _synthetic(out, {"ppo": [1.0, 2, 3, 4, 5, 6, 7, 8], "sac": [3.0, 4, 5, 6, 7, 8, 9, 10]})
    assert main(["sweep", "--report", str(out), "--quiet"]) == 0
    rep = out / "report"
    rows = list(csv.DictReader((rep / "scores.csv").open()))
    get = {(r["algo"], r["checkpoint"], r["metric"]): r for r in rows}
    assert float(get["ppo", "final", "mean_return"]["iqm"]) == pytest.approx(4.5)
    assert float(get["sac", "final", "mean_return"]["iqm"]) == pytest.approx(6.5)
    assert float(get["ppo", "best", "mean_return"]["iqm"]) == pytest.approx(5.0)
    assert float(get["ppo", "final", "success_rate"]["iqm"]) == pytest.approx(0.45)
    # lower is better for the RMS: its IQM is that of the values, the CI around it
    rms = get["ppo", "final", "rms_error_median"]
    assert float(rms["iqm"]) == pytest.approx(sum(1 / (1 + x) for x in (3, 4, 5, 6)) / 4) and float(
        rms["ci_low"]
    ) <= float(rms["iqm"]) <= float(rms["ci_high"])
    for r in rows:
        if r["section"] != "held-out":  # the suite's rows are missing here (no suite entry)
            continue
        assert float(r["ci_low"]) <= float(r["iqm"]) <= float(r["ci_high"]) and r["runs"] == "8"
    poi = {
        (r["checkpoint"], r["metric"]): r for r in csv.DictReader((rep / "improvement.csv").open())
    }
    # sac = ppo + 2 on 8 runs: sac s_i = i + 2 beats ppo s_j for j <= i + 1, 43 of the 64
    # pairs, and ties 6 (j = i + 2): (43 + 6 / 2) / 64
    assert float(poi["final", "mean_return"]["poi"]) == pytest.approx(46 / 64)
    assert float(poi["final", "rms_error_median"]["poi"]) == pytest.approx(46 / 64)
    text = (rep / "report.md").read_text()
    assert "IQM" in text and "95 % CI" in text and "Probability of improvement over ppo" in text
    assert (rep / "curves.png").read_bytes().startswith(b"\x89PNG")


def test_the_report_shows_a_checkpointed_job_as_interrupted_or_in_progress(tmp_path):
    """Of a grid of five seeds, two complete; s2 a real run interrupted at its checkpoint;
    s3 the same checkpoint with a live run holding its lock (this process); s4 nothing. The
    report says each as it is, at the checkpoint's env-steps (``latest.json``, as the training
    wrote it), and keeps them out of the statistics."""
    import fcntl
    import os
    import shutil

    from agents.cli import main
    from agents.outputs import LOCK_NAME
    from agents.rl.sweep import GRID_FILE

    out = tmp_path / "sweep"
    _synthetic(out, {"ppo": [1.0, 2.0]})
    grid = json.loads((out / GRID_FILE).read_text())
    (out / GRID_FILE).write_text(json.dumps({**grid, "seeds": [0, 1, 2, 3, 4]}))
    cut, live = out / "ppo" / "s2", out / "ppo" / "s3"
    with pytest.raises(TrainingInterrupted):
        train(_opts(cut, "ppo"), callbacks=[InterruptAt(300)])
    steps = json.loads((cut / "checkpoint" / "latest.json").read_text())["state"]["rl_env_steps"]
    assert steps > 0
    shutil.copytree(cut / "checkpoint", live / "checkpoint")
    fd = os.open(live / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a run in progress holds it
        os.write(fd, str(os.getpid()).encode())
        assert main(["sweep", "--report", str(out), "--quiet"]) == 0
    finally:
        os.close(fd)
    text = (out / "report" / "report.md").read_text()
    assert f"- ppo: s2 (at {steps:,} env-steps) interrupted\n" in text
    assert f"- ppo: s3 (at {steps:,} env-steps) in progress\n" in text
    assert "- ppo: s4 not run yet\n" in text
    report = json.loads((out / "report" / "report.json").read_text())
    state = {m["seed"]: (m["status"], m["checkpoint_steps"]) for m in report["missing"]}
    assert state == {2: ("interrupted", steps), 3: ("in progress", steps), 4: ("not run yet", None)}
    assert report["grids"][0]["complete"] == 2  # the statistics hold the two complete runs


def test_the_report_needs_a_sweep(tmp_path):
    from agents.cli import main

    assert main(["sweep", "--report", str(tmp_path)]) == 2


# ------------------------------------------------------------------ the report: suite, budgets
def _rec(steps: float, wall: float, ret: float, success: float = 0.5, rms: float = 0.1) -> dict:
    """A held-out evaluation record of a learning curve."""
    return {"env_steps": steps, "timesteps": steps, "wall_time": wall, "mean_return": ret,
            "success_rate": success, "rms_error_median": rms}  # fmt: skip


def _suite_entry(nominal: float, reference: float, plant: float, rms, version: str = "1"):
    """A result's ``suite`` entry: the same scores for the final and the best model."""
    cats = {
        "nominal": {"success_rate": nominal, "rms_error_median": rms},
        "reference": {"success_rate": reference, "rms_error_median": 0.1},
        "plant": {"success_rate": plant, "rms_error_median": 0.1},
    }
    return {"suite": version, "final": cats, "best": cats}


def _sweep(out: Path, runs: dict[str, list[dict]]) -> None:
    """A sweep directory by hand: ``runs[algo][seed]`` is merged into a complete result
    (``curve`` given or one evaluation; final = the curve's last record)."""
    from agents.rl.sweep import GRID_FILE, RESULT_FILE

    out.mkdir(parents=True)
    jobs = {a: list(range(len(r))) for a, r in runs.items()}
    grid = {"algos": list(runs), "seeds": sorted({s for v in jobs.values() for s in v}),
            "jobs": jobs, "env_id": "PendubotTrack-v2", "budget": {"kind": "standard"}}  # fmt: skip
    (out / GRID_FILE).write_text(json.dumps(grid))
    for algo, results in runs.items():
        for seed, extra in enumerate(results):
            if extra is None:  # a job not run yet
                continue
            curve = extra.get("curve", [_rec(100, 1.0, 0.0)])
            res = {"status": "complete", "algo": algo, "seed": seed, "curve": curve,
                   "final": curve[-1], "best": curve[-1], "env_steps": curve[-1]["env_steps"],
                   "wall_time": curve[-1]["wall_time"] + 1.0, **extra}  # fmt: skip
            (out / algo / f"s{seed}").mkdir(parents=True)
            (out / algo / f"s{seed}" / RESULT_FILE).write_text(json.dumps(res))


def _csv(path: Path) -> dict[tuple[str, str, str], dict]:
    import csv

    return {(r["algo"], r["checkpoint"], r["metric"]): r for r in csv.DictReader(path.open())}


@pytest.fixture
def fake_expert(monkeypatch):
    """The expert's run on the suite replaced by known scores; the calls are counted."""
    import agents.evaluation.evaluate as ev

    calls = []
    scores = {
        "nominal": {"success_rate": 0.25, "rms_error_median": 5e-4},
        "reference": {"success_rate": 0.5, "rms_error_median": 1e-3},
        "plant": {"success_rate": 0.3, "rms_error_median": 2e-3},
        "all": {"success_rate": 0.35, "rms_error_median": 1e-3},
    }
    monkeypatch.setattr(ev, "run_suite", lambda policy, suite, **kw: calls.append(policy) or [])
    monkeypatch.setattr(ev, "summarize_results", lambda rows: scores)
    return calls


@pytest.mark.slow  # a few reports of 50,000 resamples and a figure each
def test_the_suite_scores_by_hand_with_older_results_missing_and_the_cached_expert(
    tmp_path, fake_expert
):
    """Suite rows: IQM of five runs drops one at each end; an older result (no ``suite``)
    is left out and counted; an arm without any is 'missing', not a crash; the expert's
    row is computed once, then read from the report directory's cache."""
    from agents.cli import main

    nominal = [0.0, 0.5, 0.75, 1.0, 1.0]
    rms = [1e-3, 2e-3, 3e-3, 4e-3, None]  # None: no steady state, an infinite RMS
    ppo = [{"suite": _suite_entry(n, 0.2, 0.6, r)} for n, r in zip(nominal, rms, strict=True)]
    ppo.append({})  # seed 5: written before the suite was scored
    td3 = [{"suite": _suite_entry(1.0, 0.2, 0.6, 1e-3)} for _ in range(3)]
    out = tmp_path / "sweep"
    _sweep(out, {"ppo": ppo, "td3": td3, "sac": [{}, {}]})
    assert main(["sweep", "--report", str(out), "--quiet"]) == 0
    rows = _csv(out / "report" / "scores.csv")
    nom = rows["ppo", "final", "suite_nominal_success_rate"]
    assert float(nom["iqm"]) == pytest.approx(0.75)  # mean(0.5, 0.75, 1.0)
    assert (nom["runs"], nom["of"]) == ("5", "6")  # seed 5 has no suite entry
    ref = rows["ppo", "best", "suite_reference_success_rate"]
    # five equal values: the interval is the value (to the rounding of a mean of 0.2s)
    assert [float(ref[k]) for k in ("iqm", "ci_low", "ci_high")] == pytest.approx([0.2] * 3)
    # the RMS without steady state is the worst value: mean(2e-3, 3e-3, 4e-3) after the cut
    assert float(rows["ppo", "final", "suite_nominal_rms_error_median"]["iqm"]) == pytest.approx(
        3e-3
    )
    assert rows["sac", "final", "suite_plant_success_rate"]["runs"] == "0"
    assert rows["sac", "final", "suite_plant_success_rate"]["iqm"] == ""
    poi = _csv(out / "report" / "improvement.csv")
    # td3's three 1.0 against ppo's five: 9 wins and 6 ties of 15 pairs
    assert float(poi["td3", "final", "suite_nominal_success_rate"]["poi"]) == pytest.approx(0.8)
    assert poi["sac", "final", "suite_nominal_success_rate"]["poi"] == ""
    text = (out / "report" / "report.md").read_text()
    assert "| ppo | final | 6 of 6 | 0.75 [" in text and "(5 of 6 runs)" in text
    assert "| sac | final | 2 of 2 | missing | missing | missing | missing |" in text
    assert "| expert | - | deterministic | 0.25 | 0.50 | 0.30 | 5e-4 | - |" in text
    assert fake_expert == ["expert"]
    cached = json.loads((out / "report" / "expert.json").read_text())
    assert cached["suite"] == "1" and cached["scores"]["nominal"]["success_rate"] == 0.25
    assert main(["sweep", "--report", str(out), "--quiet"]) == 0
    assert fake_expert == ["expert"]  # the second report read the cache
    assert "| expert | - | deterministic | 0.25 |" in (out / "report" / "report.md").read_text()


@pytest.mark.slow
def test_the_expert_reference_row_is_the_experts_suite_v1_scores(tmp_path):
    """The real expert on suite v1 (about 7 s in a fresh process): the scores docs/rl.md
    states for it, 16 of 17 nominal, 32 of 32 reference, 35 of 40 plant episodes, nominal
    RMS 1.98e-4 rad (to the 3 digits the docs give)."""
    from agents.rl.sweep_report import expert_scores

    found = expert_scores("1", cache=tmp_path / "expert.json")
    assert found is not None
    sc = found["scores"]
    assert sc["nominal"]["success_rate"] == pytest.approx(16 / 17)
    assert sc["reference"]["success_rate"] == 1.0 and sc["plant"]["success_rate"] == 0.875
    assert sc["nominal"]["rms_error_median"] == pytest.approx(1.98e-4, abs=5e-7)
    assert expert_scores("another-suite") is None  # not a suite the package has


def test_the_curve_is_read_at_the_last_evaluation_at_or_before_the_point():
    from agents.rl.sweep_report import curve_at

    res = {"curve": [_rec(0, 1, 0), _rec(1000, 10, 10), _rec(2000, 20, 20)],
           "env_steps": 2000, "wall_time": 21.0}  # fmt: skip
    assert curve_at(res, "env_steps", 1500)["mean_return"] == 10  # not interpolated
    assert curve_at(res, "env_steps", 1000)["mean_return"] == 10  # at: included
    assert curve_at(res, "env_steps", 2000)["mean_return"] == 20
    assert curve_at(res, "env_steps", 2001) is None  # the run ended before the point
    assert curve_at(res, "wall_time", 19.9)["mean_return"] == 10
    assert curve_at(res, "wall_time", 21.0)["mean_return"] == 20  # its own end
    assert curve_at(res, "wall_time", 0.5) is None  # no evaluation yet


def _budget_sweep(out: Path) -> None:
    """ppo: 3000 env-steps in 32 and 33 s; sac: 1000 env-steps in 101 s (two seeds each;
    a run's training wall time is its last evaluation's and 1 s, :func:`_sweep`)."""
    ppo = [
        {"curve": [_rec(k * 1000, 1 + 10 * k + s, 10 * k + s) for k in range(4)]} for s in (0, 1)
    ]
    sac = [{"curve": [_rec(0, 2, s), _rec(500, 50, 5 + s), _rec(1000, 100, 7 + s)]} for s in (0, 1)]
    _sweep(out, {"ppo": ppo, "sac": sac})


@pytest.mark.slow  # a few reports of 50,000 resamples and a figure each
def test_equal_budgets_default_to_the_shortest_run_and_take_chosen_points(tmp_path):
    """Default: the smallest final env-steps (sac's 1000) and the smallest training wall time
    (ppo s0's 32 s); chosen points leave out the runs that ended before them."""
    from agents.cli import main

    out = tmp_path / "sweep"
    _budget_sweep(out)
    assert main(["sweep", "--report", str(out), "--quiet"]) == 0
    rows = _csv(out / "report" / "scores.csv")
    # at 1000 env-steps: ppo's evaluation there (10, 11), sac's last (7, 8)
    assert float(rows["ppo", "at_steps", "mean_return"]["iqm"]) == 10.5
    assert float(rows["sac", "at_steps", "mean_return"]["iqm"]) == 7.5
    assert float(rows["ppo", "at_steps", "mean_return"]["at"]) == 1000
    # at 32 s: ppo s0's last evaluation (31 s: 30) and s1's at 32 s (31); sac's at 2 s (0, 1)
    assert float(rows["ppo", "at_minutes", "mean_return"]["iqm"]) == 30.5
    assert float(rows["sac", "at_minutes", "mean_return"]["iqm"]) == 0.5
    assert float(rows["sac", "at_minutes", "mean_return"]["at"]) == pytest.approx(32 / 60)
    text = (out / "report" / "report.md").read_text()
    assert "last held-out evaluation at or before the point" in text
    assert "held-out starts of `pendubot train`, not the benchmark suite" in text
    argv = ["sweep", "--report", str(out), "--at-steps", "1500", "--at-minutes", "1", "--quiet"]
    assert main(argv) == 0
    rows = _csv(out / "report" / "scores.csv")
    assert float(rows["ppo", "at_steps", "mean_return"]["iqm"]) == 10.5  # 1000 <= 1500 < 2000
    assert rows["sac", "at_steps", "mean_return"]["runs"] == "0"  # ended at 1000
    assert rows["ppo", "at_minutes", "mean_return"]["runs"] == "0"  # ended at 32 s
    assert float(rows["sac", "at_minutes", "mean_return"]["iqm"]) == 5.5  # at 50 s of 60


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--at-steps", "0"], "--at-steps must be a positive int"),
        (["--at-steps", "-5"], "--at-steps must be a positive int"),
        (["--at-steps", "1.5"], "--at-steps must be a positive number"),
        (["--at-steps", "many"], "--at-steps must be a positive number"),
        (["--at-minutes", "nan"], "--at-minutes must be a positive float"),
        (["--at-minutes", "0"], "--at-minutes must be a positive float"),
        (["--at-steps", "5000"], "--at-steps 5000 is beyond every run's end"),
        (["--at-minutes", "2"], "--at-minutes 2 is beyond every run's end"),
    ],
)
def test_bad_equal_budgets_are_one_line_and_exit_2_before_writing(tmp_path, capsys, args, message):
    from agents.cli import main

    out = tmp_path / "sweep"
    _budget_sweep(out)
    assert main(["sweep", "--report", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err, err
    assert not (out / "report").exists()


@pytest.mark.slow  # a few reports of 50,000 resamples and a figure each
def test_several_directories_compare_in_one_report_over_the_first_ones_ppo(tmp_path, capsys):
    from agents.cli import main

    a, dr = tmp_path / "grid-a", tmp_path / "ppo-dr"
    _sweep(a, {"ppo": [{"curve": [_rec(100, 1, v)]} for v in (1, 2, 3, 4, 5)]})
    _sweep(dr, {"ppo": [{"curve": [_rec(100, 1, v)]} for v in (3, 4, 5, 6, 7)], "td3": [None]})
    assert main(["sweep", "--report", str(a), str(dr), "--quiet"]) == 0
    rep = tmp_path / "report"  # several directories in one parent: PARENT/report
    rows = _csv(rep / "scores.csv")
    assert {k[0] for k in rows} == {"ppo (grid-a)", "ppo (ppo-dr)", "td3 (ppo-dr)"}
    assert float(rows["ppo (ppo-dr)", "final", "mean_return"]["iqm"]) == 5.0
    poi = _csv(rep / "improvement.csv")
    # 3..7 against 1..5: 20.5 of 25 pairs (ties a half), over the first directory's ppo
    row = poi["ppo (ppo-dr)", "final", "mean_return"]
    assert row["reference"] == "ppo (grid-a)" and float(row["poi"]) == pytest.approx(20.5 / 25)
    text = (rep / "report.md").read_text()
    assert "td3 (ppo-dr): s0 not run yet" in text and "| ppo (grid-a) | final | 5 of 5 |" in text
    # one directory keeps its plain labels and its own report directory
    assert main(["sweep", "--report", str(dr), "--out", str(tmp_path / "one"), "--quiet"]) == 0
    assert {k[0] for k in _csv(tmp_path / "one" / "scores.csv")} == {"ppo", "td3"}
    assert "No `ppo`" not in (tmp_path / "one" / "report.md").read_text()
    capsys.readouterr()
    other = tmp_path / "elsewhere" / "grid-a"
    _sweep(other, {"ppo": [{}]})
    for argv in ([str(a), str(other)], [str(a), str(a)], [str(dr), str(a)]):
        code = main(["sweep", "--report", *argv, "--out", str(tmp_path / "x"), "--quiet"])
        if argv[0] == str(dr):  # the first directory has ppo too: fine, over its ppo
            assert code == 0
            assert (
                _csv(tmp_path / "x" / "improvement.csv")["ppo (grid-a)", "final", "mean_return"][
                    "reference"
                ]
                == "ppo (ppo-dr)"
            )
            continue
        assert code == 2
        assert capsys.readouterr().err.count("\n") == 1  # one line
    assert main(["sweep", "--report", str(a), str(other), "--quiet"]) == 2  # no common parent


def test_a_resumed_run_keeps_counting_its_wall_time(tmp_path):
    """The wall time of the evaluations after a resume, and the run's, count the time before
    the interruption: the checkpoint's wall time is moved 1000 s on, and every later record
    is past it (a clock started afresh would give a few seconds)."""
    with pytest.raises(TrainingInterrupted):
        train(_opts(tmp_path / "cut", "ppo"), callbacks=[InterruptAt(300)])
    latest_path = tmp_path / "cut" / "checkpoint" / "latest.json"
    latest = json.loads(latest_path.read_text())
    before = len(latest["state"]["curve"])
    latest["state"]["wall_time"] += 1000.0
    latest_path.write_text(json.dumps(latest))
    res = train(_opts(tmp_path / "cut", "ppo", resume=True))
    walls = [r["wall_time"] for r in res.eval_curve]
    assert walls == sorted(walls) and len(walls) > before
    assert all(w > 1000.0 for w in walls[before:]) and all(w < 1000.0 for w in walls[:before])
    assert res.wall_time > 1000.0
    assert json.loads((tmp_path / "cut" / "summary.json").read_text())["wall_time"] > 1000.0


def test_the_curves_figure_keeps_its_panels_with_many_arms():
    """Thirty arms of synthetic curves at budgets 100x apart (a symlog axis): the legend
    lies below the four panels, which keep at least a fifth of the figure's height each
    (a legend inside the first panel collapsed them to nothing), every x axis starts at 0,
    and no two arms share colour and line style."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from agents.rl.sweep_report import Arm, plot_curves

    def run(steps, seconds):
        curve = [{"env_steps": f * steps, "wall_time": f * seconds,
                  "success_rate": f, "mean_return": 100 * f} for f in (0.0, 0.5, 1.0)]  # fmt: skip
        return {"env_steps": steps, "wall_time": seconds, "curve": curve}

    arms = [Arm(f"algo{i} (grid{i})", "ppo", Path("."), [run(10**4 * 10 ** (i % 3), 60.0)] * 3)
            for i in range(30)]  # fmt: skip
    fig = plot_curves(arms, None, None)
    FigureCanvasAgg(fig)
    fig.canvas.draw()
    panels = fig.axes
    assert len(panels) == 4
    for ax in panels:
        assert ax.get_position().height > 0.2
        assert ax.get_xlim()[0] == 0.0
    (legend,) = fig.legends
    assert len(legend.get_texts()) == 30
    assert legend.get_window_extent().y1 < min(ax.get_window_extent().y0 for ax in panels)
    styles = {(line.get_color(), line.get_linestyle()) for line in panels[0].get_lines()
              if line.get_label().startswith("algo")}  # fmt: skip
    assert len(styles) == 30

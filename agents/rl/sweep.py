"""``pendubot sweep``: a grid of independent training runs (algorithms x seeds) on Dask.

::

    pendubot sweep --algos ppo,sac,td3 --seeds 0,1,2,3,4 [--timesteps N | --budget-minutes M]
                   [--workers K | --scheduler tcp://HOST:PORT] --out DIR [--quiet]

Each job is one :func:`agents.rl.train.train` run, the very training of ``pendubot train``,
into ``DIR/ALGO/sSEED/`` (``model.zip``, ``best_model.zip``, ``summary.json``, ...), and ends
with ``DIR/ALGO/sSEED/result.json`` (:func:`job_result`, written atomically): the final and
the best-checkpoint scores on the held-out starts, the learning curve, env-steps, wall time,
hyperparameters and versions. ``DIR/sweep.json`` holds the grid's identity
(:meth:`SweepSpec.identity`): algorithms, seeds, budget, the resolved hyperparameters of each
algorithm, evaluation settings and versions. A ``DIR`` grows: a later command may add
seeds or algorithms (:func:`merge_grids`), but one that differs in the budget, the env, the
evaluation, the versions or an algorithm's hyperparameters is another grid, refused before
any job starts.

The budget is one of (``docs/sweep.md``, the protocol):

* ``timesteps``: the same RL env-steps for every algorithm;
* ``budget_minutes``: the same wall-clock minutes of one core for every job (the algorithm's
  standard ``n_timesteps`` is the horizon of its schedules and evaluations, and its end if
  reached first);
* neither: each algorithm's standard budget (``n_timesteps`` of its hyperparameter file).

The engine is Dask distributed: a ``LocalCluster`` of single-threaded worker processes, or a
running scheduler (``--scheduler``) with workers on several machines. A job is one Dask task,
and idempotent: ``result.json`` with status ``complete`` means done (the job returns it
without training), a checkpoint means resume (:mod:`agents.rl.checkpoint`). A task whose
worker dies is run again on another worker by the scheduler (up to :data:`ALLOWED_FAILURES`
times), and resumes from the last checkpoint; so no job is lost, and none runs twice to
completion. A job that raises is recorded as ``result.json`` with status ``failed`` and its
message; the other jobs go on, and the next run of the command tries it again.

Stopping: Ctrl-C or SIGTERM of the command asks every worker to stop
(:func:`request_stop`); the running jobs checkpoint and return ``interrupted``, and the same
command resumes them. A worker stopped on its own (SIGINT, SIGTERM of ``dask worker``, its
close) checkpoints its job and hands it back to the scheduler (``distributed.Reschedule``).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import platform
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3
import torch as th
from distributed import WorkerPlugin
from stable_baselines3.common.callbacks import BaseCallback

import pendubot_env
from agents.algos import get_algo
from agents.outputs import RunInUseError, UsageError, dumps_json, signals_as_interrupt, write_json
from agents.rl.callbacks import EVAL_SEED, checkpoint_score
from agents.rl.checkpoint import CHECKPOINT_DIR
from agents.rl.checks import check_hyperparams
from agents.rl.config import TrainOptions, load_hyperparams, randomization, read_config
from agents.rl.train import TrainingInterrupted, train
from pendubot_env import ENV_ID_V2, ENV_KWARGS

__all__ = [
    "ALLOWED_FAILURES",
    "GRID_FILE",
    "GRID_LOCK",
    "RESULT_FILE",
    "SHARED_KEYS",
    "SUITES",
    "Job",
    "SweepOutcome",
    "SweepSpec",
    "checkpoint_steps",
    "grid_jobs",
    "job_digest",
    "job_result",
    "merge_grids",
    "parse_list",
    "read_configs",
    "read_results",
    "request_stop",
    "run_job",
    "run_sweep",
    "suite_scores",
    "versions",
    "write_grid",
]

#: The grid's identity, in ``--out``.
GRID_FILE = "sweep.json"
#: The lock file of a grid directory: held (``flock``) while a command merges its ``sweep.json``.
GRID_LOCK = ".pendubot-grid-lock"
#: A job's result, in its run directory.
RESULT_FILE = "result.json"
#: The benchmark suites a finished job is scored on (``--suite``; see :func:`suite_scores`).
SUITES = ("default", "quick", "none")
#: How often the scheduler runs a task again whose worker died (Dask's ``allowed-failures``).
ALLOWED_FAILURES = 3
#: How often a task that raised is run again (Dask's ``retries``; a job records its own
#: errors as ``failed``, so these are errors of the job machinery itself).
RETRIES = 2


def versions() -> dict[str, str]:
    """The versions a result depends on (recorded in the grid and in every result)."""
    import dask

    return {
        "pendubot": pendubot_env.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": th.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "dask": dask.__version__,
    }


def read_configs(
    items: Sequence[str], algos: Sequence[str], env_id: str = ENV_ID_V2
) -> dict[str, dict[str, Any]]:
    """``--config ALGO=FILE`` items as ``{algo: overrides}``: each ``FILE`` read as
    ``pendubot train --config`` reads it (:func:`agents.rl.config.read_config`, the ``env_id``
    entry of a Zoo file), each ``ALGO`` one of ``algos``, at most once. A problem is a
    one-line :class:`~agents.outputs.UsageError` naming the item."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        algo, sep, path = str(item).partition("=")
        algo = algo.strip().lower()
        if not sep or not algo or not path:
            raise UsageError(f"--config must be ALGO=FILE, got {item!r}")
        try:
            get_algo(algo)
        except ValueError as err:
            raise UsageError(f"--config {item}: {err}") from None
        if algo not in algos:
            raise UsageError(f"--config {item}: {algo} is not in --algos ({','.join(algos)})")
        if algo in out:
            raise UsageError(f"--config: {algo} given twice")
        try:
            out[algo] = read_config(Path(path), env_id)
        except (OSError, ValueError, TypeError) as err:
            raise UsageError(f"--config {item}: {err}") from None
    return out


def parse_list(text: str, what: str, kind: Callable[[str], Any] = str) -> tuple[Any, ...]:
    """``"a,b,c"`` as a tuple (``kind`` of each item); empty items or duplicates are errors."""
    items = [t.strip() for t in str(text).split(",")]
    if not all(items):
        raise UsageError(f"{what}: empty item in {text!r}")
    try:
        values = tuple(kind(t) for t in items)
    except ValueError:
        raise UsageError(f"{what}: not a list of {kind.__name__} values: {text!r}") from None
    dup = sorted({str(v) for v in values if values.count(v) > 1})
    if dup:
        raise UsageError(f"{what}: duplicate {', '.join(dup)}")
    return values


# ------------------------------------------------------------------------------------ the grid
@dataclass(frozen=True)
class SweepSpec:
    """The grid of a sweep (validated on construction: :class:`~agents.outputs.UsageError`).

    ``config`` maps an algorithm to overrides of its hyperparameters (what ``--config`` is
    to ``pendubot train``; the command's ``--config ALGO=FILE``, :func:`read_configs`), which
    enter the grid's identity with the resolved hyperparameters; ``eval_*`` are
    :class:`agents.rl.config.TrainOptions`'s.
    """

    algos: tuple[str, ...]
    seeds: tuple[int, ...]
    out: Path
    timesteps: int | None = None
    budget_minutes: float | None = None
    env_id: str = ENV_ID_V2
    config: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    eval_episodes: int = 8
    eval_freq: int | None = None
    eval_duration: float = 30.0
    suite: str = "default"

    def __post_init__(self) -> None:
        if not self.algos or not self.seeds:
            raise UsageError("a sweep needs at least one algorithm and one seed")
        for name, values in (("--algos", self.algos), ("--seeds", self.seeds)):
            dup = sorted({str(v) for v in values if list(values).count(v) > 1})
            if dup:
                raise UsageError(f"{name}: duplicate {', '.join(dup)}")
        try:
            for a in self.algos:
                get_algo(a)
        except ValueError as err:
            raise UsageError(f"--algos: {err}") from None
        bad = [s for s in self.seeds if isinstance(s, bool) or not isinstance(s, int)]
        if bad or any(not 0 <= s < EVAL_SEED for s in self.seeds):
            raise UsageError(f"--seeds must be integers in [0, {EVAL_SEED}), got {self.seeds}")
        if self.timesteps is not None and self.budget_minutes is not None:
            raise UsageError("--timesteps and --budget-minutes exclude each other")
        if self.timesteps is not None and self.timesteps <= 0:
            raise UsageError(f"--timesteps must be positive, got {self.timesteps}")
        if self.budget_minutes is not None and not self.budget_minutes > 0:
            raise UsageError(f"--budget-minutes must be positive, got {self.budget_minutes}")
        if self.env_id not in ENV_KWARGS:
            raise UsageError(f"--env must be one of {sorted(ENV_KWARGS)}, got {self.env_id!r}")
        if self.suite not in SUITES:
            raise UsageError(f"--suite must be one of {list(SUITES)}, got {self.suite!r}")
        unknown = sorted(set(self.config) - set(self.algos))
        if unknown:
            raise UsageError(f"config for algorithms outside the grid: {unknown}")

    @property
    def budget(self) -> dict[str, Any]:
        """``{"kind": "timesteps"|"minutes"|"standard", "value": ...}``."""
        if self.timesteps is not None:
            return {"kind": "timesteps", "value": int(self.timesteps)}
        if self.budget_minutes is not None:
            return {"kind": "minutes", "value": float(self.budget_minutes)}
        return {"kind": "standard", "value": None}

    def hyperparameters(self) -> dict[str, dict[str, Any]]:
        """Each algorithm's resolved hyperparameters (file entry and overrides)."""
        out = {}
        for algo in self.algos:
            over = dict(self.config.get(algo, {}))
            if "bc" in over:  # a sweep's jobs clone no expert
                raise UsageError(f"{algo}: a sweep's config takes no 'bc' settings (no --bc)")
            try:
                hp, _ = load_hyperparams(algo, over, self.env_id)
                check_hyperparams(algo, hp, timesteps=self.timesteps)
                randomization(hp)
            except (ValueError, TypeError) as err:
                raise UsageError(f"{algo}: {err}") from None
            out[algo] = hp
        return out

    def identity(self) -> dict[str, Any]:
        """What this command's grid is (``DIR/sweep.json``): the settings every job shares
        (:data:`SHARED_KEYS`), each algorithm's hyperparameters, and the jobs."""
        return json.loads(
            dumps_json(
                {
                    "algos": list(self.algos),
                    "seeds": list(self.seeds),
                    "jobs": {a: list(self.seeds) for a in self.algos},
                    "env_id": self.env_id,
                    "budget": self.budget,
                    "hyperparameters": self.hyperparameters(),
                    "eval": {
                        "episodes": self.eval_episodes,
                        "freq": self.eval_freq,
                        "duration": self.eval_duration,
                        "suite": self.suite,
                    },
                    "versions": versions(),
                }
            )
        )

    def jobs(self, identity: Mapping[str, Any]) -> list[Job]:
        """One job per (algorithm, seed) of this command, algorithms outermost."""
        hps = identity["hyperparameters"]
        out = []
        for algo in self.algos:
            horizon = int(hps[algo]["n_timesteps"])
            for seed in self.seeds:
                out.append(
                    Job(
                        algo=algo,
                        seed=seed,
                        run_dir=self.out / algo / f"s{seed}",
                        grid=job_digest(identity, algo),
                        timesteps=horizon if self.timesteps is None else int(self.timesteps),
                        minutes=self.budget_minutes,
                        env_id=self.env_id,
                        config=dict(self.config.get(algo, {})),
                        eval_episodes=self.eval_episodes,
                        eval_freq=self.eval_freq,
                        eval_duration=self.eval_duration,
                        suite=self.suite,
                        versions=dict(identity["versions"]),
                    )
                )
        return out


#: The settings of ``sweep.json`` that every job of a directory shares: a command that
#: differs in any of them is another grid. Algorithms and seeds may be added.
SHARED_KEYS = ("env_id", "budget", "eval", "versions")


def job_digest(identity: Mapping[str, Any], algo: str) -> str:
    """What identifies one algorithm's jobs: the shared settings and its hyperparameters
    (so that adding seeds or algorithms to a directory changes no job's identity)."""
    own = {k: identity.get(k) for k in SHARED_KEYS}
    own["hyperparameters"] = identity["hyperparameters"][algo]
    return hashlib.sha256(dumps_json({"algo": algo, **own}).encode()).hexdigest()[:12]


def grid_jobs(grid: Mapping[str, Any]) -> dict[str, list[int]]:
    """``{algo: seeds}`` of a ``sweep.json`` (one written before ``jobs`` existed: every
    algorithm with every seed)."""
    jobs = grid.get("jobs")
    if isinstance(jobs, dict):
        return {str(a): [int(s) for s in seeds] for a, seeds in jobs.items()}
    return {str(a): [int(s) for s in grid.get("seeds", [])] for a in grid.get("algos", [])}


def merge_grids(prev: Mapping[str, Any], new: Mapping[str, Any]) -> dict[str, Any]:
    """``new`` added to the grid ``prev`` of a directory: the same shared settings and the
    same hyperparameters for the algorithms both have (else
    :class:`~agents.outputs.UsageError` names what differs), the union of the jobs."""
    diff = [k for k in SHARED_KEYS if prev.get(k) != new.get(k)]
    old_hp = prev.get("hyperparameters")
    old_hp = old_hp if isinstance(old_hp, dict) else {}
    changed = [
        a for a in new["hyperparameters"] if a in old_hp and old_hp[a] != new["hyperparameters"][a]
    ]
    if changed:
        diff.append(f"hyperparameters of {', '.join(changed)}")
    if diff:
        raise UsageError(f"holds another grid (different {', '.join(diff)})")
    jobs = grid_jobs(prev)
    for algo, seeds in grid_jobs(new).items():
        jobs[algo] = sorted(set(jobs.get(algo, [])) | set(seeds))
    return {
        **{k: prev[k] for k in SHARED_KEYS},
        "algos": list(jobs),
        "seeds": sorted({s for seeds in jobs.values() for s in seeds}),
        "jobs": jobs,
        "hyperparameters": {**old_hp, **new["hyperparameters"]},
    }


@dataclass(frozen=True)
class Job:
    """One training run of the grid (plain data: it travels to a Dask worker)."""

    algo: str
    seed: int
    run_dir: Path
    grid: str
    timesteps: int
    minutes: float | None
    env_id: str
    config: dict[str, Any]
    eval_episodes: int
    eval_freq: int | None
    eval_duration: float
    suite: str
    versions: dict[str, str]

    @property
    def key(self) -> str:
        """The Dask task key: one task per job of this grid."""
        return f"pendubot-sweep-{self.grid}-{self.algo}-s{self.seed}"

    def options(self) -> TrainOptions:
        return TrainOptions(
            algo=self.algo,
            out=self.run_dir,
            env_id=self.env_id,
            timesteps=self.timesteps,
            seed=self.seed,
            config=dict(self.config),
            eval_episodes=self.eval_episodes,
            eval_freq=self.eval_freq,
            eval_duration=self.eval_duration,
            progress_bar=False,
            threads=1,
            resume=True,
        )


def check_out(out: Path, identity: Mapping[str, Any]) -> dict[str, Any]:
    """The ``sweep.json`` that ``out`` will hold with this command's grid: ``identity``, or
    :func:`merge_grids` of the one it holds already (a directory grows by algorithms and
    seeds). :class:`~agents.outputs.UsageError` if it holds another grid or files of
    something else (nothing is written)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a directory")
    grid = out / GRID_FILE
    if not grid.is_file():
        if out.is_dir() and any(p.name != GRID_LOCK for p in out.iterdir()):
            raise UsageError(f"--out {out} is not empty and holds no {GRID_FILE}: not a sweep")
        return dict(identity)
    try:
        prev = json.loads(grid.read_text())
        if not isinstance(prev, dict):
            raise ValueError("not a JSON object")
    except (OSError, ValueError) as err:
        raise UsageError(f"--out {out}: unreadable {GRID_FILE}: {err}") from None
    try:
        return merge_grids(prev, identity)
    except UsageError as err:
        raise UsageError(f"--out {out} {err}; choose another --out") from None


def write_grid(out: Path, identity: Mapping[str, Any]) -> dict[str, Any]:
    """Add this command's grid to ``out/sweep.json`` and return what it now holds.

    The file is read, merged (:func:`check_out`) and written atomically while the directory's
    :data:`GRID_LOCK` is held, so that two commands that add seeds or algorithms to one
    directory at the same moment both keep theirs: each merges the file as the other left
    it. (Merged from a reading taken before the other's write, one command's jobs would be
    lost from the file, and a report would leave its finished runs out.)

    Raises
    ------
    UsageError
        ``out`` meanwhile holds another grid (as :func:`check_out`).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out / GRID_LOCK, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # held for a read and a write: milliseconds
        grid = check_out(out, identity)
        write_json(out / GRID_FILE, grid, indent=1)
    finally:
        os.close(fd)  # releases the lock; the file stays (no one locks a removed inode)
    return grid


# ------------------------------------------------------------------------------------ one job
#: Set on a worker to stop its jobs (they checkpoint): ``"client"`` (the sweep's request) or
#: ``"worker"`` (the worker itself is stopping: the job goes back to the scheduler).
_STOP: dict[str, str | None] = {"reason": None}
_RUNNING: list[int] = [0]
_LOCK = threading.Lock()


def request_stop(reason: str = "client") -> None:
    """Ask the jobs of this process to checkpoint and stop (run on every worker).

    The sweep's own request (``"client"``) wins over the worker's: when a signal reaches the
    whole process group (Ctrl-C in a terminal, SIGTERM of a batch job), the local workers
    receive it with the command, and their jobs return ``interrupted`` to the stopping
    command instead of going back to its closing scheduler again and again."""
    if reason == "client" or _STOP["reason"] is None:
        _STOP["reason"] = reason


def clear_stop() -> None:
    """Forget a previous stop request (a new sweep on a worker that outlived one)."""
    _STOP["reason"] = None


class SweepCallback(BaseCallback):
    """Stops the training at a stop request (``KeyboardInterrupt``: the run checkpoints)
    or when the wall-clock budget is spent (``False``: the run ends as planned)."""

    def __init__(self, deadline: float | None) -> None:
        super().__init__(verbose=0)
        self.deadline = deadline

    def _on_step(self) -> bool:
        if _STOP["reason"] is not None:
            raise KeyboardInterrupt
        return self.deadline is None or time.perf_counter() < self.deadline


def read_results(path: Path) -> dict[str, Any] | None:
    """A job's ``result.json`` (None if absent or unreadable)."""
    try:
        data = json.loads((Path(path) / RESULT_FILE).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _stopped(job: Job, *, started: bool = True) -> dict[str, Any]:
    """The result of a job stopped by a stop request: ``"interrupted"`` (it trained, and its
    checkpoint's RL env-steps are ``checkpoint_steps``, None if it has none) or ``"not
    started"`` (it was queued). A stopping worker hands the job back to the scheduler instead."""
    if _STOP["reason"] == "worker":
        from distributed import Reschedule

        raise Reschedule(f"{job.key}: the worker is stopping")
    return {
        "status": "interrupted" if started else "not started",
        "algo": job.algo,
        "seed": job.seed,
        "skipped": False,
        "checkpoint_steps": checkpoint_steps(job.run_dir),
    }


def _checkpoint_state(run_dir: Path) -> dict[str, Any]:
    try:
        data = json.loads((Path(run_dir) / CHECKPOINT_DIR / "latest.json").read_text())
        return dict(data["state"])
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def checkpoint_steps(run_dir: Path) -> int | None:
    """The RL env-steps of a job's checkpoint (``RUN/checkpoint/latest.json``, where a
    resume starts), None without a readable one."""
    steps = _checkpoint_state(run_dir).get("rl_env_steps")
    try:
        return None if steps is None else int(steps)
    except (TypeError, ValueError):
        return None


def _train_finished(run_dir: Path) -> bool:
    """The training ended as planned (the job died before its ``result.json``): its
    ``summary.json``, written once the models are, is not marked interrupted. (The manifest
    says ``complete`` a moment later, after the checkpoint's removal: a job killed in
    between is finished all the same.)"""
    try:
        summary = json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(summary, dict) and summary.get("interrupted") is False


def run_job(job: Job) -> dict[str, Any]:
    """Run one job on this process (a Dask task; see the module docstring).

    Returns the job's result (``"skipped": True`` if it was complete before), or after a stop
    request ``{"status": "interrupted", "checkpoint_steps": N}`` (the run is checkpointed at
    ``N`` RL env-steps) or ``{"status": "not started"}`` (the job was still queued).
    """
    t0 = time.perf_counter()
    prev = read_results(job.run_dir)
    if prev is not None and prev.get("status") == "complete":
        return {**prev, "skipped": True}
    if _STOP["reason"] is not None:
        return _stopped(job, started=False)
    with _LOCK:
        _RUNNING[0] += 1
    try:
        return _run_job(job, prev, t0)
    finally:
        with _LOCK:
            _RUNNING[0] -= 1


def _run_job(job: Job, prev: Mapping[str, Any] | None, t0: float) -> dict[str, Any]:
    if prev is not None:  # a failed attempt: tried again
        (job.run_dir / RESULT_FILE).unlink(missing_ok=True)
    state = _checkpoint_state(job.run_dir)
    resumed_from = int(state.get("rl_env_steps", 0))
    try:
        mismatch = {k: v for k, v in versions().items() if job.versions.get(k) != v}
        if mismatch:
            raise RuntimeError(f"this worker's versions {mismatch} differ from the grid's")
        if not _train_finished(job.run_dir):
            deadline = None
            if job.minutes is not None:
                deadline = t0 + 60.0 * job.minutes - float(state.get("wall_time", 0.0))
            train(job.options(), callbacks=[SweepCallback(deadline)])
    except TrainingInterrupted:
        return _stopped(job)
    except RunInUseError as err:  # a copy of this task still runs (its worker was lost, not dead):
        # it writes the result; this one leaves the directory alone
        return {
            "status": "failed",
            "algo": job.algo,
            "seed": job.seed,
            "skipped": False,
            "error": str(err),
            "worker": socket.gethostname(),
        }
    except Exception as err:
        result = {
            "status": "failed",
            "algo": job.algo,
            "seed": job.seed,
            "grid": job.grid,
            "error": f"{type(err).__name__}: {err}".splitlines()[0],
            "worker": socket.gethostname(),
        }
        job.run_dir.mkdir(parents=True, exist_ok=True)
        write_json(job.run_dir / RESULT_FILE, result, indent=1)
        return {**result, "skipped": False}
    try:
        suite = suite_scores(job.algo, job.run_dir, job.suite)
    except Exception as err:  # the training stands; the next run of the command retries
        return {
            "status": "failed",
            "algo": job.algo,
            "seed": job.seed,
            "skipped": False,
            "error": f"scoring on the benchmark suite: {type(err).__name__}: {err}".splitlines()[0],
        }
    result = job_result(
        job, resumed_from=resumed_from, job_wall_time=time.perf_counter() - t0, suite=suite
    )
    write_json(job.run_dir / RESULT_FILE, result, indent=1)
    return {**result, "skipped": False}


def suite_scores(algo: str, run_dir: Path, suite: str = "default") -> dict[str, Any]:
    """The final model and the best checkpoint of a run on a benchmark suite (``default``:
    :func:`agents.evaluation.suite.default_suite`, the table of ``pendubot compare``;
    ``quick``: its small subset; ``none``: no scores): the metrics of each category
    (``nominal``, ``reference``, ``plant``) and of ``all``."""
    from agents.evaluation import suite as suites
    from agents.evaluation.evaluate import run_suite, summarize_results

    if suite == "none":
        return {}
    conditions = suites.default_suite() if suite == "default" else suites.quick_suite()
    out: dict[str, Any] = {"suite": conditions.version}
    for name, file in (("final", "model.zip"), ("best", "best_model.zip")):
        if (Path(run_dir) / file).is_file():
            policy = f"{algo}:{Path(run_dir) / file}"
            out[name] = summarize_results(run_suite(policy, conditions))
    return out


def job_result(
    job: Job,
    *,
    resumed_from: int = 0,
    job_wall_time: float = 0.0,
    suite: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """``result.json`` of a finished job, from its run directory's files (and its scores on
    the benchmark suite, :func:`suite_scores`, if given)."""
    d = job.run_dir
    summary = json.loads((d / "summary.json").read_text())
    config = json.loads((d / "config.json").read_text())
    curve = summary["eval_curve"]
    finite = [{k: float("inf") if v is None else v for k, v in r.items()} for r in curve]
    best = max(range(len(curve)), key=lambda i: checkpoint_score(finite[i])) if curve else None
    return {
        "status": "complete",
        "algo": job.algo,
        "seed": job.seed,
        "grid": job.grid,
        "budget": {"timesteps": job.timesteps, "minutes": job.minutes},
        "final": summary["final_eval"],
        "best": None if best is None else curve[best],
        "suite": dict(suite or {}),
        "curve": curve,
        "rl_env_steps": summary["rl_env_steps"],
        "expert_env_steps": summary["expert_env_steps"],
        "env_steps": summary["rl_env_steps"] + summary["expert_env_steps"],
        "wall_time": summary["wall_time"],
        "job_wall_time": job_wall_time,
        "resumed_from": resumed_from,
        "hyperparameters": config["hyperparams"],
        "versions": {**config["versions"], **versions()},
        "model": "model.zip",
        "best_model": "best_model.zip",
        "worker": socket.gethostname(),
    }


# ------------------------------------------------------------------------------ the engine
class SweepWorkerPlugin(WorkerPlugin):
    """On each Dask worker: SIGINT/SIGTERM and the worker's close stop its jobs (they
    checkpoint and go back to the scheduler); a second signal acts as usual."""

    name = "pendubot-sweep"

    def setup(self, worker: Any) -> None:
        clear_stop()
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous = signal.getsignal(sig)

            def handler(signum: int, frame: Any, previous: Any = previous) -> None:
                if _STOP["reason"] is None:
                    request_stop("worker")
                    return
                signal.signal(signum, previous)
                signal.raise_signal(signum)

            signal.signal(sig, handler)

    def teardown(self, worker: Any) -> None:
        request_stop("worker")
        end = time.monotonic() + 30.0
        while _RUNNING[0] and time.monotonic() < end:  # the jobs checkpoint meanwhile
            time.sleep(0.1)


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did: the results of this run, one per job."""

    results: list[dict[str, Any]]
    wall_time: float
    interrupted: bool = False

    def count(self, status: str, skipped: bool | None = None) -> int:
        return sum(
            r.get("status") == status and (skipped is None or r.get("skipped") is skipped)
            for r in self.results
        )

    def stopped_summary(self, jobs: int) -> str:
        """What an interrupt left of the ``jobs`` jobs of the grid: ``"1 job(s) interrupted
        with a checkpoint (td3 s0 at 1,216 env-steps), 3 not started"``, and the jobs stopped
        before any checkpoint or still running when the command stopped waiting for them
        (:func:`_stop_jobs`), if any."""
        stopped = [r for r in self.results if r.get("status") == "interrupted"]
        saved = [r for r in stopped if r.get("checkpoint_steps") is not None]
        where = ", ".join(
            f"{r['algo']} s{r['seed']} at {r['checkpoint_steps']:,} env-steps" for r in saved
        )
        parts = [f"{len(saved)} job(s) interrupted with a checkpoint"]
        if saved:
            parts[0] += f" ({where})"
        if len(stopped) > len(saved):
            parts.append(f"{len(stopped) - len(saved)} interrupted before their first checkpoint")
        parts.append(f"{self.count('not started')} not started")
        if jobs > len(self.results):
            parts.append(f"{jobs - len(self.results)} still running when the wait ended")
        return ", ".join(parts)


@contextlib.contextmanager
def connect(workers: int, scheduler: str | None) -> Iterator[Any]:
    """A Dask client: on ``scheduler``, or on a new ``LocalCluster`` of ``workers``
    single-threaded processes. An unreachable scheduler is a :class:`~agents.outputs.UsageError`."""
    import dask
    from distributed import Client, LocalCluster

    dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES})
    if scheduler is not None:
        if "://" not in scheduler:
            raise UsageError(
                f"--scheduler must be an address like tcp://HOST:PORT, not {scheduler!r}"
            )
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as err:
            raise UsageError(f"--scheduler {scheduler}: cannot connect: {err}") from None
        with client:
            yield client
        return
    if workers < 1:
        raise UsageError(f"--workers must be positive, got {workers}")
    _fork_warm_workers()
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=50,
    )
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def _fork_warm_workers() -> None:
    """Local workers forked from a server that has imported the training (torch, SB3, the
    env) once, instead of each worker importing it afresh, and again after each restart."""
    import multiprocessing

    import dask
    from distributed.utils import get_mp_context

    if "forkserver" not in multiprocessing.get_all_start_methods():
        return  # spawn (Windows): every worker imports on its own
    dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"})
    get_mp_context().set_forkserver_preload(["distributed", "agents.rl.sweep"])


def run_sweep(
    spec: SweepSpec,
    *,
    workers: int = 2,
    scheduler: str | None = None,
    log: Callable[[str], None] | None = None,
    client_hook: Callable[[Any, Sequence[Any]], None] | None = None,
) -> SweepOutcome:
    """Run the grid's jobs that are not complete yet; see the module docstring.

    Everything (the grid, ``--out``, the scheduler) is checked before the first job
    starts; a problem is a :class:`~agents.outputs.UsageError`. ``log`` gets one line per finished
    job. ``client_hook(client, futures)``, if given, is called once the jobs are submitted
    (tests use it to kill a worker).
    """
    t0 = time.perf_counter()
    identity = spec.identity()
    check_out(spec.out, identity)  # refused before any work; written by write_grid below
    jobs = spec.jobs(identity)
    done = []
    for job in jobs:
        r = read_results(job.run_dir)
        if r is not None and r.get("status") == "complete":
            done.append({**r, "skipped": True})
    todo = [j for j in jobs if not any(d["algo"] == j.algo and d["seed"] == j.seed for d in done)]
    outcome = SweepOutcome(results=list(done), wall_time=0.0)
    if not todo and scheduler is None:  # nothing to run: no cluster to start
        write_grid(spec.out, identity)
    else:
        with connect(workers, scheduler) as client:
            write_grid(spec.out, identity)
            if todo:
                _run_jobs(client, todo, outcome, log, client_hook)
    outcome.wall_time = time.perf_counter() - t0
    return outcome


def _run_jobs(
    client: Any,
    todo: Sequence[Job],
    outcome: SweepOutcome,
    log: Callable[[str], None] | None,
    hook: Callable[[Any, Sequence[Any]], None] | None,
) -> None:
    """Submit the jobs and collect their results as they end. On Ctrl-C (SIGTERM, SIGHUP) every
    worker is asked to stop: the running jobs checkpoint and return ``interrupted``, the
    queued ones return at once; a second interrupt while they do stops waiting for them."""
    client.register_plugin(SweepWorkerPlugin(), name=SweepWorkerPlugin.name)
    client.run(clear_stop)
    futures = [client.submit(run_job, j, key=j.key, pure=False, retries=RETRIES) for j in todo]
    consumed: set[str] = set()
    # the command line's main turns SIGTERM and SIGHUP into Ctrl-C already; a library call
    # gets the same here (signals_as_interrupt leaves a handler that it finds alone)
    with signals_as_interrupt():
        try:
            if hook is not None:
                hook(client, futures)
            _collect(futures, outcome, consumed, log)
        except KeyboardInterrupt:
            outcome.interrupted = True
            _stop_jobs(client, futures, outcome, consumed)


def _collect(
    futures: Sequence[Any],
    outcome: SweepOutcome,
    consumed: set[str],
    log: Callable[[str], None] | None,
) -> None:
    """Each job's result into ``outcome`` as it ends (its key into ``consumed``)."""
    from distributed import as_completed

    for fut in as_completed(futures):
        res = fut.result()
        consumed.add(fut.key)
        outcome.results.append(res)
        if log is not None:
            log(_job_line(res))


def _stop_jobs(
    client: Any, futures: Sequence[Any], outcome: SweepOutcome, consumed: set[str]
) -> None:
    """Ask every worker to stop its jobs (they checkpoint), wait for them (two minutes at
    most), and add the results not collected yet."""
    from distributed import wait

    with contextlib.suppress(Exception):
        client.run(request_stop)
        wait(futures, timeout=120)
    for fut in futures:
        if fut.key not in consumed and fut.status == "finished":
            outcome.results.append(fut.result())


def _job_line(res: Mapping[str, Any]) -> str:
    name = f"{res.get('algo')} s{res.get('seed')}"
    if res.get("status") == "failed":
        return f"{name}: failed: {res.get('error')}"
    if res.get("status") != "complete":
        return f"{name}: {res.get('status')}"
    fin = res.get("final") or {}
    resumed = f", resumed at {res['resumed_from']:,}" if res.get("resumed_from") else ""
    return (
        f"{name}: {res['env_steps']:,} env-steps in {res['wall_time']:.1f} s{resumed}; "
        f"final success {fin.get('success_rate')}, return {fin.get('mean_return')}"
    )

"""``pendubot tune``: an Optuna study of an RL agent's hyperparameters.

An interrupt (Ctrl-C, SIGTERM, SIGHUP) stops the running trial as it stops ``pendubot
train`` (its run directory holds the model so far, marked interrupted); Optuna records the
trial as failed, and the command exits 130 with one line.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from agents.algos import ALGO_NAMES
from agents.outputs import EXIT_INTERRUPTED, UsageError, check_output_file
from agents.rl.config import read_config
from agents.rl.train import TrainingInterrupted
from agents.rl.tune import export_best, tune
from pendubot_env import ENV_ID_V2, ENV_KWARGS

__all__ = ["add_arguments", "run"]


# ---------------------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pendubot tune``."""
    parser.add_argument("--algo", required=True, choices=ALGO_NAMES)
    parser.add_argument(
        "--trials", type=int, required=True, help="trials this worker runs (0: only --export)"
    )
    parser.add_argument(
        "--storage",
        default=None,
        help="Optuna storage: an RDB URL (sqlite:///F, postgresql://...) or "
        "journal:PATH (default sqlite:///OUT/study.db)",
    )
    parser.add_argument("--study", default=None, help="study name (default pendubot-ALGO-ENV)")
    parser.add_argument(
        "--timeout", type=float, default=None, help="stop starting trials after this many seconds"
    )
    parser.add_argument("--env", default=ENV_ID_V2, choices=sorted(ENV_KWARGS), dest="env_id")
    parser.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="env-steps per trial (default: a third of n_timesteps)",
    )
    parser.add_argument("--n-envs", type=int, default=None, dest="n_envs")
    parser.add_argument("--evals", type=int, default=5, help="evaluations per trial (5)")
    parser.add_argument("--eval-episodes", type=int, default=8, dest="eval_episodes")
    parser.add_argument(
        "--config", type=Path, default=None, help="fixed hyperparameter overrides (as train's)"
    )
    parser.add_argument("--pruner", default="median", choices=["median", "none"])
    parser.add_argument("--sampler-seed", type=int, default=None, dest="sampler_seed")
    parser.add_argument("--seed", type=int, default=0, help="training seed of every trial")
    parser.add_argument(
        "--out", type=Path, default=None, help="trial run directories (default runs/tune_ALGO)"
    )
    parser.add_argument(
        "--export",
        type=Path,
        default=None,
        help="write the best trial here as an RL Zoo YAML entry",
    )
    parser.add_argument("--quiet", action="store_true", help="no per-trial lines")


class _ReportedHere(logging.Filter):
    """Drops Optuna's log (a traceback, then the trial's value) of a trial stopped by an
    interrupt or a user error: the command says it in one line of its own."""

    def __init__(self) -> None:
        super().__init__()
        self._value_line = False

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        if isinstance(exc, KeyboardInterrupt | UsageError):
            self._value_line = True
            return False
        if self._value_line and "failed with value" in record.getMessage():
            self._value_line = False
            return False
        return True


@contextlib.contextmanager
def _one_line_trial_errors() -> Iterator[None]:
    log = logging.getLogger("optuna.study._optimize")
    quiet = _ReportedHere()
    log.addFilter(quiet)
    try:
        yield
    finally:
        log.removeFilter(quiet)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``pendubot tune``."""
    t0 = time.perf_counter()
    out = args.out or Path("runs") / f"tune_{args.algo}"
    try:
        if args.export is not None:
            check_output_file(args.export, what="--export")
        config = {} if args.config is None else read_config(args.config, args.env_id)
        with _one_line_trial_errors():
            study = tune(
                args.algo,
                trials=args.trials,
                out=out,
                storage=args.storage,
                study=args.study,
                timeout=args.timeout,
                env_id=args.env_id,
                timesteps=args.timesteps,
                n_envs=args.n_envs,
                evals=args.evals,
                eval_episodes=args.eval_episodes,
                config=config,
                pruner=args.pruner,
                sampler_seed=args.sampler_seed,
                seed=args.seed,
                quiet=args.quiet,
            )
    except (ValueError, TypeError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    except TrainingInterrupted as exc:
        r = exc.result
        print(
            f"pendubot tune: interrupted after {r.rl_env_steps} RL env-steps of the trial in "
            f"{r.run_dir} (saved there, marked interrupted; the study records it as failed)",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    states = [t.state.name.lower() for t in study.trials]
    counts = {s: states.count(s) for s in sorted(set(states))}
    print(
        f"study {study.study_name}: {len(states)} trials "
        f"({', '.join(f'{n} {s}' for s, n in counts.items())}) in {time.perf_counter() - t0:.0f} s"
    )
    if "complete" in counts:
        b = study.best_trial
        ev = b.user_attrs.get("best_eval", {})
        print(
            f"best: trial {b.number}, score {b.value:.4f} (success {ev.get('success_rate')}, "
            f"RMS {ev.get('rms_error_median')}), {b.params}"
        )
    if args.export is not None:
        path = export_best(study, args.export, algo=args.algo, env_id=args.env_id)
        print(f"wrote {path}")
    return 0

"""``pendubot sweep``: a grid of training runs (algorithms x seeds) on Dask, and its report.

::

    pendubot sweep --algos ppo,sac,td3 --seeds 0,1,2,3,4 [--timesteps N | --budget-minutes M]
                   [--config ALGO=FILE ...] [--workers K] [--scheduler tcp://HOST:PORT]
                   --out DIR [--quiet]
    pendubot sweep --report DIR [DIR ...] [--out REPORT_DIR] [--at-steps N] [--at-minutes M]

``--config ALGO=FILE`` (repeatable, one per algorithm) overrides ``ALGO``'s hyperparameters
as ``pendubot train --config FILE`` does (:func:`agents.rl.sweep.read_configs`): a variant,
such as ``agents/hyperparams/variants/ppo_dr.yml`` (domain randomisation), is a grid of its
own.

The grid's jobs run in :func:`agents.rl.sweep.run_sweep`; the report is
:func:`agents.rl.sweep_report.write_report`. ``docs/sweep.md`` has the protocol, the resume
and the runs on several machines. Exit codes: 0 every job complete, 1 some job failed (its
``result.json`` says why), 2 a bad option before any job, 130 interrupted (rerun the same
command to resume).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.outputs import EXIT_FAILED, EXIT_INTERRUPTED, UsageError
from pendubot_env import ENV_ID_V2, ENV_KWARGS

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pendubot sweep``."""
    parser.add_argument("--algos", help="comma-separated algorithms, e.g. ppo,sac,td3")
    parser.add_argument("--seeds", help="comma-separated seeds, e.g. 0,1,2,3,4")
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="RL env-steps of every job (default: each algorithm's n_timesteps)",
    )
    budget.add_argument(
        "--budget-minutes",
        type=float,
        default=None,
        dest="budget_minutes",
        help="wall-clock minutes of one core per job",
    )
    parser.add_argument("--env", default=ENV_ID_V2, choices=sorted(ENV_KWARGS), dest="env_id")
    parser.add_argument(
        "--config",
        action="append",
        default=[],
        metavar="ALGO=FILE",
        dest="configs",
        help="override ALGO's hyperparameters with FILE, as pendubot train --config does "
        "(JSON, a YAML mapping, or a Zoo YAML file keyed by env id); repeatable, one per "
        "algorithm of --algos",
    )
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=8,
        dest="eval_episodes",
        help="held-out starts per evaluation (default 8)",
    )
    parser.add_argument(
        "--suite",
        default="default",
        choices=("default", "quick", "none"),
        help="the benchmark suite each finished job's final and best models are scored on "
        "(default: the suite of pendubot compare)",
    )
    parser.add_argument(
        "--workers", type=int, default=2, help="local single-threaded worker processes (default 2)"
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="a running Dask scheduler, tcp://HOST:PORT (instead of local workers)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="the sweep directory; with --report, the report's directory (default: DIR/report, "
        "or PARENT/report for several directories in one parent)",
    )
    parser.add_argument("--quiet", action="store_true", help="no line per finished job")
    _add_report_arguments(parser)


def _add_report_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pendubot sweep --report``."""
    parser.add_argument(
        "--report",
        type=Path,
        nargs="+",
        default=None,
        metavar="DIR",
        help="write the report of these sweep directories (IQM, CIs, probability of "
        "improvement over the first one's ppo, learning curves) instead of running jobs",
    )
    parser.add_argument(
        "--at-steps",
        default=None,
        dest="at_steps",
        metavar="N",
        help="with --report: the equal env-steps budget (default: the smallest final "
        "env-steps of any run)",
    )
    parser.add_argument(
        "--at-minutes",
        default=None,
        dest="at_minutes",
        metavar="M",
        help="with --report: the equal wall-clock budget, minutes of training (default: the "
        "smallest training wall time of any run)",
    )


def _log(line: str) -> None:
    print(f"pendubot sweep: {line}", file=sys.stderr, flush=True)


def _report(args: argparse.Namespace) -> int:
    """``pendubot sweep --report DIR ...``."""
    if args.algos or args.seeds or args.configs:
        raise UsageError("--report DIR takes no grid options (--algos, --seeds, --config)")
    from agents.rl.sweep_report import write_report

    path = write_report(
        args.report,
        out=args.out,
        at_steps=args.at_steps,
        at_minutes=args.at_minutes,
        log=None if args.quiet else print,
    )
    print(f"report: {path / 'report.md'}, {path / 'scores.csv'}, {path / 'curves.png'}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Entry point of ``pendubot sweep``."""
    if args.report is not None:
        return _report(args)
    if args.at_steps is not None or args.at_minutes is not None:
        raise UsageError("--at-steps and --at-minutes go with --report")
    missing = [
        o
        for o, v in (("--algos", args.algos), ("--seeds", args.seeds), ("--out", args.out))
        if not v
    ]
    if missing:
        raise UsageError(f"needs {', '.join(missing)} (or --report DIR)")
    from agents.rl.sweep import SweepSpec, parse_list, read_configs, run_sweep

    algos = tuple(a.lower() for a in parse_list(args.algos, "--algos"))
    spec = SweepSpec(
        algos=algos,
        seeds=parse_list(args.seeds, "--seeds", int),
        out=args.out,
        timesteps=args.timesteps,
        budget_minutes=args.budget_minutes,
        env_id=args.env_id,
        config=read_configs(args.configs, algos, args.env_id),
        eval_episodes=args.eval_episodes,
        suite=args.suite,
    )
    # SIGINT stops the grid as SIGTERM does, also where it came ignored (a script's `pendubot
    # sweep ... &`): the command line's main turns it into Ctrl-C for every command
    outcome = run_sweep(
        spec, workers=args.workers, scheduler=args.scheduler, log=None if args.quiet else _log
    )
    trained = outcome.count("complete", skipped=False)
    before = outcome.count("complete", skipped=True)
    failed = outcome.count("failed")
    total = len(spec.algos) * len(spec.seeds)
    print(
        f"sweep {args.out}: {trained} job(s) trained, {before} complete before, "
        f"{failed} failed, of {total}; {outcome.wall_time:.1f} s"
    )
    if outcome.interrupted:
        print(
            f"pendubot sweep: interrupted; {outcome.stopped_summary(total)}: run the same "
            "command to resume",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return EXIT_FAILED if failed else 0

"""``pendubot robustness``: every policy under plant and signal-path perturbations."""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.cli.common import add_threads_argument, default_policies, use_torch_threads
from agents.evaluation.robustness import (
    DEFAULT_SWEEP,
    QUICK_SWEEP,
    load_sweep,
    run_sweep,
    write_outputs,
)
from agents.outputs import OutputDir, UsageError

__all__ = ["add_arguments", "run"]


# ====================================================================== CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pendubot robustness``."""
    parser.add_argument(
        "--policy",
        nargs="+",
        action="extend",
        metavar="NAME",
        help="policies to test (--policy a b or --policy a --policy b): a controller name, "
        "ALGO:PATH or shipped:NAME "
        "(default: every controller and every shipped agent)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("pendubot_robustness"),
        help="output directory (default ./pendubot_robustness)",
    )
    parser.add_argument(
        "--quick", action="store_true", help="the small QUICK_SWEEP (12 s, 2-3 levels per axis)"
    )
    parser.add_argument(
        "--sweep",
        type=Path,
        default=None,
        help="a sweep definition (JSON, e.g. a previous run's sweep.json) instead of the default",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a previous run in --out (the files of its manifest)",
    )
    add_threads_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run ``pendubot robustness``; print the score table and the output paths.

    The options, the sweep file, the policies and ``--out`` are checked before the sweep
    runs: a problem is one line and exit code 2.
    """
    from agents.policies.registry import check_distinct, make_policy

    policies = args.policy or default_policies("robustness")
    try:
        use_torch_threads(args.threads, policies)
        if args.quick and args.sweep is not None:
            raise ValueError("--quick and --sweep are exclusive")
        config = QUICK_SWEEP if args.quick else DEFAULT_SWEEP
        if args.sweep is not None:
            config = load_sweep(args.sweep)
        policies = check_distinct(policies)
        for name in policies:
            make_policy(name, dt=config.dt)
        out = OutputDir(args.out, command="robustness", overwrite=args.overwrite)
    except (ValueError, TypeError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    res = run_sweep(policies, config, progress=not args.no_progress)
    with out:
        paths = write_outputs(res, out)
    text = (args.out / "robustness.md").read_text()
    print(text.split("## Worst")[0].rstrip())
    print(
        f"\nwrote {len(paths)} files to {args.out}/; sweep {res.seconds['total']:.1f} s wall, "
        f"{res.cpu_seconds['total']:.1f} s CPU"
    )
    return 0

"""``pendubot compare``: every policy on the versioned benchmark suite.

Parses and checks the options, then :func:`agents.evaluation.compare.compare` writes the
tables, plots and region-of-attraction maps.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from agents.cli.common import add_threads_argument, default_policies, use_torch_threads
from agents.evaluation.compare import compare
from agents.evaluation.suite import default_suite, quick_suite
from agents.outputs import OutputDir, UsageError
from agents.policies.registry import check_distinct, make_policy

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``pendubot compare``."""
    parser.add_argument(
        "--policy",
        nargs="+",
        action="extend",
        default=None,
        metavar="NAME",
        help="policies (default: every controller and every shipped agent; without the sbx "
        "extra the SBX agents are skipped, with a note)",
    )
    parser.add_argument("--out", type=Path, default=Path("pendubot_compare"), help="output dir")
    parser.add_argument(
        "--grid", type=int, default=41, help="region-of-attraction grid per axis; 0 skips (41)"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="one condition per group and a 21x21 grid (smoke runs; not comparable)",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a previous run in --out (the files of its manifest)",
    )
    add_threads_argument(parser)


def run(args: argparse.Namespace) -> int:
    """``pendubot compare``."""
    t0 = time.perf_counter()
    policies = args.policy or default_policies("compare")
    suite = quick_suite() if args.quick else default_suite()
    grid = min(args.grid, 21) if args.quick else args.grid
    try:
        use_torch_threads(args.threads, policies)
        if grid < 0 or grid == 1:
            raise ValueError("--grid must be 0 or >= 2")
        if grid:
            from agents.evaluation.roa import check_grid

            check_grid(grid)
        policies = check_distinct(policies)
        OutputDir(args.out, command="compare", overwrite=args.overwrite)
        for name in policies:  # an unknown name or a bad model file: now, not after the work
            make_policy(name, dt=suite.dt)
    except (ValueError, TypeError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    compare(policies, suite=suite, out=args.out, grid=grid, overwrite=args.overwrite)
    print()
    print((args.out / "summary.md").read_text())
    print(
        f"wrote {args.out}/ (summary.md, summary.csv, results.csv, suite.json, tracking.png, "
        f"metrics.png, roa_*.png) in {time.perf_counter() - t0:.1f} s"
    )
    return 0

"""``pendubot roa``: region-of-attraction maps over initial ``(q1, q2)``."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from agents.cli.common import add_threads_argument, use_torch_threads
from agents.evaluation.roa import (
    check_grid,
    check_tau_max,
    region_of_attraction,
    run_maps,
    write_maps,
)
from agents.outputs import OutputDir, UsageError
from agents.policies.registry import (
    available_policies,
    check_distinct,
    make_policy,
    policy_labels,
)
from pendubot_env.validation import check_positive

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``pendubot roa``."""
    parser.add_argument(
        "--policy",
        nargs="+",
        action="extend",
        default=None,
        metavar="NAME",
        help="policies to map (default: every controller; see pendubot evaluate --help)",
    )
    parser.add_argument("--grid", type=int, default=41, help="points per axis (41)")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time, s (10)")
    parser.add_argument("--dt", type=float, default=0.01, help="control period, s (0.01)")
    parser.add_argument(
        "--tail", type=float, default=2.0, help="window of the final RMS error, s (2)"
    )
    parser.add_argument(
        "--threshold", type=float, default=0.05, help="converged if tail RMS < this, rad (0.05)"
    )
    parser.add_argument(
        "--w0",
        type=float,
        nargs=2,
        default=(0.0, 1.0),
        help="initial exosystem state (default 0 1: the paper's phase)",
    )
    parser.add_argument(
        "--tau-max",
        type=float,
        default=None,
        metavar="NM",
        help="torque limit, N m (default the env's 4); inf: no limit (controllers only)",
    )
    parser.add_argument("--out", type=Path, default=Path("pendubot_roa"), help="output dir")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a previous run in --out (the files of its manifest)",
    )
    add_threads_argument(parser)


def _map_options(args: argparse.Namespace, tau_max: float | None) -> dict[str, Any]:
    """The options every map of the command shares."""
    return {
        "duration": args.duration,
        "dt": args.dt,
        "w0": tuple(args.w0),
        "tail": args.tail,
        "threshold": args.threshold,
        "tau_max": tau_max,
    }


def _check(args: argparse.Namespace, names: list[str]) -> tuple[list[str], float | None, OutputDir]:
    """Every option, on a 2x2 grid of the first policy, before the real work."""
    try:
        use_torch_threads(args.threads, names)
        names = check_distinct(names)
        check_grid(args.grid)
        tau_max = check_tau_max(args.tau_max, names)
        out = OutputDir(args.out, command="roa", overwrite=args.overwrite)
        for name in names:
            make_policy(name, dt=check_positive(args.dt, "dt"))
        region_of_attraction(names[0], grid=2, **_map_options(args, tau_max))
    except (ValueError, TypeError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    return names, tau_max, out


def run(args: argparse.Namespace) -> int:
    """``pendubot roa``: maps, a table of converged fractions and run times."""
    from agents.evaluation.evaluate import format_table

    names, tau_max, out = _check(args, args.policy or available_policies(include_shipped=False))
    maps = run_maps(names, grid=args.grid, out=None, **_map_options(args, tau_max))
    labels = policy_labels(names)
    rows = [
        {
            "policy": label,
            "converged": m.fraction,
            "terminated": float(m.terminated.mean()),
            "seconds": m.seconds,
        }
        for m, label in zip(maps, labels, strict=True)
    ]
    table = format_table(rows, ["policy", "converged", "terminated", "seconds"])
    limit = (
        "no torque limit"
        if tau_max is not None and math.isinf(tau_max)
        else (f"tau_max = {maps[0].tau_max:g} N m")
    )
    print(
        f"\n{args.grid}x{args.grid} starts (q1, q2, 0, 0), w0 = {tuple(args.w0)}, "
        f"{args.duration:g} s at dt = {args.dt:g} s, {limit}\n"
    )
    print(table)
    with out:
        write_maps(maps, out)
        out.write_text("roa.md", table + "\n")
    print(f"\nwrote {args.out}/roa_*.png, roa_*.npz, roa.md")
    return 0

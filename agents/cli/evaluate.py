"""``pendubot evaluate``: per-episode and summary metrics of one policy on seeded episodes.

Parses and checks the options, calls :func:`agents.evaluation.evaluate.evaluate_episodes`
and prints (and optionally writes) the tables.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from agents import outputs
from agents.cli.common import add_threads_argument, use_torch_threads
from agents.evaluation.evaluate import (
    check_size,
    evaluate_episodes,
    format_table,
    summarize_results,
    write_json,
)
from agents.evaluation.metrics import (
    METRIC_NAMES,
    MetricsConfig,
    config_dict,
)
from agents.policies.registry import (
    SB3_ALGOS,
    available_policies,
    describe_policy,
    policy_label,
)
from pendubot_env.validation import check_int, check_positive

__all__ = ["add_arguments", "run"]

# -------------------------------------------------------------------------- CLI
_EPISODE_COLUMNS = (
    "condition",
    "rms_error",
    "max_error",
    "convergence_time",
    "control_effort",
    "peak_torque",
    "torque_tv_per_s",
    "terminated",
    "success",
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``pendubot evaluate``."""
    parser.add_argument(
        "--policy",
        default="expert",
        help=f"one of {available_policies(include_shipped=False)}, ALGO:PATH "
        f"({', '.join(SB3_ALGOS)}) or shipped:NAME (default: expert)",
    )
    parser.add_argument("--episodes", type=int, default=10, help="number of episodes (10)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first reset (0)")
    parser.add_argument("--dt", type=float, default=0.01, help="control period, s (0.01)")
    parser.add_argument("--json", type=Path, default=None, help="write the metrics here")
    add_threads_argument(parser)


def run(args: argparse.Namespace) -> int:
    """``pendubot evaluate``: per-episode and summary metrics of one policy."""
    from agents.policies.registry import make_policy

    t0 = time.perf_counter()
    try:
        use_torch_threads(args.threads, [args.policy])
        if args.json is not None:
            outputs.check_output_file(args.json, what="--json")
        check_int(args.episodes, "--episodes", minimum=1)
        dt = check_positive(args.dt, "--dt")
        window = MetricsConfig().window_start
        if dt > 30.0 - window:
            raise ValueError(
                f"--dt {dt:g} leaves no control period in the metrics' steady-state window "
                f"[{window:g}, 30] s (dt <= {30.0 - window:g} s)"
            )
        check_size(args.episodes, 30.0, dt)
        make_policy(args.policy, dt=dt)  # an unknown name or a bad model file: now, not later
        results = evaluate_episodes(args.policy, episodes=args.episodes, seed=args.seed, dt=dt)
    except (ValueError, TypeError, FileNotFoundError) as exc:
        raise outputs.UsageError(str(exc)) from None
    elapsed = time.perf_counter() - t0
    rows = [r.row() for r in results]
    summary = summarize_results(results)["all"]
    print(f"policy: {args.policy} -- {describe_policy(args.policy)}")
    print(f"{len(rows)} episodes of 30 s at dt = {args.dt} s, seeds {args.seed}.., {elapsed:.1f} s")
    print()
    print(format_table(rows, _EPISODE_COLUMNS))
    print()
    srow = {"policy": policy_label(args.policy), **summary}
    print(
        format_table(
            [srow],
            [
                "policy",
                "episodes",
                "success_rate",
                "rms_error_median",
                "rms_error_mean",
                "convergence_time_median",
                "control_effort_mean",
                "torque_tv_per_s_median",
            ],
        )
    )
    if args.json is not None:
        write_json(
            args.json,
            {
                "policy": args.policy,
                "dt": args.dt,
                "seed": args.seed,
                "metrics_config": config_dict(MetricsConfig()),
                "metric_units": METRIC_NAMES,
                "episodes": rows,
                "summary": summary,
            },
        )
        print(f"\nwrote {args.json}")
    return 0

"""``pendubot reproduce``: the paper's scenario with the expert, Fig. 2 and its metrics."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation.reproduce import check_dt, write_figure
from agents.outputs import OutputDir, UsageError, dumps_json
from controllers.gains import GAIN_NAMES
from controllers.manifold import MANIFOLD_NAMES

__all__ = ["add_arguments", "run"]


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pendubot reproduce``."""
    parser.add_argument(
        "--dt", type=_positive_float, default=0.001, help="control period, s (default 0.001)"
    )
    parser.add_argument(
        "--manifold",
        choices=MANIFOLD_NAMES,
        default="paper",
        help="zero-output manifold (default: paper)",
    )
    parser.add_argument(
        "--gains",
        choices=GAIN_NAMES,
        default="paper",
        help="sliding-surface gains: the paper's printed ones or computed for (-5,-5,-5)",
    )
    parser.add_argument(
        "--discretisation",
        choices=("explicit", "implicit"),
        default="explicit",
        help="super-twisting discretisation (default: explicit, as in the paper)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("pendubot_reproduce"),
        help="output directory (default ./pendubot_reproduce)",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a previous run in --out (the files of its manifest)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the scenario, write ``fig2.png``, ``metrics.json`` and ``trajectory.npz``.

    Prints the metrics; returns 0, or 1 if the episode terminated (left the admissible
    region) before 30 s.
    """
    import gymnasium as gym

    import pendubot_env  # noqa: F401  (registers PendubotTrack-v0, -v1 and -v2)
    from agents.evaluation.paper import PAPER_EXO_STATE, PAPER_STATE, rollout_env, tracking_metrics
    from agents.policies.classical import make_expert
    from pendubot_env.params import ExosystemParams

    try:
        check_dt(args.dt)
        out = OutputDir(args.out, command="reproduce", overwrite=args.overwrite)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    env = gym.make("PendubotTrack-v2", dt=args.dt, exo=ExosystemParams(alpha=0.3, amplitude=1.0))
    try:
        expert = make_expert(
            env, manifold=args.manifold, gains=args.gains, discretisation=args.discretisation
        )
        traj = rollout_env(env, expert, state=PAPER_STATE, exo_state=PAPER_EXO_STATE)
    finally:
        env.close()
    metrics: dict[str, Any] = tracking_metrics(
        traj["t"], traj["x"], traj["w"], traj["tau"], traj["sigma"]
    )
    metrics.update(
        {
            "gains": expert.gains.as_dict(),
            "gains_name": args.gains,
            "manifold": args.manifold,
            "dt": args.dt,
            "discretisation": args.discretisation,
            # steps x dt, not t[-1] + dt: the sum carries a rounding error (30.000000000000004)
            "duration": len(traj["tau"]) * args.dt,
            "termination_reason": traj["termination_reason"],
        }
    )
    title = (
        f"Super-twisting output regulator: manifold={args.manifold}, gains={args.gains}, "
        f"dt={args.dt:g} s, {args.discretisation}"
    )
    text = dumps_json(metrics)
    arrays: dict[str, Any] = {k: traj[k] for k in ("t", "x", "w", "tau", "sigma")}
    with out:
        write_figure(traj, out.register("fig2.png"), title)
        out.write_text("metrics.json", text + "\n")
        with out.file("trajectory.npz") as tmp:
            np.savez(tmp, **arrays)
    print(text)
    print(f"wrote {out.path / 'fig2.png'} and {out.path / 'metrics.json'}")
    return 0 if traj["termination_reason"] == "" else 1

"""``pendubot reproduce``: the paper's scenario (Section V, Fig. 2) through the expert policy.

Runs ``PendubotTrack-v2`` (v0's dynamics, observation and episode ends; the reward is not
used here) from ``x(0) = (1.3, 0.2, 0, 0)``, ``w(0) = (0, 1)`` (alpha 0.3,
amplitude 1 rad) for 30 s with the super-twisting expert, and writes into ``--out``:

* ``fig2.png`` — the four panels of the paper's Fig. 2: (a) output ``q2`` versus the reference
  ``w2`` (degrees), (b) ``q1`` (degrees), (c) the torque (N m), (d) the sliding variable
  ``sigma`` over the first 5 s;
* ``metrics.json`` — see :func:`agents.expert.tracking_metrics`, plus ``gains``,
  ``manifold``, ``dt``, ``discretisation`` and ``termination_reason``;
* ``trajectory.npz`` — the recorded arrays ``t``, ``x``, ``w``, ``tau``, ``sigma`` (float64);
* ``run_manifest.json`` — the files of the run and its status.

``--out`` must be empty unless ``--overwrite`` is given (:class:`agents.outputs.OutputDir`);
every file is written atomically. ``--dt`` must leave at least one control period in the
metrics' window [10, 30] s and at most :data:`MAX_STEPS` control periods.

Example::

    pendubot reproduce                       # dt 0.001, paper manifold and gains
    pendubot reproduce --manifold computed --gains computed --dt 0.01 --out runs/computed
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.outputs import OutputDir, UsageError, atomic_path, dumps_json
from controllers.gains import GAIN_NAMES
from controllers.manifold import MANIFOLD_NAMES

__all__ = ["MAX_STEPS", "add_arguments", "check_dt", "run", "write_figure"]

#: The scenario's length and the start of its metrics window, s.
DURATION, WINDOW_START = 30.0, 10.0
#: Most control periods of one reproduction (dt >= 1.5e-5 s); each is recorded.
MAX_STEPS = 2_000_000
#: Memory of one recorded control period (t, x, w, tau, sigma and the env's info), bytes.
BYTES_PER_STEP = 400


def check_dt(dt: float) -> float:
    """``dt`` if the scenario can run at it; ``ValueError`` with the limit otherwise."""
    if dt > DURATION - WINDOW_START:
        raise ValueError(
            f"--dt {dt:g} leaves no control period in the metrics' window "
            f"[{WINDOW_START:g}, {DURATION:g}] s (dt <= {DURATION - WINDOW_START:g} s)"
        )
    steps = round(DURATION / dt)
    if steps > MAX_STEPS:
        raise ValueError(
            f"--dt {dt:g} is {steps:.3g} control periods (about "
            f"{steps * BYTES_PER_STEP / 1e9:.3g} GB recorded); the limit is {MAX_STEPS:,} "
            f"(dt >= {DURATION / MAX_STEPS:.2g} s)"
        )
    return dt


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
        "--overwrite", action="store_true",
        help="replace a previous run in --out (the files of its manifest)",
    )  # fmt: skip


def write_figure(traj: dict[str, Any], path: Path, title: str) -> None:
    """The four panels of the paper's Fig. 2 (matplotlib, Agg backend)."""
    # the object-oriented API draws off-screen without switching the process's backend,
    # so notebooks keep plotting inline
    from matplotlib.figure import Figure

    t, x, w = traj["t"], traj["x"], traj["w"]
    fig = Figure(figsize=(11, 7.5))
    axes = fig.subplots(2, 2)
    ax = axes[0, 0]
    ax.plot(t, np.degrees(w[:, 1]), "r--", lw=1.5, label="reference $w_2$")
    ax.plot(t, np.degrees(x[:, 1]), "b", lw=1.0, label="output $q_2$")
    ax.set(xlabel="Time (sec)", ylabel="Position (deg)", title="(a) output vs reference")
    ax.legend(loc="lower left")
    ax = axes[0, 1]
    ax.plot(t, np.degrees(x[:, 0]), "b", lw=1.0)
    ax.set(xlabel="Time (sec)", ylabel="Position link 1 (deg)", title="(b) $q_1$")
    ax = axes[1, 0]
    ax.plot(t, traj["tau"], "b", lw=0.8)
    ax.set(xlabel="Time (sec)", ylabel="Torque (N.m)", title="(c) control torque")
    ax = axes[1, 1]
    m = t <= 5.0
    ax.plot(t[m], traj["sigma"][m], "b", lw=1.0)
    ax.set(xlabel="Time (sec)", ylabel=r"$\sigma$", title=r"(d) sliding variable $\sigma$")
    for a in axes.flat:
        a.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)


def run(args: argparse.Namespace) -> int:
    """Run the scenario, write ``fig2.png``, ``metrics.json`` and ``trajectory.npz``.

    Prints the metrics; returns 0, or 1 if the episode terminated (left the admissible
    region) before 30 s.
    """
    import gymnasium as gym

    import pendubot_env  # noqa: F401  (registers PendubotTrack-v0, -v1 and -v2)
    from agents.expert import (
        PAPER_EXO_STATE,
        PAPER_STATE,
        make_expert,
        rollout_env,
        tracking_metrics,
    )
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
            "duration": float(traj["t"][-1] + args.dt),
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

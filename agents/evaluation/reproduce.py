"""``pendubot reproduce``: the paper's scenario (Section V, Fig. 2) through the expert policy.

Runs ``PendubotTrack-v2`` (v0's dynamics, observation and episode ends; the reward is not
used here) from ``x(0) = (1.3, 0.2, 0, 0)``, ``w(0) = (0, 1)`` (alpha 0.3,
amplitude 1 rad) for 30 s with the super-twisting expert, and writes into ``--out``:

* ``fig2.png`` — the four panels of the paper's Fig. 2: (a) output ``q2`` versus the reference
  ``w2`` (degrees), (b) ``q1`` (degrees), (c) the torque (N m), (d) the sliding variable
  ``sigma`` over the first 5 s;
* ``metrics.json`` — see :func:`agents.evaluation.paper.tracking_metrics`, plus ``gains``,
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

from pathlib import Path
from typing import Any

import numpy as np

from agents.outputs import atomic_path

__all__ = ["MAX_STEPS", "check_dt", "write_figure"]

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

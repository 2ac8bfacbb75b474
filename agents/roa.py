"""Region-of-attraction maps: where in the (q1, q2) plane each controller goes on to track.

A grid of initial angles, velocities zero, one reference phase for all (default the paper's,
``w0 = (0, 1)``: the reference starts at its 1 rad peak), simulated for ``duration`` seconds
in one batch (:func:`agents.batch_rollout.batched_closed_loop`). A start *converges* when the
episode is not terminated (``|q2| < pi/2`` and ``|q1 - pi/2| < pi/2`` throughout) and the RMS
tracking error over the last ``tail`` seconds is below ``threshold``.

The paper (Section I and V) claims that its design enlarges the region of attraction with
respect to classical output regulation; :func:`region_of_attraction` for ``"expert"`` against
``"linear-regulator"`` and ``"nonlinear-regulator"`` is how to check it.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.batch_rollout import batched_closed_loop
from agents.outputs import OutputDir, UsageError, atomic_path
from agents.policies import (
    available_policies,
    check_distinct,
    file_stem,
    make_policy,
    policy_label,
    policy_labels,
)
from pendubot_env.params import ExosystemParams, PendubotParams
from pendubot_env.validation import check_int, check_positive

__all__ = [
    "BYTES_PER_START",
    "DEFAULT_Q1_RANGE",
    "DEFAULT_Q2_RANGE",
    "MAX_GRID",
    "RoaMap",
    "plot_maps",
    "region_of_attraction",
    "run_maps",
    "write_maps",
]

#: Default grid: the whole admissible box of ``PendubotTrack-v0`` less a 0.1 rad margin.
DEFAULT_Q1_RANGE = (0.1, math.pi - 0.1)
DEFAULT_Q2_RANGE = (-math.pi / 2 + 0.1, math.pi / 2 - 0.1)
#: Largest grid (points per axis): 250,000 starts, a few minutes per policy.
MAX_GRID = 500
#: Memory of one start in the batched simulation (state, reference, policy state, tail
#: error, flags and the batch's work arrays), bytes, for the limit's message.
BYTES_PER_START = 1000


@dataclass(frozen=True)
class RoaMap:
    """Result of :func:`region_of_attraction` for one policy.

    Attributes
    ----------
    policy : str
    q1, q2 : ndarray, shape (G1,), (G2,)
        Grid axes, rad.
    w0 : tuple of 2 floats
        Initial exosystem state of every start.
    converged, terminated : ndarray of bool, shape (G2, G1)
        Row ``j``, column ``i`` is the start ``(q1[i], q2[j])``.
    rms_tail : ndarray, shape (G2, G1)
        RMS error over the last ``tail`` s (``nan`` where terminated), rad.
    duration, dt, tail, threshold : float
    seconds : float
        Wall time of the simulation.
    """

    policy: str
    q1: NDArray[np.float64]
    q2: NDArray[np.float64]
    w0: tuple[float, float]
    converged: NDArray[np.bool_]
    terminated: NDArray[np.bool_]
    rms_tail: NDArray[np.float64]
    duration: float
    dt: float
    tail: float
    threshold: float
    seconds: float

    @property
    def fraction(self) -> float:
        """Share of the grid that converges."""
        return float(self.converged.mean())

    def save(self, path: str | Path) -> None:
        """Write the map to an ``.npz`` file (atomically; ``.npz`` is appended if missing)."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        with atomic_path(path) as tmp:
            self._savez(tmp)

    def _savez(self, path: Path) -> None:
        np.savez_compressed(
            path, policy=self.policy, q1=self.q1, q2=self.q2, w0=np.array(self.w0),
            converged=self.converged, terminated=self.terminated, rms_tail=self.rms_tail,
            duration=self.duration, dt=self.dt, tail=self.tail, threshold=self.threshold,
        )  # fmt: skip


def check_grid(grid: int) -> int:
    """``grid`` as an int in ``[2, MAX_GRID]``; ``ValueError`` (with the size) otherwise."""
    grid = check_int(grid, "grid", minimum=2)
    if grid > MAX_GRID:
        n = grid * grid
        raise ValueError(
            f"grid = {grid} is {n:.3g} starts (about {n * BYTES_PER_START / 1e9:.3g} GB); the "
            f"limit is grid <= {MAX_GRID} ({MAX_GRID**2:,} starts)"
        )
    return grid


def region_of_attraction(
    policy: str,
    *,
    grid: int = 41,
    q1_range: tuple[float, float] = DEFAULT_Q1_RANGE,
    q2_range: tuple[float, float] = DEFAULT_Q2_RANGE,
    w0: tuple[float, float] = (0.0, 1.0),
    alpha: float = 0.3,
    duration: float = 10.0,
    dt: float = 0.01,
    tail: float = 2.0,
    threshold: float = 0.05,
    plant: PendubotParams | None = None,
) -> RoaMap:
    """Map the starts ``(q1, q2, 0, 0)`` from which ``policy`` converges to tracking.

    Parameters
    ----------
    policy : str
        A name accepted by :func:`agents.policies.make_policy`.
    grid : int
        Points per axis (>= 2); ``grid**2`` starts.
    q1_range, q2_range : (float, float)
        Closed grid intervals, rad; inside the env's admissible region.
    w0 : (float, float)
        Initial exosystem state (default ``(0, 1)``: the paper's phase, reference at its peak).
    alpha : float
        Exosystem frequency, rad/s.
    duration, dt : float
        Simulated time and control period, s.
    tail : float
        Window of the final RMS error, s (< duration).
    threshold : float
        Converged if the tail RMS error is below this, rad.
    plant : PendubotParams, optional
        The plant (default: the paper's); the controller keeps the nominal model.
    """
    grid = check_grid(grid)
    duration = check_positive(duration, "duration")
    tail = check_positive(tail, "tail")
    threshold = check_positive(threshold, "threshold")
    if tail >= duration:
        raise ValueError(f"tail must be shorter than duration ({duration}), got {tail}")
    for name, (lo, hi), bound in (
        ("q1_range", q1_range, (0.0, math.pi)),
        ("q2_range", q2_range, (-math.pi / 2, math.pi / 2)),
    ):
        if not (bound[0] < lo < hi < bound[1]):
            raise ValueError(
                f"{name} must satisfy {bound[0]:.4f} < lo < hi < {bound[1]:.4f}, got {(lo, hi)}"
            )
    plant = PendubotParams() if plant is None else plant
    q1 = np.linspace(q1_range[0], q1_range[1], grid)
    q2 = np.linspace(q2_range[0], q2_range[1], grid)
    Q1, Q2 = np.meshgrid(q1, q2)  # (G2, G1)
    n = Q1.size
    x0 = np.zeros((n, 4))
    x0[:, 0], x0[:, 1] = Q1.ravel(), Q2.ravel()
    w = np.broadcast_to(np.asarray(w0, dtype=np.float64), (n, 2))
    amp = float(np.hypot(*w[0]))
    pol = make_policy(policy, alpha=alpha, dt=dt, tau_max=plant.tau_max)
    t0 = time.perf_counter()
    out = batched_closed_loop(
        pol, x0, w, duration=duration, dt=dt, params=plant,
        exo=ExosystemParams(alpha=alpha, amplitude=amp if amp > 0 else 1.0),
        tau_max=plant.tau_max, record=False, tail=tail,
    )  # fmt: skip
    seconds = time.perf_counter() - t0
    rms = out.rms_error_tail.reshape(Q1.shape)
    term = out.terminated.reshape(Q1.shape)
    conv = ~term & (np.nan_to_num(rms, nan=np.inf) < threshold)
    return RoaMap(
        policy, q1, q2, (float(w0[0]), float(w0[1])), conv, term, rms,
        float(duration), float(dt), float(tail), float(threshold), seconds,
    )  # fmt: skip


def plot_maps(
    maps: Sequence[RoaMap], path: str | Path, *, mark: tuple[float, float] | None,
    labels: Sequence[str] | None = None,
) -> None:  # fmt: skip
    """One panel per map: log10 tail RMS error, terminated starts grey, the converged set's
    boundary drawn, ``mark`` (e.g. the paper's initial angles) as a star.

    ``labels`` titles the panels (default :func:`agents.policies.policy_label`); the PNG is
    written atomically."""
    # the object-oriented API draws off-screen without switching the process's backend,
    # so notebooks keep plotting inline
    from matplotlib.figure import Figure

    k = len(maps)
    cols = min(k, 4)
    rows = math.ceil(k / cols)
    fig = Figure(figsize=(3.8 * cols + 1.0, 3.4 * rows + 0.4), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    im: Any = None
    names = list(labels) if labels is not None else [policy_label(m.policy) for m in maps]
    for ax, m, label in zip(axes.ravel(), maps, names, strict=False):
        val = np.log10(np.clip(m.rms_tail, 1e-6, None))
        val = np.where(m.terminated, np.nan, val)
        extent = (m.q1[0], m.q1[-1], m.q2[0], m.q2[-1])
        ax.set_facecolor("0.75")
        im = ax.imshow(
            val, origin="lower", extent=extent, aspect="auto", vmin=-5, vmax=0, cmap="viridis"
        )
        if m.converged.any() and not m.converged.all():
            ax.contour(m.q1, m.q2, m.converged.astype(float), levels=[0.5], colors="w")
        if mark is not None:
            ax.plot(*mark, marker="*", color="r", ms=10)
        ax.set_title(f"{label}: {100 * m.fraction:.0f}% converge", fontsize=9)
        ax.set_xlabel("q1(0) (rad)")
        ax.set_ylabel("q2(0) (rad)")
    for ax in axes.ravel()[k:]:
        ax.axis("off")
    if im is not None:
        fig.colorbar(im, ax=axes.ravel().tolist(), label="log10 tail RMS error (rad)")
    m0 = maps[0]
    fig.suptitle(
        f"Region of attraction: w0 = {m0.w0}, {m0.duration:g} s, converged = tail "
        f"({m0.tail:g} s) RMS < {m0.threshold:g} rad; grey = terminated",
        fontsize=9,
    )
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)


def run_maps(
    policies: Sequence[str], *, grid: int, out: Path | None, duration: float, dt: float,
    w0: tuple[float, float], tail: float = 2.0, threshold: float = 0.05, progress: bool = True,
    overwrite: bool = False,
) -> list[RoaMap]:  # fmt: skip
    """Compute (with a progress bar) and optionally save the maps of several policies.

    ``out`` is checked before anything is computed (:class:`agents.outputs.OutputDir`: it
    must be empty unless ``overwrite``); the maps are written by :func:`write_maps`.
    Duplicate policies are a ``ValueError`` (:func:`agents.policies.check_distinct`).
    """
    from tqdm import tqdm

    policies = check_distinct(policies)
    check_grid(grid)
    target = None if out is None else OutputDir(out, command="roa", overwrite=overwrite)
    maps = []
    for name in tqdm(policies, desc="region of attraction", unit="policy", disable=not progress):
        maps.append(
            region_of_attraction(
                name, grid=grid, duration=duration, dt=dt, w0=w0, tail=tail, threshold=threshold
            )
        )
    if target is not None:
        with target:
            write_maps(maps, target)
    return maps


def write_maps(maps: Sequence[RoaMap], out: OutputDir) -> list[str]:
    """Write ``roa_<label>.npz`` and ``.png`` per map and ``roa_all.png`` into ``out`` (an
    entered :class:`agents.outputs.OutputDir`); return the file names.

    The labels are :func:`agents.policies.policy_labels` (unique), so no map overwrites
    another.
    """
    labels = policy_labels([m.policy for m in maps])
    names = []
    for m, label in zip(maps, labels, strict=True):
        stem = f"roa_{file_stem(label)}"
        m.save(out.register(f"{stem}.npz"))
        plot_maps([m], out.register(f"{stem}.png"), mark=(1.3, 0.2), labels=[label])
        names += [f"{stem}.npz", f"{stem}.png"]
    plot_maps(maps, out.register("roa_all.png"), mark=(1.3, 0.2), labels=labels)
    return [*names, "roa_all.png"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``pendubot roa``."""
    parser.add_argument(
        "--policy", nargs="+", action="extend", default=None, metavar="NAME",
        help="policies to map (default: every controller; see pendubot evaluate --help)",
    )  # fmt: skip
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
        "--w0", type=float, nargs=2, default=(0.0, 1.0),
        help="initial exosystem state (default 0 1: the paper's phase)",
    )  # fmt: skip
    parser.add_argument("--out", type=Path, default=Path("pendubot_roa"), help="output dir")
    parser.add_argument(
        "--overwrite", action="store_true",
        help="replace a previous run in --out (the files of its manifest)",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """``pendubot roa``: maps, a table of converged fractions and run times."""
    from agents.evaluate import format_table

    names = args.policy or available_policies(include_shipped=False)
    try:
        names = check_distinct(names)
        check_grid(args.grid)
        out = OutputDir(args.out, command="roa", overwrite=args.overwrite)
        # every option is checked on a 2x2 grid of the first policy before the real work
        for name in names:
            make_policy(name, dt=check_positive(args.dt, "dt"))
        region_of_attraction(
            names[0], grid=2, duration=args.duration, dt=args.dt, w0=tuple(args.w0),
            tail=args.tail, threshold=args.threshold,
        )  # fmt: skip
    except (ValueError, TypeError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    maps = run_maps(
        names, grid=args.grid, out=None, duration=args.duration, dt=args.dt,
        w0=tuple(args.w0), tail=args.tail, threshold=args.threshold,
    )  # fmt: skip
    labels = policy_labels(names)
    rows = [
        {"policy": label, "converged": m.fraction,
         "terminated": float(m.terminated.mean()), "seconds": m.seconds}
        for m, label in zip(maps, labels, strict=True)
    ]  # fmt: skip
    table = format_table(rows, ["policy", "converged", "terminated", "seconds"])
    print(f"\n{args.grid}x{args.grid} starts (q1, q2, 0, 0), w0 = {tuple(args.w0)}, "
          f"{args.duration:g} s at dt = {args.dt:g} s\n")  # fmt: skip
    print(table)
    with out:
        write_maps(maps, out)
        out.write_text("roa.md", table + "\n")
    print(f"\nwrote {args.out}/roa_*.png, roa_*.npz, roa.md")
    return 0

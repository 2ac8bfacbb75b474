"""Region-of-attraction maps: from which initial states each controller goes on to track.

A grid of starts, one reference phase for all (default the paper's, ``w0 = (0, 1)``: the
reference starts at its 1 rad peak), simulated for ``duration`` seconds in one batch
(:func:`agents.evaluation.batch_rollout.run_closed_loop`; the starts that fall leave the
batch as they fall, ``compact=True``). Two planes: initial angles ``(q1, q2)``
with zero velocities (``plane="angles"``, the default), or initial velocities ``(dq1, dq2)`` at
fixed angles (``plane="velocities"``, default the paper's ``(1.3, 0.2)``). A start
*converges* when the episode is not terminated (``|q2| < pi/2`` and ``|q1 - pi/2| < pi/2``
throughout) and the RMS tracking error over the last ``tail`` seconds is below
``threshold``. :func:`simulate_starts` does the same for any set of starts (e.g. a uniform
random sample, whose converged fraction has a binomial confidence interval,
:func:`wilson_interval`).

The torque limit is the plant's (4 N m by default) or ``tau_max``; ``tau_max = inf`` lifts
it for the controllers, whose torque laws are in N m. The env's action is ``tau / tau_max``,
so an unlimited torque is simulated with the limit :data:`UNLIMITED_TORQUE` (``2**40`` N m):
dividing and multiplying by a power of two is exact, so the torques are the unsaturated
law's to the last bit, and a run whose torque reached that (none of the study's did) would
have left the physics long before (its state turns non-finite and the episode terminates).
SB3 agents act in units of ``tau_max`` and cannot take ``inf``.

The paper (Section I and V) claims that its design enlarges the region of attraction with
respect to classical output regulation; :func:`region_of_attraction` for ``"expert"`` against
``"linear-regulator"`` and ``"nonlinear-regulator"`` is how to check it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.evaluation.batch_rollout import (
    BlockSplitPolicy,
    Progress,
    Segment,
    run_closed_loop,
    start_batch,
)
from agents.outputs import OutputDir, atomic_path
from agents.policies.base import Policy
from agents.policies.registry import (
    POLICY_NAMES,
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
    "DEFAULT_DQ_RANGE",
    "DEFAULT_Q1_RANGE",
    "DEFAULT_Q2_RANGE",
    "MAX_GRID",
    "PAPER_ANGLES",
    "PLANES",
    "UNLIMITED_TORQUE",
    "RoaMap",
    "StartOutcome",
    "check_tau_max",
    "plot_maps",
    "region_of_attraction",
    "run_maps",
    "simulate_starts",
    "wilson_interval",
    "write_maps",
]

#: Default grid: the whole admissible box of ``PendubotTrack-v0`` less a 0.1 rad margin.
DEFAULT_Q1_RANGE = (0.1, math.pi - 0.1)


DEFAULT_Q2_RANGE = (-math.pi / 2 + 0.1, math.pi / 2 - 0.1)


#: Default axes of the velocity plane, rad/s.
DEFAULT_DQ_RANGE = (-4.0, 4.0)


#: The paper's initial angles ``(q1, q2)``, the velocity plane's default.
PAPER_ANGLES = (1.3, 0.2)


#: The planes of :func:`region_of_attraction`.
PLANES = ("angles", "velocities")


#: The plant's torque limit that stands for ``tau_max = inf``, N m (a power of two, so that
#: ``tau / tau_max * tau_max`` is exact).
UNLIMITED_TORQUE = 2.0**40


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
        Grid axes: ``q1(0)``, ``q2(0)`` (rad) for ``plane="angles"``; ``dq1(0)``, ``dq2(0)``
        (rad/s) for ``plane="velocities"``.
    w0 : tuple of 2 floats
        Initial exosystem state of every start.
    converged, terminated : ndarray of bool, shape (G2, G1)
        Row ``j``, column ``i`` is the start ``(q1[i], q2[j])``.
    rms_tail : ndarray, shape (G2, G1)
        RMS error over the last ``tail`` s (``nan`` where terminated), rad.
    duration, dt, tail, threshold : float
    seconds : float
        Wall time of the simulation.
    plane : {"angles", "velocities"}
    fixed : tuple of 2 floats
        The coordinates held fixed: the velocities ``(0, 0)`` of the angle plane, or the
        angles of the velocity plane.
    tau_max : float
        The torque limit, N m (``inf``: unlimited).
    peak_torque : ndarray, shape (G2, G1)
        Largest ``|tau|`` the policy commanded while the start ran, N m.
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
    plane: str = "angles"
    fixed: tuple[float, float] = (0.0, 0.0)
    tau_max: float = 4.0
    peak_torque: NDArray[np.float64] | None = None

    @property
    def fraction(self) -> float:
        """Share of the grid that converges."""
        return float(self.converged.mean())

    def interval(self, z: float = 1.96) -> tuple[float, float]:
        """Wilson interval of :attr:`fraction` (see :func:`wilson_interval`; a grid is not a
        random sample, so read it as the resolution of the grid, not as a sampling error)."""
        return wilson_interval(int(self.converged.sum()), self.converged.size, z)

    def save(self, path: str | Path) -> None:
        """Write the map to an ``.npz`` file (atomically; ``.npz`` is appended if missing)."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        with atomic_path(path) as tmp:
            self._savez(tmp)

    def _savez(self, path: Path) -> None:
        np.savez_compressed(
            path,
            policy=self.policy,
            q1=self.q1,
            q2=self.q2,
            w0=np.array(self.w0),
            converged=self.converged,
            terminated=self.terminated,
            rms_tail=self.rms_tail,
            duration=self.duration,
            dt=self.dt,
            tail=self.tail,
            threshold=self.threshold,
            plane=self.plane,
            fixed=np.array(self.fixed),
            tau_max=self.tau_max,
            peak_torque=np.full(self.converged.shape, np.nan)
            if self.peak_torque is None
            else self.peak_torque,
        )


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


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``successes / n`` (default 95 %).

    Parameters
    ----------
    successes, n : int
        ``0 <= successes <= n``, ``n >= 1``.
    z : float
        Standard-normal quantile of the two-sided level (1.96: 95 %).

    Returns
    -------
    (float, float)
        Lower and upper bounds, inside ``[0, 1]``.
    """
    n = check_int(n, "n")
    successes = check_int(successes, "successes", minimum=0)
    if successes > n:
        raise ValueError(f"successes must be <= n = {n}, got {successes}")
    z = check_positive(z, "z")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def check_tau_max(tau_max: object, policies: Sequence[str] = ()) -> float | None:
    """``tau_max`` as a float ``> 0`` (``inf`` allowed), or ``None`` (the plant's limit).

    ``inf`` is refused for a policy that is not one of the controllers
    (:data:`agents.policies.registry.POLICY_NAMES`): an SB3 agent's action is a fraction of
    ``tau_max``, so its torque would be infinite. ``ValueError``/``TypeError`` otherwise.
    """
    if tau_max is None:
        return None
    if isinstance(tau_max, bool) or not isinstance(tau_max, (int, float, np.floating)):
        raise TypeError(f"tau_max must be a number, got {type(tau_max).__name__}")
    v = float(tau_max)
    if math.isnan(v) or v <= 0.0:
        raise ValueError(f"tau_max must be > 0 (or inf: no limit), got {tau_max}")
    if math.isinf(v):
        agents = [p for p in policies if p not in POLICY_NAMES]
        if agents:
            raise ValueError(
                f"tau_max = inf needs a torque law in N m; {agents[0]!r} acts in units of "
                "tau_max (give a finite --tau-max)"
            )
    return v


@dataclass(frozen=True)
class StartOutcome:
    """Result of :func:`simulate_starts` for N starts.

    Attributes
    ----------
    converged, terminated : ndarray of bool, shape (N,)
    rms_tail : ndarray, shape (N,)
        RMS error over the last ``tail`` s (``nan`` where terminated), rad.
    peak_torque : ndarray, shape (N,)
        Largest commanded ``|tau|`` (after the plant's limit) while the row ran, N m.
    seconds : float
        Wall time of the simulation.
    """

    converged: NDArray[np.bool_]
    terminated: NDArray[np.bool_]
    rms_tail: NDArray[np.float64]
    peak_torque: NDArray[np.float64]
    seconds: float

    @property
    def fraction(self) -> float:
        """Share of the starts that converge."""
        return float(self.converged.mean())

    def interval(self, z: float = 1.96) -> tuple[float, float]:
        """Wilson interval of :attr:`fraction` (:func:`wilson_interval`)."""
        return wilson_interval(int(self.converged.sum()), self.converged.size, z)


def simulate_starts(
    policy: str | Policy,
    x0: Any,
    w0: Any,
    *,
    alpha: float = 0.3,
    duration: float = 10.0,
    dt: float = 0.01,
    tail: float = 2.0,
    threshold: float = 0.05,
    plant: PendubotParams | None = None,
    tau_max: float | None = None,
) -> StartOutcome:
    """Run the starts ``x0`` (N, 4), ``w0`` (2,) or (N, 2) under ``policy``; which converge.

    Parameters
    ----------
    policy : str or Policy
        A name accepted by :func:`agents.policies.registry.make_policy` (built for ``dt`` and the
        torque limit), or a policy object with ``predict``, already built for them (e.g. an
        expert with other super-twisting gains).
    x0, w0 : array_like
        Initial plant and exosystem states; every ``w0`` must have the norm of the first
        (the exosystem's amplitude).
    alpha, duration, dt, tail, threshold, plant
        As for :func:`region_of_attraction`.
    tau_max : float, optional
        Torque limit, N m (default the plant's); ``inf`` for none (:func:`check_tau_max`).
    """
    return _simulate(
        [policy],
        x0,
        w0,
        alpha=alpha,
        duration=duration,
        dt=dt,
        tail=tail,
        threshold=threshold,
        plant=plant,
        tau_max=tau_max,
    )[0]


def _simulate(
    policies: Sequence[str | Policy],
    x0: Any,
    w0: Any,
    *,
    alpha: float,
    duration: float,
    dt: float,
    tail: float,
    threshold: float,
    plant: PendubotParams | None,
    tau_max: float | None,
    progress: Any = None,
) -> list[StartOutcome]:
    """:func:`simulate_starts` of each of ``policies`` on the same starts, all in one closed
    loop (a block of the starts per policy, :class:`BlockSplitPolicy`, whose rows are
    dropped as they fall); each outcome's ``seconds`` is the loop's wall time over the
    number of policies. ``progress``: for :func:`run_closed_loop`."""
    duration = check_positive(duration, "duration")
    tail = check_positive(tail, "tail")
    threshold = check_positive(threshold, "threshold")
    if tail >= duration:
        raise ValueError(f"tail must be shorter than duration ({duration}), got {tail}")
    plant = PendubotParams() if plant is None else plant
    limit = check_tau_max(tau_max, [p for p in policies if isinstance(p, str)])
    if limit is not None:
        plant = plant.replace(tau_max=UNLIMITED_TORQUE if math.isinf(limit) else limit)
    x0 = np.asarray(x0, dtype=np.float64)
    n = x0.shape[0] if x0.ndim == 2 else 0
    w = np.array(np.broadcast_to(np.asarray(w0, dtype=np.float64), (n, 2)))
    amp = float(np.hypot(*w[0])) if n else 1.0
    if n and not np.allclose(np.hypot(w[:, 0], w[:, 1]), amp, rtol=1e-12, atol=0.0):
        raise ValueError("every w0 must have the same norm (the exosystem's amplitude)")
    pols = [
        make_policy(p, alpha=alpha, dt=dt, tau_max=plant.tau_max) if isinstance(p, str) else p
        for p in policies
    ]
    k = len(pols)
    b = start_batch(
        np.tile(x0, (k, 1)) if k > 1 and n else x0,
        np.tile(w, (k, 1)) if k > 1 else w,
        duration=duration,
        dt=dt,
        params=plant,
        exo=ExosystemParams(alpha=alpha, amplitude=amp if amp > 0 else 1.0),
    )
    steps = b.config.max_episode_steps
    k_tail = max(1, min(steps, round(tail / b.config.dt)))
    policy = pols[0] if k == 1 else BlockSplitPolicy(pols, [n] * k)
    t0 = time.perf_counter()
    res = run_closed_loop(
        policy,
        [Segment(b)],
        steps,
        record=False,
        window_from=steps - k_tail + 1,
        progress=progress,
        compact=True,
    )
    seconds = (time.perf_counter() - t0) / k
    out = []
    for j in range(k):
        rows = slice(j * n, (j + 1) * n)
        terminated = res.terminated[rows]
        rms = np.where(terminated, np.nan, res.window_rms[rows])
        conv = ~terminated & (np.nan_to_num(rms, nan=np.inf) < threshold)
        out.append(StartOutcome(conv, terminated, rms, res.peak_torque[rows], seconds))
    return out


def region_of_attraction(
    policy: str | Policy,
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
    tau_max: float | None = None,
    plane: str = "angles",
    angles: tuple[float, float] = PAPER_ANGLES,
    dq1_range: tuple[float, float] = DEFAULT_DQ_RANGE,
    dq2_range: tuple[float, float] = DEFAULT_DQ_RANGE,
    name: str | None = None,
) -> RoaMap:
    """Map the starts from which ``policy`` converges to tracking.

    Parameters
    ----------
    policy : str or Policy
        A name accepted by :func:`agents.policies.registry.make_policy`, or a policy object built
        for ``dt`` and the torque limit (then ``name`` labels it).
    grid : int
        Points per axis (>= 2); ``grid**2`` starts.
    q1_range, q2_range : (float, float)
        Closed grid intervals of ``plane="angles"``, rad; inside the env's admissible region.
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
    tau_max : float, optional
        Torque limit, N m (default the plant's); ``inf``: none (:func:`check_tau_max`).
    plane : {"angles", "velocities"}
        Starts ``(q1, q2, 0, 0)`` over ``q1_range x q2_range``, or ``(angles, dq1, dq2)``
        over ``dq1_range x dq2_range`` (rad/s).
    angles : (float, float)
        The fixed ``(q1, q2)`` of the velocity plane (default the paper's ``(1.3, 0.2)``).
    name : str, optional
        The map's policy label (default ``policy`` when it is a name).
    """
    if name is None:
        if not isinstance(policy, str):
            raise TypeError("a policy object needs a name= for its map")
        name = policy
    return _maps(
        [policy],
        [name],
        grid=grid,
        q1_range=q1_range,
        q2_range=q2_range,
        w0=w0,
        alpha=alpha,
        duration=duration,
        dt=dt,
        tail=tail,
        threshold=threshold,
        plant=plant,
        tau_max=tau_max,
        plane=plane,
        angles=angles,
        dq1_range=dq1_range,
        dq2_range=dq2_range,
    )[0]


def _maps(
    policies: Sequence[str | Policy],
    names: Sequence[str],
    *,
    grid: int,
    q1_range: tuple[float, float] = DEFAULT_Q1_RANGE,
    q2_range: tuple[float, float] = DEFAULT_Q2_RANGE,
    w0: tuple[float, float],
    alpha: float = 0.3,
    duration: float,
    dt: float,
    tail: float,
    threshold: float,
    plant: PendubotParams | None = None,
    tau_max: float | None,
    plane: str = "angles",
    angles: tuple[float, float] = PAPER_ANGLES,
    dq1_range: tuple[float, float] = DEFAULT_DQ_RANGE,
    dq2_range: tuple[float, float] = DEFAULT_DQ_RANGE,
    progress: Any = None,
) -> list[RoaMap]:
    """:func:`region_of_attraction` of each of ``policies`` (labelled ``names``), all in one
    closed loop (:func:`_simulate`)."""
    grid = check_grid(grid)
    _check_plane(plane, q1_range, q2_range, dq1_range, dq2_range, angles)
    ranges = (q1_range, q2_range) if plane == "angles" else (dq1_range, dq2_range)
    a1, a2, x0, fixed = _plane_starts(plane, ranges, angles, grid)
    shape = (a2.size, a1.size)  # (G2, G1)
    outs = _simulate(
        policies,
        x0,
        np.asarray(w0, dtype=np.float64),
        alpha=alpha,
        duration=duration,
        dt=dt,
        tail=tail,
        threshold=threshold,
        plant=plant,
        tau_max=tau_max,
        progress=progress,
    )
    limit = (PendubotParams() if plant is None else plant).tau_max if tau_max is None else tau_max
    settings = (float(duration), float(dt), float(tail), float(threshold))
    return [
        RoaMap(
            name,
            a1,
            a2,
            (float(w0[0]), float(w0[1])),
            out.converged.reshape(shape),
            out.terminated.reshape(shape),
            out.rms_tail.reshape(shape),
            *settings,
            out.seconds,
            plane,
            fixed,
            float(limit),
            out.peak_torque.reshape(shape),
        )
        for name, out in zip(names, outs, strict=True)
    ]


def _check_plane(
    plane: str,
    q1_range: tuple[float, float],
    q2_range: tuple[float, float],
    dq1_range: tuple[float, float],
    dq2_range: tuple[float, float],
    angles: tuple[float, float],
) -> None:
    """The plane and its ranges (and, for the velocity plane, its angles) inside the env's
    admissible region."""
    if plane not in PLANES:
        raise ValueError(f"plane must be one of {PLANES}, got {plane!r}")
    boxes = {
        "q1_range": (q1_range, (0.0, math.pi)),
        "q2_range": (q2_range, (-math.pi / 2, math.pi / 2)),
        "dq1_range": (dq1_range, (-40.0, 40.0)),
        "dq2_range": (dq2_range, (-40.0, 40.0)),
    }
    for what in ("q1_range", "q2_range") if plane == "angles" else ("dq1_range", "dq2_range"):
        (lo, hi), bound = boxes[what]
        if not (bound[0] < lo < hi < bound[1]):
            raise ValueError(
                f"{what} must satisfy {bound[0]:.4f} < lo < hi < {bound[1]:.4f}, got {(lo, hi)}"
            )
    if plane == "velocities" and not (
        0.0 < angles[0] < math.pi and -math.pi / 2 < angles[1] < math.pi / 2
    ):
        raise ValueError(f"angles must be inside the admissible region, got {angles}")


def _plane_starts(
    plane: str,
    ranges: tuple[tuple[float, float], tuple[float, float]],
    angles: tuple[float, float],
    grid: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], tuple[float, float]]:
    """The grid axes ``a1``, ``a2``, the ``grid**2`` starts (row ``i`` is grid point
    ``divmod(i, grid)`` of ``(a2, a1)``) and the plane's fixed pair (``(dq1, dq2) = 0`` on the
    angle plane, the angles on the velocity plane)."""
    a1 = np.linspace(ranges[0][0], ranges[0][1], grid)
    a2 = np.linspace(ranges[1][0], ranges[1][1], grid)
    A1, A2 = np.meshgrid(a1, a2)  # (G2, G1)
    x0 = np.zeros((A1.size, 4))
    cols = (0, 1) if plane == "angles" else (2, 3)
    x0[:, cols[0]], x0[:, cols[1]] = A1.ravel(), A2.ravel()
    fixed = (0.0, 0.0) if plane == "angles" else (float(angles[0]), float(angles[1]))
    if plane == "velocities":
        x0[:, 0], x0[:, 1] = fixed
    return a1, a2, x0, fixed


def plot_maps(
    maps: Sequence[RoaMap],
    path: str | Path,
    *,
    mark: tuple[float, float] | None,
    labels: Sequence[str] | None = None,
    title: str | None = None,
    cols: int = 4,
) -> None:
    """One panel per map: log10 tail RMS error, terminated starts grey, the converged set's
    boundary drawn, ``mark`` (e.g. the paper's initial angles) as a star.

    ``labels`` titles the panels (default :func:`agents.policies.registry.policy_label`), ``title``
    the figure (default: the first map's conditions), ``cols`` panels per row; the PNG is
    written atomically."""
    names = list(labels) if labels is not None else [policy_label(m.policy) for m in maps]
    figure = _MapFigure(maps, mark=mark, title=title, cols=cols)
    figure.draw(maps, names)
    figure.save(path)


class _MapFigure:
    """The figure of :func:`plot_maps` for ``len(maps)`` panels, which can draw other maps
    of the same :attr:`frame` again: their values, boundaries and panel titles replace the
    previous maps', and the rest (axes, ticks, labels, colorbar, title) stays. The same
    artists in the same order as a new figure's, so the same PNG, byte for byte (tested);
    building the figure was about a third of a one-map figure's cost.
    """

    def __init__(
        self,
        maps: Sequence[RoaMap],
        *,
        mark: tuple[float, float] | None,
        title: str | None,
        cols: int,
    ) -> None:
        # the object-oriented API draws off-screen without switching the process's backend,
        # so notebooks keep plotting inline
        from matplotlib.figure import Figure

        #: what other maps must share with ``maps`` to be drawn in this figure
        self.frame = _map_frame(maps, title, cols)
        k = len(maps)
        cols = min(k, check_int(cols, "cols"))
        rows = math.ceil(k / cols)
        lines = _title_lines(maps[0], title, 3.8 * cols + 1.0)
        self.mark = mark
        self.lines = lines
        self.fig = Figure(figsize=(3.8 * cols + 1.0, 3.4 * rows + 0.4 + _LINE * (len(lines) - 1)))
        self.axes = list(self.fig.subplots(rows, cols, squeeze=False).ravel())
        self.cax = _fixed_map_layout(self.fig, rows, cols, len(lines))
        self._images: list[Any] = []
        self._drawn: list[Any] = []  # the boundaries and stars of the maps now drawn

    def draw(self, maps: Sequence[RoaMap], names: Sequence[str]) -> None:
        """Draw ``maps`` (of :attr:`frame`), panel titles ``names``."""
        for artist in self._drawn:
            artist.remove()
        self._drawn = []
        first = not self._images
        for i, (ax, m, label) in enumerate(zip(self.axes, maps, names, strict=False)):
            val = np.log10(np.clip(m.rms_tail, 1e-6, None))
            val = np.where(m.terminated, np.nan, val)
            if first:
                extent = (m.q1[0], m.q1[-1], m.q2[0], m.q2[-1])
                ax.set_facecolor("0.75")
                im = ax.imshow(
                    val, origin="lower", extent=extent, aspect="auto", vmin=-5, vmax=0,
                    cmap="viridis",
                )  # fmt: skip
                self._images.append(im)
            else:
                self._images[i].set_data(val)
            if m.converged.any() and not m.converged.all():
                self._drawn.append(
                    ax.contour(m.q1, m.q2, m.converged.astype(float), levels=[0.5], colors="w")
                )
            if self.mark is not None:
                self._drawn += ax.plot(*self.mark, marker="*", color="r", ms=10)
            ax.set_title(f"{label}: {100 * m.fraction:.0f}% converge", fontsize=9)
            if first and m.plane == "angles":
                ax.set_xlabel("q1(0) (rad)")
                ax.set_ylabel("q2(0) (rad)")
            elif first:
                ax.set_xlabel(f"dq1(0) (rad/s), at (q1, q2) = {m.fixed}")
                ax.set_ylabel("dq2(0) (rad/s)")
        if first:
            self._finish(len(maps))

    def _finish(self, k: int) -> None:
        """The parts drawn once: unused panels off, the colorbar and the title."""
        for ax in self.axes[k:]:
            ax.axis("off")
        if self._images:
            self.fig.colorbar(self._images[-1], cax=self.cax, label="log10 tail RMS error (rad)")
        self.fig.suptitle(
            "\n".join(self.lines), fontsize=9, y=1.0 - 0.08 / self.fig.get_figheight(), va="top"
        )

    def save(self, path: str | Path) -> None:
        """Write the PNG, atomically."""
        with atomic_path(path) as tmp:
            self.fig.savefig(tmp, dpi=110)


def _map_frame(maps: Sequence[RoaMap], title: str | None, cols: int) -> tuple[Any, ...]:
    """What :class:`_MapFigure` draws once for ``maps``: the panel count and layout, the
    title, each panel's plane, axes labels, extent and grid."""
    panels = tuple(
        (m.plane, m.fixed, (m.q1[0], m.q1[-1], m.q2[0], m.q2[-1]), m.rms_tail.shape) for m in maps
    )
    m0 = maps[0]
    first = (m0.w0, m0.tau_max, m0.dt, m0.duration, m0.tail, m0.threshold)
    return (len(maps), cols, title, first, panels)


#: :func:`plot_maps`' fixed layout, inches: the margins left (tick labels and y label),
#: right (the colorbar, its ticks and label), bottom (tick labels and x label) and top (the
#: panels' titles, below the figure's), the gaps between panels across and down, the height
#: of a line of the figure's title, and the colorbar's offset and width.
_LEFT, _RIGHT, _BOTTOM, _TOP = 0.72, 1.25, 0.52, 0.36
_WGAP, _HGAP, _LINE = 0.78, 0.72, 0.17
_CBAR_OFFSET, _CBAR_WIDTH = 0.3, 0.17
#: Characters of the 9 pt title per inch of figure width (DejaVu Sans: about 15).
_TITLE_CHARS_PER_INCH = 14.5


def _title_lines(m0: RoaMap, title: str | None, width: float) -> list[str]:
    """The figure's title (default: the first map's conditions), wrapped to ``width``
    inches."""
    import textwrap

    limit = "no torque limit" if math.isinf(m0.tau_max) else f"|tau| <= {m0.tau_max:g} N m"
    if title is None:
        title = (
            f"Region of attraction: w0 = {m0.w0}, {limit}, dt {m0.dt:g} s, {m0.duration:g} s, "
            f"converged = tail ({m0.tail:g} s) RMS < {m0.threshold:g} rad; grey = terminated"
        )
    return textwrap.wrap(title, width=int(width * _TITLE_CHARS_PER_INCH)) or [""]


def _fixed_map_layout(fig: Any, rows: int, cols: int, title_lines: int) -> Any:
    """Place the panels of ``fig`` with fixed margins (no layout engine: a map figure's text
    is the same from map to map, and the constrained layout cost most of the drawing);
    return the colorbar's axes, right of the panels and as tall as them."""
    w, h = fig.get_figwidth(), fig.get_figheight()
    top = _TOP + _LINE * title_lines
    pw = (w - _LEFT - _RIGHT - (cols - 1) * _WGAP) / cols
    ph = (h - _BOTTOM - top - (rows - 1) * _HGAP) / rows
    fig.subplots_adjust(left=_LEFT / w, right=1.0 - _RIGHT / w, bottom=_BOTTOM / h,
                        top=1.0 - top / h, wspace=_WGAP / pw, hspace=_HGAP / ph)  # fmt: skip
    x = (w - _RIGHT + _CBAR_OFFSET) / w
    return fig.add_axes((x, _BOTTOM / h, _CBAR_WIDTH / w, (h - _BOTTOM - top) / h))


def run_maps(
    policies: Sequence[str],
    *,
    grid: int,
    out: Path | None,
    duration: float,
    dt: float,
    w0: tuple[float, float],
    tail: float = 2.0,
    threshold: float = 0.05,
    progress: bool = True,
    overwrite: bool = False,
    tau_max: float | None = None,
    together: bool = False,
) -> list[RoaMap]:
    """Compute (with a progress bar) and optionally save the maps of several policies.

    ``out`` is checked before anything is computed (:class:`agents.outputs.OutputDir`: it
    must be empty unless ``overwrite``); the maps are written by :func:`write_maps`.
    Duplicate policies are a ``ValueError`` (:func:`agents.policies.registry.check_distinct`).
    ``together``: every map in one closed loop (one block of starts per policy, the starts
    that fall dropped from all blocks at once; each map's ``seconds`` an equal share of the
    loop's) instead of one loop per map; the same maps (to the bit for the controllers,
    to the float32 rounding of a batch's matrix products for an SB3 network).
    """
    from tqdm import tqdm

    policies = check_distinct(policies)
    check_grid(grid)
    check_tau_max(tau_max, policies)
    target = None if out is None else OutputDir(out, command="roa", overwrite=overwrite)
    if together:
        with tqdm(
            total=len(policies), desc="region of attraction", unit="map", disable=not progress
        ) as bar:
            maps = _maps(
                policies, policies, grid=grid, duration=duration, dt=dt, w0=w0, tail=tail,
                threshold=threshold, tau_max=tau_max,
                progress=Progress(bar, len(policies), max(1, round(duration / dt))),
            )  # fmt: skip
    else:
        maps = [
            region_of_attraction(
                name,
                grid=grid,
                duration=duration,
                dt=dt,
                w0=w0,
                tail=tail,
                threshold=threshold,
                tau_max=tau_max,
            )
            for name in tqdm(
                policies, desc="region of attraction", unit="policy", disable=not progress
            )
        ]
    if target is not None:
        with target:
            write_maps(maps, target)
    return maps


def write_maps(maps: Sequence[RoaMap], out: OutputDir) -> list[str]:
    """Write ``roa_<label>.npz`` and ``.png`` per map and ``roa_all.png`` into ``out`` (an
    entered :class:`agents.outputs.OutputDir`); return the file names.

    The labels are :func:`agents.policies.registry.policy_labels` (unique), so no map overwrites
    another.
    """
    labels = policy_labels([m.policy for m in maps])
    names = []
    figure: _MapFigure | None = None  # one figure for the maps of one frame
    for m, label in zip(maps, labels, strict=True):
        stem = f"roa_{file_stem(label)}"
        m.save(out.register(f"{stem}.npz"))
        if figure is None or figure.frame != _map_frame([m], None, 4):
            figure = _MapFigure([m], mark=(1.3, 0.2), title=None, cols=4)
        figure.draw([m], [label])
        figure.save(out.register(f"{stem}.png"))
        names += [f"{stem}.npz", f"{stem}.png"]
    plot_maps(maps, out.register("roa_all.png"), mark=(1.3, 0.2), labels=labels)
    return [*names, "roa_all.png"]

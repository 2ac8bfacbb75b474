"""Fixed-step integration of the Pendubot: classical RK4, torque held over the control period.

The kernels are compiled with numba (``cache=True``, so the compilation is paid once per
install) from the single source of the equations, :func:`pendubot_env.model.accel_core`.
The scalar kernel serves the single environment; the batched kernel serves the vector
environment and the batched closed-loop simulations. Both run the same per-state code.

Setting the environment variable ``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pendubot_env._simd import NoAliasCompiler, fma, prefer_wide_vectors
from pendubot_env._trig import (
    SHIFT_MAX_ARG,
    sincos,
    sincos_reduced,
    sincos_shift,
    sincos_shift_checked,
)
from pendubot_env._validation import as_float_array, as_state, check_int, check_positive
from pendubot_env.model import accel_core, has_friction
from pendubot_env.params import PendubotParams

__all__ = [
    "DEFAULT_SUBSTEPS",
    "rk4_batch_kernel",
    "rk4_kernel",
    "rk4_soa_kernel",
    "rk4_step",
]

#: Default number of RK4 substeps per control period. With ``dt = 0.01`` (substep 2.5 ms)
#: the error against a tight-tolerance DOP853 solution over 2 s from states near upright
#: stays below 1e-6 rad (``tests/test_integrators.py``).
DEFAULT_SUBSTEPS = 4

_accel = numba.njit(cache=True, inline="always")(accel_core)


@numba.njit(cache=True, inline="always")
def _accel_sc(
    s1: float,
    c1: float,
    s2: float,
    c2: float,
    dq1: float,
    dq2: float,
    tau: float,
    coeffs: tuple[float, ...],
    with_friction: bool,
) -> tuple[float, float]:
    """Accelerations from the sines and cosines of ``q1`` and ``q2``."""
    return _accel(c1, fma(c1, c2, -(s1 * s2)), s2, c2, dq1, dq2, tau, coeffs, with_friction)


@numba.njit(cache=True, inline="always")
def _shift_reduced(s: float, c: float, q: float, d: float) -> tuple[float, float]:
    return sincos_shift(s, c, d)


def _make_rk4_substep(shift: Any, with_friction: bool) -> Any:
    """One classical RK4 step of size ``h``, compiled around the trigonometry ``shift``.

    The formula is written once. The sines and cosines of the substep's angles ``q`` are
    the caller's (a full evaluation for the first substep of a control period, then
    :func:`_carry`); those of the stage angles ``q + c h k`` come from ``shift`` (the
    addition theorems, :func:`~pendubot_env._trig.sincos_shift_checked` or the branch-free
    :func:`~pendubot_env._trig.sincos_shift`). The checked and the branch-free variants
    agree bit for bit wherever the branch-free one is not NaN.
    ``with_friction=False`` compiles the dynamics without the friction terms, for
    coefficients whose friction is zero (:func:`~pendubot_env.model.has_friction`).
    """

    def stage(
        s1: float,
        c1: float,
        s2: float,
        c2: float,
        q1: float,
        q2: float,
        dq1: float,
        dq2: float,
        tau: float,
        coeffs: tuple[float, ...],
        ch: float,
        weight: float,
        prev: tuple[float, float, float, float],
        sums: tuple[float, float, float, float],
    ) -> tuple[tuple[float, float, float, float], tuple[float, float, float, float]]:
        # the stage at (q + ch r, dq + ch k) from the previous stage's velocities r and
        # accelerations k; its slopes are added to the weighted sums as they come (fewer
        # live values than summing at the end: fewer register spills)
        r1, r2, a, b = prev
        u1, v1 = shift(s1, c1, q1, ch * r1)
        u2, v2 = shift(s2, c2, q2, ch * r2)
        p1, p2 = fma(ch, a, dq1), fma(ch, b, dq2)
        a, b = _accel_sc(u1, v1, u2, v2, p1, p2, tau, coeffs, with_friction)
        sq1, sq2, sv1, sv2 = sums
        sums = (
            fma(weight, p1, sq1),
            fma(weight, p2, sq2),
            fma(weight, a, sv1),
            fma(weight, b, sv2),
        )
        return (p1, p2, a, b), sums

    stage_jit = numba.njit(inline="always")(stage)

    def substep(
        q1: float,
        q2: float,
        dq1: float,
        dq2: float,
        s1: float,
        c1: float,
        s2: float,
        c2: float,
        tau: float,
        h: float,
        coeffs: tuple[float, ...],
    ) -> tuple[float, float, float, float]:
        # s1, c1, s2, c2: the sines and cosines of q1 and q2 (see _carry)
        hh = 0.5 * h
        a, b = _accel_sc(s1, c1, s2, c2, dq1, dq2, tau, coeffs, with_friction)  # stage 1
        k = (dq1, dq2, a, b)
        sums = k
        # stages 2 and 3 at h/2 with weight 2, stage 4 at h with weight 1
        k, sums = stage_jit(s1, c1, s2, c2, q1, q2, dq1, dq2, tau, coeffs, hh, 2.0, k, sums)
        k, sums = stage_jit(s1, c1, s2, c2, q1, q2, dq1, dq2, tau, coeffs, hh, 2.0, k, sums)
        k, sums = stage_jit(s1, c1, s2, c2, q1, q2, dq1, dq2, tau, coeffs, h, 1.0, k, sums)
        h6 = h / 6.0
        return (
            fma(h6, sums[0], q1),
            fma(h6, sums[1], q2),
            fma(h6, sums[2], dq1),
            fma(h6, sums[3], dq2),
        )

    return numba.njit(inline="always")(substep)


_rk4_substep = _make_rk4_substep(sincos_shift_checked, True)
_rk4_substep_nf = _make_rk4_substep(sincos_shift_checked, False)
_rk4_substep_reduced = _make_rk4_substep(_shift_reduced, True)
_rk4_substep_reduced_nf = _make_rk4_substep(_shift_reduced, False)
_has_friction = numba.njit(cache=True, inline="always")(has_friction)


@numba.njit(cache=True, inline="always")
def _carry(s: float, c: float, q: float, q_next: float) -> tuple[float, float]:
    """``(sin, cos)(q_next)`` from those of ``q``: the next substep's, by the addition
    theorems (a full evaluation beyond ``SHIFT_MAX_ARG``)."""
    d = q_next - q
    if abs(d) <= SHIFT_MAX_ARG:
        return sincos_shift(s, c, d)
    return sincos(q_next)


@numba.njit(cache=True, inline="always")
def _carry_reduced(s: float, c: float, q: float, q_next: float) -> tuple[float, float]:
    """:func:`_carry`, branch-free: NaN beyond ``SHIFT_MAX_ARG``."""
    return sincos_shift(s, c, q_next - q)


@numba.njit(cache=True)
def rk4_kernel(
    q1: float,
    q2: float,
    dq1: float,
    dq2: float,
    tau: float,
    h: float,
    n: int,
    coeffs: tuple[float, ...],
) -> tuple[float, float, float, float]:
    """``n`` classical RK4 steps of size ``h`` with constant torque ``tau`` (scalar state).

    The sines and cosines of the angles are evaluated at the start, then carried from
    substep to substep by the addition theorems (:func:`_carry`).
    """
    friction = _has_friction(coeffs)
    s1, c1 = sincos(q1)
    s2, c2 = sincos(q2)
    for j in range(n):
        if friction:
            y = _rk4_substep(q1, q2, dq1, dq2, s1, c1, s2, c2, tau, h, coeffs)
        else:  # the same step without the friction terms' operations
            y = _rk4_substep_nf(q1, q2, dq1, dq2, s1, c1, s2, c2, tau, h, coeffs)
        if j < n - 1:
            s1, c1 = _carry(s1, c1, q1, y[0])
            s2, c2 = _carry(s2, c2, q2, y[1])
        q1, q2, dq1, dq2 = y
    return q1, q2, dq1, dq2


@numba.njit(cache=True)
def rk4_batch_kernel(
    x: NDArray[np.float64], tau: NDArray[np.float64], h: float, n: int, coeffs: tuple[float, ...]
) -> None:
    """In place: advance every row of ``x`` (shape (N, 4)) by ``n`` RK4 steps of size ``h``."""
    for i in range(x.shape[0]):
        q1, q2, dq1, dq2 = rk4_kernel(x[i, 0], x[i, 1], x[i, 2], x[i, 3], tau[i], h, n, coeffs)
        x[i, 0] = q1
        x[i, 1] = q2
        x[i, 2] = dq1
        x[i, 3] = dq2


def _make_rk4_rows(substep: Any) -> Any:
    """The batch loops of :func:`rk4_soa_kernel` around one branch-free substep."""

    def rk4_rows(
        x1: Any, x2: Any, x3: Any, x4: Any, tau: Any, y1: Any, y2: Any, y3: Any, y4: Any,
        s1: Any, c1: Any, s2: Any, c2: Any, h: float, n: int, coeffs: tuple[float, ...],
    ) -> int:  # fmt: skip
        # y = n substeps from x, row by row; s1, c1, s2, c2 are work space for the carried
        # sines and cosines. Returns the number of rows of y that are not finite. All
        # one-dimensional, non-overlapping arrays (compiled with NoAliasCompiler: with
        # eight arrays written, LLVM's run-time overlap checks would be too many for it to
        # vectorise the loops)
        prefer_wide_vectors()
        m = x1.shape[0]
        for i in range(m):
            q1, q2 = x1[i], x2[i]
            y1[i], y2[i], y3[i], y4[i] = q1, q2, x3[i], x4[i]
            s1[i], c1[i] = sincos_reduced(q1)
            s2[i], c2[i] = sincos_reduced(q2)
        for _ in range(n - 1):
            for i in range(m):
                q1, q2 = y1[i], y2[i]
                a1, b1, a2, b2 = s1[i], c1[i], s2[i], c2[i]
                y = substep(q1, q2, y3[i], y4[i], a1, b1, a2, b2, tau[i], h, coeffs)
                s1[i], c1[i] = _carry_reduced(a1, b1, q1, y[0])
                s2[i], c2[i] = _carry_reduced(a2, b2, q2, y[1])
                y1[i], y2[i], y3[i], y4[i] = y
        bad = 0  # an integer sum: the loop still vectorises
        if n >= 1:  # the last substep: no sines to carry
            for i in range(m):
                y = substep(
                    y1[i], y2[i], y3[i], y4[i], s1[i], c1[i], s2[i], c2[i], tau[i], h, coeffs
                )
                y1[i], y2[i], y3[i], y4[i] = y
                bad += 0 if math.isfinite(y[0] + y[1] + y[2] + y[3]) else 1
        else:
            for i in range(m):
                bad += 0 if math.isfinite(y1[i] + y2[i] + y3[i] + y4[i]) else 1
        return bad

    return numba.njit(cache=True, error_model="numpy", pipeline_class=NoAliasCompiler)(rk4_rows)


_rk4_rows = _make_rk4_rows(_rk4_substep_reduced)
_rk4_rows_nf = _make_rk4_rows(_rk4_substep_reduced_nf)


@numba.njit(cache=True, error_model="numpy")
def rk4_soa_kernel(
    x: NDArray[np.float64],
    tau: NDArray[np.float64],
    h: float,
    n: int,
    coeffs: tuple[float, ...],
    out: NDArray[np.float64],
) -> None:
    """The batch of :func:`rk4_kernel` calls on a structure of arrays, into ``out``.

    ``x`` and ``out`` have shape (4, N) (rows ``q1, q2, dq1, dq2``), ``tau`` shape (N,);
    ``out`` must not overlap ``x`` or ``tau``. The substeps are the outer loop and the
    states the inner one, so that LLVM vectorises the inner loop (with 512-bit vectors where
    the CPU has them, :func:`~pendubot_env._simd.prefer_wide_vectors`). A row that
    leaves the range of the branch-free trigonometry at any stage (``|q| > SINCOS_MAX_ARG``,
    a stage increment ``|c h dq| > SHIFT_MAX_ARG``, or a substep's angle increment beyond
    it, :func:`_carry`), or that overflows, is recomputed
    from ``x`` by :func:`rk4_kernel`, so every row equals :func:`rk4_kernel` bit for bit.

    Notes
    -----
    No fast-math flags: the products and sums that are fused are fused in the source
    (:func:`~pendubot_env._simd.fma`), which rounds the same in the scalar and the SIMD
    code. Letting LLVM contract them (``fastmath={"contract"}``) fuses the two differently,
    and the batched env would then drift from the single env by an ulp now and then, which
    the chaotic falling Pendubot amplifies (``docs/performance.md``).
    """
    prefer_wide_vectors()
    m = x.shape[1]
    x1, x2, x3, x4 = x[0], x[1], x[2], x[3]
    y1, y2, y3, y4 = out[0], out[1], out[2], out[3]
    sc = np.empty((4, m))
    # the branch-free trigonometry gives NaN outside its range: such rows (and rows that
    # overflowed) are counted by the loops, and recomputed by the checked scalar kernel
    if _has_friction(coeffs):
        bad = _rk4_rows(
            x1, x2, x3, x4, tau, y1, y2, y3, y4, sc[0], sc[1], sc[2], sc[3], h, n, coeffs
        )
    else:  # as in rk4_kernel: the loops without the friction terms
        bad = _rk4_rows_nf(
            x1, x2, x3, x4, tau, y1, y2, y3, y4, sc[0], sc[1], sc[2], sc[3], h, n, coeffs
        )
    if bad:
        for i in range(m):
            if not math.isfinite(y1[i] + y2[i] + y3[i] + y4[i]):
                y1[i], y2[i], y3[i], y4[i] = rk4_kernel(
                    x1[i], x2[i], x3[i], x4[i], tau[i], h, n, coeffs
                )


def rk4_step(
    x: ArrayLike,
    tau: ArrayLike,
    dt: float,
    params: PendubotParams,
    substeps: int = DEFAULT_SUBSTEPS,
) -> NDArray[np.float64]:
    """Advance the state by one control period ``dt`` with the torque held constant.

    Parameters
    ----------
    x : array_like, shape (4,) or (N, 4)
        State(s) ``(q1, q2, dq1, dq2)``.
    tau : float or array_like, shape () or (N,)
        Shoulder torque held over the period, N m (not saturated here).
    dt : float
        Control period, s (> 0).
    params : PendubotParams
    substeps : int
        Number of RK4 steps of size ``dt / substeps`` (>= 1).

    Returns
    -------
    ndarray, shape like ``x``
        The state at ``t + dt``. ``x`` is not modified.
    """
    x = as_state(x, "x")
    if x.ndim > 2:
        raise ValueError(f"x must have shape (4,) or (N, 4), got {x.shape}")
    dt = check_positive(dt, "dt")
    n = check_int(substeps, "substeps")
    batch = np.array(x, dtype=np.float64, order="C", ndmin=2, copy=True)
    tau_arr = np.broadcast_to(as_float_array(tau, "tau"), batch.shape[:1]).astype(np.float64)
    rk4_batch_kernel(batch, tau_arr, dt / n, n, params.coefficients)
    return batch.reshape(x.shape)

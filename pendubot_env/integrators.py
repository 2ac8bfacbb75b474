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

from pendubot_env._trig import sincos, sincos_reduced
from pendubot_env._validation import as_float_array, as_state, check_int, check_positive
from pendubot_env.model import accel_core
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
def _deriv(
    q1: float, q2: float, dq1: float, dq2: float, tau: float, coeffs: tuple[float, ...]
) -> tuple[float, float]:
    """Accelerations at one state; trigonometry by :func:`~pendubot_env._trig.sincos`."""
    s1, c1 = sincos(q1)
    s2, c2 = sincos(q2)
    return _accel(c1, c1 * c2 - s1 * s2, s2, c2, dq1, dq2, tau, coeffs)


@numba.njit(cache=True, inline="always")
def _deriv_reduced(
    q1: float, q2: float, dq1: float, dq2: float, tau: float, coeffs: tuple[float, ...]
) -> tuple[float, float]:
    """:func:`_deriv` without the range check (valid for ``|q1|, |q2| <= SINCOS_MAX_ARG``)."""
    s1, c1 = sincos_reduced(q1)
    s2, c2 = sincos_reduced(q2)
    return _accel(c1, c1 * c2 - s1 * s2, s2, c2, dq1, dq2, tau, coeffs)


def _make_rk4_substep(deriv: Any) -> Any:
    """One classical RK4 step of size ``h``, compiled around the derivative ``deriv``.

    The formula is written once; the checked and the range-reduced variants differ only in
    the sine and cosine, which agree bit for bit inside ``SINCOS_MAX_ARG``.
    """

    def substep(
        q1: float,
        q2: float,
        dq1: float,
        dq2: float,
        tau: float,
        h: float,
        coeffs: tuple[float, ...],
    ) -> tuple[float, float, float, float]:
        a1, b1 = deriv(q1, q2, dq1, dq2, tau, coeffs)
        p1, p2, v1, v2 = dq1, dq2, a1, b1
        a2, b2 = deriv(
            q1 + 0.5 * h * p1,
            q2 + 0.5 * h * p2,
            dq1 + 0.5 * h * v1,
            dq2 + 0.5 * h * v2,
            tau,
            coeffs,
        )
        r1, r2 = dq1 + 0.5 * h * v1, dq2 + 0.5 * h * v2
        a3, b3 = deriv(
            q1 + 0.5 * h * r1,
            q2 + 0.5 * h * r2,
            dq1 + 0.5 * h * a2,
            dq2 + 0.5 * h * b2,
            tau,
            coeffs,
        )
        s1, s2 = dq1 + 0.5 * h * a2, dq2 + 0.5 * h * b2
        a4, b4 = deriv(q1 + h * s1, q2 + h * s2, dq1 + h * a3, dq2 + h * b3, tau, coeffs)
        t1, t2 = dq1 + h * a3, dq2 + h * b3
        return (
            q1 + h / 6.0 * (p1 + 2.0 * r1 + 2.0 * s1 + t1),
            q2 + h / 6.0 * (p2 + 2.0 * r2 + 2.0 * s2 + t2),
            dq1 + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            dq2 + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
        )

    return numba.njit(inline="always")(substep)


_rk4_substep = _make_rk4_substep(_deriv)
_rk4_substep_reduced = _make_rk4_substep(_deriv_reduced)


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
    """``n`` classical RK4 steps of size ``h`` with constant torque ``tau`` (scalar state)."""
    for _ in range(n):
        q1, q2, dq1, dq2 = _rk4_substep(q1, q2, dq1, dq2, tau, h, coeffs)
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


@numba.njit(cache=True, error_model="numpy")
def rk4_soa_kernel(
    q1: NDArray[np.float64],
    q2: NDArray[np.float64],
    dq1: NDArray[np.float64],
    dq2: NDArray[np.float64],
    tau: NDArray[np.float64],
    h: float,
    n: int,
    coeffs: tuple[float, ...],
) -> None:
    """In place, on separate arrays of shape (N,): the batch of :func:`rk4_kernel` calls.

    The substeps are the outer loop and the states the inner one, so that LLVM vectorises
    the inner loop (with the branch-free :func:`~pendubot_env._trig.sincos_reduced`). A row
    whose angles leave ``|q| <= SINCOS_MAX_ARG`` at any stage is recomputed from its
    initial state by :func:`rk4_kernel`, so every row equals :func:`rk4_kernel` bit for bit.
    The inputs must not alias each other.

    Notes
    -----
    No fast-math flags: ``contract`` (fused multiply-adds) makes this kernel about 20 %
    faster, but LLVM fuses the scalar and the SIMD code differently, and the batched env
    would then drift from the single env by an ulp now and then, which the chaotic falling
    Pendubot amplifies. Bit-identity is kept instead (``docs/performance.md``).
    """
    m = q1.shape[0]
    x10, x20, x30, x40 = q1.copy(), q2.copy(), dq1.copy(), dq2.copy()
    for _ in range(n):
        for i in range(m):
            a, b, c, d = _rk4_substep_reduced(q1[i], q2[i], dq1[i], dq2[i], tau[i], h, coeffs)
            q1[i] = a
            q2[i] = b
            dq1[i] = c
            dq2[i] = d
    # sincos_reduced gives NaN outside its range: such rows (and rows that overflowed) are
    # recomputed by the checked scalar kernel.
    for i in range(m):
        if not math.isfinite(q1[i] + q2[i] + dq1[i] + dq2[i]):
            q1[i], q2[i], dq1[i], dq2[i] = rk4_kernel(
                x10[i], x20[i], x30[i], x40[i], tau[i], h, n, coeffs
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

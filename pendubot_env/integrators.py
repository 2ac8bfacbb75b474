"""Fixed-step integration of the Pendubot: classical RK4, torque held over the control period.

The kernels are compiled with numba (``cache=True``, so the compilation is paid once per
install) from the single source of the equations, :func:`pendubot_env.model.accel_core`.
The scalar kernel serves the single environment; the batched kernel serves the vector
environment and the batched closed-loop simulations. Both run the same per-state code.

Setting the environment variable ``NUMBA_DISABLE_JIT=1`` runs the same code as plain Python.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pendubot_env._validation import as_float_array, as_state, check_int, check_positive
from pendubot_env.model import accel_core
from pendubot_env.params import PendubotParams

__all__ = ["DEFAULT_SUBSTEPS", "rk4_batch_kernel", "rk4_kernel", "rk4_step"]

#: Default number of RK4 substeps per control period. With ``dt = 0.01`` (substep 2.5 ms)
#: the error against a tight-tolerance DOP853 solution over 2 s from states near upright
#: stays below 1e-6 rad (``tests/test_integrators.py``).
DEFAULT_SUBSTEPS = 4

_accel = numba.njit(cache=True)(accel_core)


@numba.njit(cache=True)
def _deriv(
    q1: float, q2: float, dq1: float, dq2: float, tau: float, coeffs: tuple[float, ...]
) -> tuple[float, float]:
    s1, c1 = math.sin(q1), math.cos(q1)
    s2, c2 = math.sin(q2), math.cos(q2)
    c12 = c1 * c2 - s1 * s2
    return _accel(c1, c12, s2, c2, dq1, dq2, tau, coeffs)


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
        a1, b1 = _deriv(q1, q2, dq1, dq2, tau, coeffs)
        p1, p2, v1, v2 = dq1, dq2, a1, b1
        a2, b2 = _deriv(
            q1 + 0.5 * h * p1,
            q2 + 0.5 * h * p2,
            dq1 + 0.5 * h * v1,
            dq2 + 0.5 * h * v2,
            tau,
            coeffs,
        )
        r1, r2 = dq1 + 0.5 * h * v1, dq2 + 0.5 * h * v2
        a3, b3 = _deriv(
            q1 + 0.5 * h * r1,
            q2 + 0.5 * h * r2,
            dq1 + 0.5 * h * a2,
            dq2 + 0.5 * h * b2,
            tau,
            coeffs,
        )
        s1, s2 = dq1 + 0.5 * h * a2, dq2 + 0.5 * h * b2
        a4, b4 = _deriv(q1 + h * s1, q2 + h * s2, dq1 + h * a3, dq2 + h * b3, tau, coeffs)
        t1, t2 = dq1 + h * a3, dq2 + h * b3
        q1 = q1 + h / 6.0 * (p1 + 2.0 * r1 + 2.0 * s1 + t1)
        q2 = q2 + h / 6.0 * (p2 + 2.0 * r2 + 2.0 * s2 + t2)
        dq1 = dq1 + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        dq2 = dq2 + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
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

r"""The Pendubot in regular form (the paper's Section IV-A, eqs. (11)-(16)).

The diffeomorphism of eq. (14) removes the torque from the third coordinate:

.. math::
    x'_1 = q_1,\quad x'_2 = q_2,\quad x'_3 = \dot q_1 + c(q_2)\,\dot q_2,\quad x'_4 = \dot q_2,
    \qquad c(q_2) = \frac{D_{22}}{D_{21}(q_2)},

and the dynamics become (eqs. (15)-(16))

.. math::
    \dot x'_1 = f_1 = x'_3 - c(x'_2) x'_4,\quad \dot x'_2 = f_2 = x'_4,\quad
    \dot x'_3 = f_3(x'),\quad \dot x'_4 = f_4(x') + g_4(x'_2)\,\tau .

Every function accepts one state of shape ``(4,)`` or a batch ``(..., 4)`` and evaluates the
physics through :func:`pendubot_env.model.accel_core` (the package's single source of the
equations of motion).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pendubot_env.model import accel_core
from pendubot_env.params import PendubotParams
from pendubot_env.validation import as_state

__all__ = [
    "c_ratio",
    "c_ratio_derivative",
    "from_regular",
    "g4",
    "regular_drift",
    "regular_dynamics",
    "to_regular",
]

FloatArray = NDArray[np.float64]


def _check_params(params: object) -> PendubotParams:
    if not isinstance(params, PendubotParams):
        raise TypeError(f"params must be a PendubotParams, got {type(params).__name__}")
    return params


def c_ratio(q2: ArrayLike, params: PendubotParams) -> FloatArray:
    r"""``c(q2) = D22 / D21(q2)``, the coefficient of eq. (14) (``g3 g4^{-1}`` in the paper).

    Parameters
    ----------
    q2 : float or array_like, shape (...)
        Elbow angle, rad.
    params : PendubotParams

    Returns
    -------
    ndarray, shape (...)
        Dimensionless. ``D21 = theta2 + theta3 cos q2`` is positive on the admissible region
        ``|q2| < pi/2`` (eq. (3)), so ``c`` is finite there.
    """
    params = _check_params(params)
    _, th2, th3, _, _ = params.theta
    q2 = np.asarray(q2, dtype=np.float64)
    return th2 / (th2 + th3 * np.cos(q2))


def c_ratio_derivative(q2: ArrayLike, params: PendubotParams) -> FloatArray:
    r"""``c'(q2) = dc/dq2 = D22 theta3 sin(q2) / D21(q2)^2``."""
    params = _check_params(params)
    _, th2, th3, _, _ = params.theta
    q2 = np.asarray(q2, dtype=np.float64)
    d21 = th2 + th3 * np.cos(q2)
    return th2 * th3 * np.sin(q2) / (d21 * d21)


def g4(q2: ArrayLike, params: PendubotParams) -> FloatArray:
    r"""Input gain of the regular form, ``g4(x'2) = -D21 / det D`` (eq. (16)), 1/(kg m^2).

    Notes
    -----
    ``g4 < 0`` on the admissible region (``D21 > 0`` there): a positive shoulder torque
    accelerates the elbow backwards. This is why the paper's super-twisting gains are negative
    (``M1 = -1``, ``M2 = -1.5``, Section V), although eq. (10) is printed with ``M1, M2 > 0``
    for a positive input gain.
    """
    params = _check_params(params)
    th1, th2, th3, _, _ = params.theta
    c2 = np.cos(np.asarray(q2, dtype=np.float64))
    d11 = th1 + 2.0 * th3 * c2
    d21 = th2 + th3 * c2
    return -d21 / (d11 * th2 - d21 * d21)


def to_regular(x: ArrayLike, params: PendubotParams) -> FloatArray:
    """The map ``x -> x'`` of eq. (14).

    Parameters
    ----------
    x : array_like, shape (4,) or (..., 4)
        ``(q1, q2, dq1, dq2)`` in (rad, rad, rad/s, rad/s).
    params : PendubotParams

    Returns
    -------
    ndarray, shape like ``x``
        ``(x'1, x'2, x'3, x'4) = (q1, q2, dq1 + c(q2) dq2, dq2)``.
    """
    return to_regular_unchecked(as_state(x, "x"), _check_params(params))


def to_regular_unchecked(x: FloatArray, params: PendubotParams) -> FloatArray:
    """:func:`to_regular` without the argument checks (inputs already validated)."""
    _, th2, th3, _, _ = params.theta
    out = np.array(x, dtype=np.float64, copy=True)
    out[..., 2] = x[..., 2] + th2 / (th2 + th3 * np.cos(x[..., 1])) * x[..., 3]
    return out


def from_regular(xr: ArrayLike, params: PendubotParams) -> FloatArray:
    """The inverse map ``x' -> x``: ``dq1 = x'3 - c(x'2) x'4``, the rest unchanged."""
    xr = as_state(xr, "xr")
    out = np.array(xr, dtype=np.float64, copy=True)
    out[..., 2] = xr[..., 2] - c_ratio(xr[..., 1], params) * xr[..., 3]
    return out


def regular_drift(xr: ArrayLike, params: PendubotParams) -> tuple[FloatArray, FloatArray]:
    r"""Drift ``f = (f1, f2, f3, f4)`` and input gain ``g4`` of the regular form (eqs. (15)-(16)).

    .. math::
        f_1 = x'_3 - c(x'_2) x'_4,\quad f_2 = x'_4,\quad
        f_3 = \left[\ddot q_1 + c(q_2) \ddot q_2\right]_{\tau=0} + c'(q_2)\,\dot q_2^2,\quad
        f_4 = \left[\ddot q_2\right]_{\tau=0}

    Parameters
    ----------
    xr : array_like, shape (4,) or (..., 4)
        Regular-form state ``x'``.
    params : PendubotParams

    Returns
    -------
    f : ndarray, shape like ``xr``
    g4 : ndarray, shape ``xr.shape[:-1]``
        ``dx'/dt = f + (0, 0, 0, g4) tau``.

    Notes
    -----
    The paper's printed ``f3`` omits the term ``c'(q2) dq2^2`` that the time derivative of
    ``x'3 = dq1 + c(q2) dq2`` contains (``c`` depends on ``q2``); without it the regular form
    is exact only at ``dq2 = 0``. It is included here. The bracket ``ddq1 + c ddq2`` does not
    depend on the torque, by the choice of ``c`` (it equals ``-h2 / D21`` with ``h2`` the
    elbow row of ``C + G + F``).
    """
    return regular_drift_unchecked(as_state(xr, "xr"), _check_params(params))


def regular_drift_unchecked(
    xr: FloatArray, params: PendubotParams
) -> tuple[FloatArray, FloatArray]:
    """:func:`regular_drift` without the argument checks (inputs already validated)."""
    th1, th2, th3, _, _ = params.theta
    q1, q2, x3, x4 = xr[..., 0], xr[..., 1], xr[..., 2], xr[..., 3]
    s2, c2 = np.sin(q2), np.cos(q2)
    d21 = th2 + th3 * c2
    c = th2 / d21
    dq1 = x3 - c * x4
    ddq1, ddq2 = accel_core(np.cos(q1), np.cos(q1 + q2), s2, c2, dq1, x4, 0.0, params.coefficients)
    dc = th2 * th3 * s2 / (d21 * d21)  # c'(q2)
    f3 = ddq1 + c * ddq2 + dc * x4 * x4
    f = np.stack(np.broadcast_arrays(dq1, x4, f3, ddq2), axis=-1)
    g = -d21 / ((th1 + 2.0 * th3 * c2) * th2 - d21 * d21)
    return f, g


def regular_dynamics(xr: ArrayLike, tau: ArrayLike, params: PendubotParams) -> FloatArray:
    """``dx'/dt = f(x') + (0, 0, 0, g4(x'2)) tau`` (eqs. (15)-(16)); ``tau`` in N m."""
    f, g = regular_drift(xr, params)
    tau = np.asarray(tau, dtype=np.float64)
    if not np.all(np.isfinite(tau)):
        raise ValueError("tau must be finite (no NaN or inf)")
    f[..., 3] = f[..., 3] + g * tau
    return f

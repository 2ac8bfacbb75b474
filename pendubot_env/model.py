r"""The Pendubot's equations of motion: pure functions, float64, no state.

Model (the paper's Section II):

.. math::
    D(q)\,\ddot q + C(q, \dot q) + G(q) + F(\dot q) = (\tau, 0)^T

with ``q1`` the shoulder angle measured from the horizontal and ``q2`` the elbow angle
relative to link 1. The upright equilibrium is ``q = (pi/2, 0)``.

Every other part of the package (the single and the batched environment, the controllers and
the evaluation code) reaches the equations through this module. The equations themselves are
written once, in :func:`accel_core`, as plain arithmetic on precomputed sines and cosines; the
same function runs on Python floats, on numpy arrays and, compiled with numba, inside the
integration kernels of :mod:`pendubot_env.integrators`.

State vectors are ``x = (q1, q2, dq1, dq2)`` in (rad, rad, rad/s, rad/s); every function
accepts one state of shape ``(4,)`` or a batch of shape ``(..., 4)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pendubot_env._kernels.fma import fma
from pendubot_env.params import PendubotParams
from pendubot_env.validation import as_float_array, as_state

__all__ = [
    "accel_core",
    "coriolis",
    "energy",
    "equilibria",
    "forward_dynamics",
    "friction",
    "gravity",
    "jacobian",
    "kinetic_energy",
    "mass_matrix",
    "potential_energy",
    "power_input",
]

FloatArray = NDArray[np.float64]


def accel_core(
    c1: Any,
    c12: Any,
    s2: Any,
    c2: Any,
    dq1: Any,
    dq2: Any,
    tau: Any,
    coeffs: tuple[float, ...],
) -> tuple[Any, Any]:
    r"""Joint accelerations from the equations of motion: the single source of the physics.

    Solves :math:`D(q) \ddot q = (\tau, 0) - C(q, \dot q) - G(q) - F(\dot q)` in closed form
    (Cramer's rule on the 2x2 mass matrix).

    Parameters
    ----------
    c1, c12, s2, c2 : float or ndarray
        ``cos(q1)``, ``cos(q1 + q2)``, ``sin(q2)``, ``cos(q2)``.
    dq1, dq2 : float or ndarray
        Joint velocities, rad/s.
    tau : float or ndarray
        Shoulder torque, N m.
    coeffs : tuple of float
        :attr:`~pendubot_env.params.PendubotParams.coefficients`:
        ``(theta1, ..., theta5, mu1, mu2, coulomb1, coulomb2)``.

    Returns
    -------
    ddq1, ddq2 : float or ndarray
        Joint accelerations, rad/s^2.

    Notes
    -----
    Written with arithmetic only (the trigonometric values are the caller's), so that it is
    valid for scalars, for broadcasting numpy arrays and inside numba-compiled kernels. The
    products that are summed go through :func:`pendubot_env._kernels.fma.fma`: fused (one
    rounding) in the kernels, ``a * b + c`` in numpy, which differ by an ulp or so.
    """
    th1, th2, th3, th4, th5, mu1, mu2, fc1, fc2 = coeffs
    u = th3 * c2
    d11 = fma(2.0, u, th1)  # D11 = theta1 + 2 theta3 cos q2 (2u is exact: as th1 + 2u)
    d12 = th2 + u  # D12 = theta2 + theta3 cos q2, D22 = theta2
    # det D = D11 D22 - D12^2 = theta2 (theta1 - theta2) - (theta3 cos q2)^2, without the
    # cancellation of the two products
    inv_det = 1.0 / fma(-u, u, th2 * (th1 - th2))  # one division per evaluation
    # h = C + G + F  (Section II)
    g = th5 * c12
    v = th3 * s2
    h1 = fma(-v, dq2 * fma(2.0, dq1, dq2), fma(th4, c1, g))
    h2 = fma(v, dq1 * dq1, g)
    # F = mu dq + coulomb sign(dq), the sign as a difference of comparisons (a select in the
    # compiled loops, where np.sign is a call that stops them from being vectorised)
    h1 = h1 + fma(mu1, dq1, fc1 * (1.0 * (dq1 > 0.0) - 1.0 * (dq1 < 0.0)))
    h2 = h2 + fma(mu2, dq2, fc2 * (1.0 * (dq2 > 0.0) - 1.0 * (dq2 < 0.0)))
    # D^-1 (tau - h1, -h2) by Cramer's rule
    r1 = tau - h1
    ddq1 = fma(th2, r1, d12 * h2) * inv_det
    ddq2 = -fma(d11, h2, d12 * r1) * inv_det
    return ddq1, ddq2


def mass_matrix(q2: ArrayLike, params: PendubotParams) -> FloatArray:
    """Inertia matrix ``D(q)`` (Section II). It depends on ``q2`` only.

    Parameters
    ----------
    q2 : float or array_like, shape (...)
        Elbow angle, rad.
    params : PendubotParams

    Returns
    -------
    ndarray, shape (..., 2, 2)
        Symmetric positive-definite inertia matrix, kg m^2.
    """
    q2 = as_float_array(q2, "q2")
    th1, th2, th3 = params.theta[:3]
    c2 = np.cos(q2)
    out = np.empty((*q2.shape, 2, 2))
    out[..., 0, 0] = th1 + 2.0 * th3 * c2
    out[..., 0, 1] = out[..., 1, 0] = th2 + th3 * c2
    out[..., 1, 1] = th2
    return out


def coriolis(x: ArrayLike, params: PendubotParams) -> FloatArray:
    """Coriolis and centripetal torques ``C(q, dq)`` (Section II).

    Parameters
    ----------
    x : array_like, shape (..., 4)
        State ``(q1, q2, dq1, dq2)``.
    params : PendubotParams

    Returns
    -------
    ndarray, shape (..., 2)
        ``(C1, C2)`` in N m, with ``C1 = -theta3 sin q2 (2 dq1 dq2 + dq2^2)`` and
        ``C2 = theta3 sin q2 dq1^2``.
    """
    x = as_state(x, "x")
    th3 = params.theta[2]
    s2 = np.sin(x[..., 1])
    dq1, dq2 = x[..., 2], x[..., 3]
    return np.stack([-th3 * s2 * (2.0 * dq1 * dq2 + dq2**2), th3 * s2 * dq1**2], axis=-1)


def gravity(x: ArrayLike, params: PendubotParams) -> FloatArray:
    """Gravity torques ``G(q)`` (Section II); only the angles of ``x`` are used.

    Returns
    -------
    ndarray, shape (..., 2)
        ``(theta4 cos q1 + theta5 cos(q1 + q2), theta5 cos(q1 + q2))`` in N m.
    """
    x = as_state(x, "x")
    th4, th5 = params.theta[3:]
    c12 = np.cos(x[..., 0] + x[..., 1])
    return np.stack([th4 * np.cos(x[..., 0]) + th5 * c12, th5 * c12], axis=-1)


def friction(x: ArrayLike, params: PendubotParams) -> FloatArray:
    """Friction torques ``F(dq)``: viscous (Section II) plus optional Coulomb.

    Returns
    -------
    ndarray, shape (..., 2)
        ``(mu1 dq1 + coulomb1 sign dq1, mu2 dq2 + coulomb2 sign dq2)`` in N m.
    """
    x = as_state(x, "x")
    dq1, dq2 = x[..., 2], x[..., 3]
    return np.stack(
        [
            params.mu1 * dq1 + params.coulomb1 * np.sign(dq1),
            params.mu2 * dq2 + params.coulomb2 * np.sign(dq2),
        ],
        axis=-1,
    )


def forward_dynamics(x: ArrayLike, tau: ArrayLike, params: PendubotParams) -> FloatArray:
    """State derivative ``dx/dt = f(x, tau)`` of the Pendubot (Section II, eq. (1)).

    Parameters
    ----------
    x : array_like, shape (..., 4)
        State ``(q1, q2, dq1, dq2)`` in (rad, rad, rad/s, rad/s).
    tau : float or array_like, shape (...)
        Shoulder torque, N m (not saturated here).
    params : PendubotParams

    Returns
    -------
    ndarray, shape (..., 4)
        ``(dq1, dq2, ddq1, ddq2)``.
    """
    x = as_state(x, "x")
    tau = as_float_array(tau, "tau")
    q1, q2, dq1, dq2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    ddq1, ddq2 = accel_core(
        np.cos(q1), np.cos(q1 + q2), np.sin(q2), np.cos(q2), dq1, dq2, tau, params.coefficients
    )
    return np.stack(np.broadcast_arrays(dq1, dq2, ddq1, ddq2), axis=-1)


def kinetic_energy(x: ArrayLike, params: PendubotParams) -> FloatArray:
    """Kinetic energy ``0.5 dq^T D(q) dq``, J."""
    x = as_state(x, "x")
    D = mass_matrix(x[..., 1], params)
    dq = x[..., 2:]
    return 0.5 * np.einsum("...i,...ij,...j->...", dq, D, dq)


def potential_energy(x: ArrayLike, params: PendubotParams) -> FloatArray:
    """Gravitational potential energy ``theta4 sin q1 + theta5 sin(q1 + q2)``, J.

    Zero when both links are horizontal; its gradient is ``G(q)``.
    """
    x = as_state(x, "x")
    th4, th5 = params.theta[3:]
    return th4 * np.sin(x[..., 0]) + th5 * np.sin(x[..., 0] + x[..., 1])


def energy(x: ArrayLike, params: PendubotParams) -> FloatArray:
    """Total mechanical energy (kinetic + potential), J.

    Along any trajectory, ``dE/dt = dq1 tau - dq^T F(dq)`` (see :func:`power_input`).
    """
    return kinetic_energy(x, params) + potential_energy(x, params)


def power_input(x: ArrayLike, tau: ArrayLike, params: PendubotParams) -> FloatArray:
    """Net mechanical power into the Pendubot, ``dq1 tau - dq . F(dq)``, W.

    This is the time derivative of :func:`energy` along the dynamics (power balance).
    """
    x = as_state(x, "x")
    tau = as_float_array(tau, "tau")
    F = friction(x, params)
    return x[..., 2] * tau - x[..., 2] * F[..., 0] - x[..., 3] * F[..., 1]


def jacobian(x: ArrayLike, tau: ArrayLike, params: PendubotParams) -> tuple[FloatArray, FloatArray]:
    """Analytic Jacobian of :func:`forward_dynamics` at any state and torque.

    .. math::
        A = \\partial f / \\partial x, \\qquad B = \\partial f / \\partial \\tau

    with ``ddq = D^{-1} (e1 tau - h)``, ``h = C + G + F``:
    ``d ddq / d q_j = -D^{-1} (dh/dq_j + dD/dq_j ddq)`` and
    ``d ddq / d dq_j = -D^{-1} dh/d dq_j``.

    Parameters
    ----------
    x : array_like, shape (4,) or (..., 4)
    tau : float or array_like, shape (...)
    params : PendubotParams

    Returns
    -------
    A : ndarray, shape (..., 4, 4)
    B : ndarray, shape (..., 4, 1)

    Notes
    -----
    The Coulomb term ``coulomb_i sign(dq_i)`` is differentiated as 0 (its derivative away
    from ``dq_i = 0``); the Jacobian is not defined at ``dq_i = 0`` when it is non-zero.
    """
    x = as_state(x, "x")
    tau = as_float_array(tau, "tau")
    x, tau = np.broadcast_arrays(x, tau[..., None])
    tau = tau[..., 0]
    _, _, th3, th4, th5 = params.theta
    q1, q2, dq1, dq2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    s1 = np.sin(q1)
    s2, c2 = np.sin(q2), np.cos(q2)
    s12 = np.sin(q1 + q2)

    D = mass_matrix(q2, params)
    Dinv = np.linalg.inv(D)
    f = forward_dynamics(x, tau, params)
    ddq = f[..., 2:]

    shape = q1.shape
    # dh/dq : (..., 2 (row i of h), 2 (q_j))
    dh_dq = np.empty((*shape, 2, 2))
    dh_dq[..., 0, 0] = -th4 * s1 - th5 * s12
    dh_dq[..., 0, 1] = -th3 * c2 * (2.0 * dq1 * dq2 + dq2**2) - th5 * s12
    dh_dq[..., 1, 0] = -th5 * s12
    dh_dq[..., 1, 1] = th3 * c2 * dq1**2 - th5 * s12
    # dD/dq2 ddq (dD/dq1 = 0)
    dD2_ddq = np.stack(
        [-2.0 * th3 * s2 * ddq[..., 0] - th3 * s2 * ddq[..., 1], -th3 * s2 * ddq[..., 0]], axis=-1
    )
    rhs_q = -dh_dq
    rhs_q[..., :, 1] -= dD2_ddq
    # dh/d dq
    dh_ddq = np.empty((*shape, 2, 2))
    dh_ddq[..., 0, 0] = -2.0 * th3 * s2 * dq2 + params.mu1
    dh_ddq[..., 0, 1] = -2.0 * th3 * s2 * (dq1 + dq2)
    dh_ddq[..., 1, 0] = 2.0 * th3 * s2 * dq1
    dh_ddq[..., 1, 1] = params.mu2

    A = np.zeros((*shape, 4, 4))
    A[..., 0, 2] = 1.0
    A[..., 1, 3] = 1.0
    A[..., 2:, :2] = Dinv @ rhs_q
    A[..., 2:, 2:] = -(Dinv @ dh_ddq)
    B = np.zeros((*shape, 4, 1))
    B[..., 2:, 0] = Dinv[..., :, 0]
    return A, B


def equilibria(params: PendubotParams) -> dict[str, FloatArray]:
    """The four unforced equilibria (``tau = 0``, ``dq = 0``, ``G(q) = 0``).

    ``G2 = 0`` needs ``cos(q1 + q2) = 0`` and then ``G1 = 0`` needs ``cos q1 = 0``.

    Returns
    -------
    dict of str to ndarray, shape (4,)
        ``"up-up"`` (pi/2, 0) — the upright operating point of the paper;
        ``"up-down"`` (pi/2, pi); ``"down-up"`` (-pi/2, pi); ``"down-down"`` (-pi/2, 0).
    """
    del params  # the equilibria of G(q) = 0 do not depend on the (positive) parameters
    h = np.pi / 2
    return {
        "up-up": np.array([h, 0.0, 0.0, 0.0]),
        "up-down": np.array([h, np.pi, 0.0, 0.0]),
        "down-up": np.array([-h, np.pi, 0.0, 0.0]),
        "down-down": np.array([-h, 0.0, 0.0, 0.0]),
    }

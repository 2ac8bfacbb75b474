r"""The classical linear output regulator (Francis), on the Jacobian linearisation at upright.

With ``xt = x - x_eq`` the deviation from upright, the linearised plant and exosystem are

.. math::
    \dot{\tilde x} = A \tilde x + B \tau, \qquad \dot w = S w, \qquad
    e = C \tilde x - Q w, \quad C = (0, 1, 0, 0),\ Q = (0, 1).

The regulator equations of Francis (1977), the linear case of the paper's eq. (7),

.. math::
    \Pi S = A \Pi + B \Gamma, \qquad 0 = C \Pi - Q,

give the steady-state manifold ``xt = Pi w`` and the steady-state input ``tau = Gamma w``;
the control law is ``tau = Gamma w + K (xt - Pi w)`` with a stabilising ``K`` (here LQR).
This is the classical baseline the paper sets its design against: it needs the full
steady-state input ``Gamma w``, which the sliding-mode design avoids, and its manifold is
only the first-order approximation of the nonlinear one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pendubot_env.exosystem import exo_matrix
from pendubot_env.model import equilibria, jacobian
from pendubot_env.params import PendubotParams
from pendubot_env.validation import as_float_array, as_state

__all__ = [
    "DEFAULT_LQR_WEIGHTS",
    "LinearRegulatorDesign",
    "design_linear_regulator",
    "linear_regulator_torque",
    "lqr_gain",
    "solve_francis",
]

FloatArray = NDArray[np.float64]

#: LQR weights ``(Q diagonal on (q1, q2, dq1, dq2), R)``. Angles weigh 10 (an error of
#: 0.1 rad costs as much as 0.3 N m of torque), velocities 1; R = 1 per (N m)^2.
DEFAULT_LQR_WEIGHTS: tuple[tuple[float, float, float, float], float] = ((10.0, 10.0, 1.0, 1.0), 1.0)


def solve_francis(
    A: ArrayLike, B: ArrayLike, C: ArrayLike, S: ArrayLike, Q: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Solve the linear regulator (Francis) equations ``Pi S = A Pi + B Gamma``, ``C Pi = Q``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    S : array_like, shape (k, k)
        Exosystem matrix.
    Q : array_like, shape (p, k)
        Reference map, ``r = Q w``.

    Returns
    -------
    Pi : ndarray, shape (n, k)
    Gamma : ndarray, shape (m, k)

    Raises
    ------
    ValueError
        If the shapes do not fit or the equations have no unique solution (an eigenvalue
        of ``S`` is a transmission zero of ``(A, B, C)``).
    """
    A, B, C = as_float_array(A, "A"), as_float_array(B, "B"), as_float_array(C, "C")
    S, Q = as_float_array(S, "S"), as_float_array(Q, "Q")
    n, m, p, k = A.shape[0], B.shape[1], C.shape[0], S.shape[0]
    if A.shape != (n, n) or B.shape != (n, m) or C.shape != (p, n) or S.shape != (k, k):
        raise ValueError("A, B, C, S must have shapes (n,n), (n,m), (p,n), (k,k)")
    if Q.shape != (p, k):
        raise ValueError(f"Q must have shape ({p}, {k}), got {Q.shape}")
    # Column-major vec: vec(Pi S) = (S^T kron I) vec Pi, vec(A Pi) = (I kron A) vec Pi
    In, Ik = np.eye(n), np.eye(k)
    top = np.hstack([np.kron(S.T, In) - np.kron(Ik, A), -np.kron(Ik, B)])
    bottom = np.hstack([np.kron(Ik, C), np.zeros((p * k, m * k))])
    M = np.vstack([top, bottom])
    rhs = np.concatenate([np.zeros(n * k), Q.reshape(-1, order="F")])
    if M.shape[0] != M.shape[1] or np.linalg.matrix_rank(M) < M.shape[1]:
        raise ValueError("the regulator equations have no unique solution")
    sol = np.linalg.solve(M, rhs)
    Pi = sol[: n * k].reshape((n, k), order="F")
    Gamma = sol[n * k :].reshape((m, k), order="F")
    return Pi, Gamma


def lqr_gain(
    params: PendubotParams,
    weights: tuple[tuple[float, float, float, float], float] = DEFAULT_LQR_WEIGHTS,
) -> FloatArray:
    """LQR state-feedback gain ``K`` (shape (4,)) at upright, ``tau = -K xt``.

    ``K = R^-1 B^T X`` with ``X`` the stabilising solution of the continuous algebraic Riccati
    equation (``scipy.linalg.solve_continuous_are``): what ``control.lqr`` computes without
    slycot, the same operations on the same arrays, so the same gain to the bit (tested),
    without importing python-control (scipy.signal, scipy.stats and pyplot come with it).
    """
    from scipy.linalg import solve_continuous_are

    q_diag, r = weights
    qd = as_float_array(q_diag, "weights[0]")
    if qd.shape != (4,) or np.any(qd < 0) or not float(r) > 0:
        raise ValueError("weights must be ((4 non-negative floats), R > 0)")
    A, B = jacobian(equilibria(params)["up-up"], 0.0, params)
    A, B = np.array(A, ndmin=2, dtype=float), np.array(B, ndmin=2, dtype=float)
    Q, R = np.array(np.diag(qd), ndmin=2, dtype=float), np.array([[float(r)]])
    X = solve_continuous_are(A, B, Q, R)
    return np.asarray(np.linalg.solve(R, B.T @ X), dtype=np.float64)[0]


@dataclass(frozen=True)
class LinearRegulatorDesign:
    """``Pi`` (4, 2), ``Gamma`` (2,), ``K`` (4,) of ``tau = Gamma w - K (xt - Pi w)``."""

    Pi: FloatArray
    Gamma: FloatArray
    K: FloatArray


def design_linear_regulator(
    params: PendubotParams,
    alpha: float,
    weights: tuple[tuple[float, float, float, float], float] = DEFAULT_LQR_WEIGHTS,
) -> LinearRegulatorDesign:
    """Francis solution on the Jacobian linearisation at upright plus the LQR gain."""
    A, B = jacobian(equilibria(params)["up-up"], 0.0, params)
    C = np.array([[0.0, 1.0, 0.0, 0.0]])
    Qr = np.array([[0.0, 1.0]])
    Pi, Gamma = solve_francis(A, B, C, exo_matrix(alpha), Qr)
    return LinearRegulatorDesign(Pi=Pi, Gamma=Gamma[0], K=lqr_gain(params, weights))


def linear_regulator_torque(
    x: ArrayLike, w: ArrayLike, design: LinearRegulatorDesign
) -> FloatArray:
    """``tau = Gamma w - K (x - x_eq - Pi w)``, N m (not saturated). Batched over leading axes.

    Parameters
    ----------
    x : array_like, shape (..., 4)
    w : array_like, shape (..., 2)
    design : LinearRegulatorDesign
    """
    x = as_state(x, "x")
    w = as_state(w, "w", size=2)
    xt = x - np.array([np.pi / 2, 0.0, 0.0, 0.0])
    return w @ design.Gamma - (xt - w @ design.Pi.T) @ design.K

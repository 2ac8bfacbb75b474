r"""Gains of the sliding surface (the paper's eqs. (29)-(42)).

The sliding variable is (eqs. (29)-(36))

.. math::
    z_2 = x'_2 - \pi'_2,\quad z_4 = (x'_4 - \pi'_4) + k_2 z_2,\quad
    z_1 = x'_1 - \pi'_1,\quad z_3 = x'_3 - \pi'_3,\quad
    \sigma = z_4 + k_1 z_1 + k_3 z_3 .

On ``sigma = 0`` the motion of ``zeta = (z2, z1, z3)`` is eq. (38); its Jacobian linearisation
at ``x_eq = (pi/2, 0, 0, 0)``, ``w = 0`` is eq. (39) and, with ``z4 = -k1 z1 - k3 z3``
(eq. (40)), the closed-loop matrix is eq. (42). Since ``z4 = e4 + k2 z2`` with
``e4 = x'4 - pi'4``, eq. (42) is ``A0 - B0 K`` for the linearisation ``(A0, B0)`` with the
*velocity error* ``e4`` as the input and ``K = (k2, k1, k3)``: a single-input pole placement,
so the three gains are unique for a pole set (Ackermann's formula, ``control.acker``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.regular_form import c_ratio
from pendubot_env.model import jacobian
from pendubot_env.params import PendubotParams

__all__ = [
    "GAIN_NAMES",
    "PAPER_GAINS",
    "PAPER_POLES",
    "SlidingGains",
    "compute_gains",
    "make_gains",
    "sliding_closed_loop_matrix",
    "sliding_linearisation",
]

FloatArray = NDArray[np.float64]

#: Names accepted by :func:`make_gains`.
GAIN_NAMES = ("paper", "computed")

#: The poles the paper places (Section V).
PAPER_POLES = (-5.0, -5.0, -5.0)


@dataclass(frozen=True)
class SlidingGains:
    """Gains ``(k1, k2, k3)`` of the sliding variable, eqs. (30) and (36).

    Parameters
    ----------
    k1, k2, k3 : float
        ``k1`` multiplies ``z1`` (rad/s per rad), ``k2`` is the tracking-error gain of
        eq. (30) (1/s) and ``k3`` multiplies ``z3`` (dimensionless). Finite; the paper takes
        all three positive, which any pole set in the open left half plane gives here.
    """

    k1: float
    k2: float
    k3: float

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "k3"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise TypeError(f"{name} must be a real number, got {type(v).__name__}")
            v = float(v)
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v}")
            object.__setattr__(self, name, v)

    def as_dict(self) -> dict[str, float]:
        """``{"k1": ..., "k2": ..., "k3": ...}``."""
        return {"k1": self.k1, "k2": self.k2, "k3": self.k3}


#: The gains printed in the paper's Section V for the poles (-5, -5, -5).
PAPER_GAINS = SlidingGains(k1=45.131, k2=39.517, k3=9.5627)


def sliding_linearisation(params: PendubotParams | None = None) -> tuple[FloatArray, FloatArray]:
    r"""Linearisation of the sliding-mode dynamics (38) at ``x_eq``, ``w = 0`` (eq. (39)).

    Obtained from the model's Jacobian :func:`pendubot_env.model.jacobian` at the upright
    equilibrium, transformed to regular coordinates with ``T = d x'/d x`` and reordered to
    ``zeta = (z2, z1, z3)`` with input ``e4 = x'4 - pi'4``:

    .. math::
        \dot\zeta = A_0 \zeta + B_0 e_4,\qquad
        A_0 = \begin{pmatrix} 0 & 0 & 0 \\ 0 & 0 & 1 \\ a & a & 0 \end{pmatrix},\quad
        B_0 = \begin{pmatrix} 1 \\ -c_0 \\ -\mu_2 / D_{21} \end{pmatrix}

    with ``a = theta5 / D21(0)`` and ``c0 = D22 / D21(0)`` for the frictionless model.

    Returns
    -------
    A0 : ndarray, shape (3, 3)
    B0 : ndarray, shape (3, 1)

    Notes
    -----
    At ``w = 0`` the manifold passes through ``x_eq`` and eqs. (21)-(23) cancel the
    ``pi'``-terms to first order, so the linearisation in ``z`` is that of the regular form
    in ``x'`` (the paper's ``phi_2, phi_3`` collect the rest).
    """
    if params is None:
        params = PendubotParams()
    if not isinstance(params, PendubotParams):
        raise TypeError(f"params must be a PendubotParams or None, got {type(params).__name__}")
    x_eq = np.array([0.5 * math.pi, 0.0, 0.0, 0.0])
    A, B = jacobian(x_eq, 0.0, params)
    T = np.eye(4)
    T[2, 3] = float(c_ratio(0.0, params))  # d x'3 / d dq2 (the c'(q2) dq2 term is 0 at dq2 = 0)
    Ar = T @ A @ np.linalg.inv(T)
    Br = T @ B
    if abs(Br[2, 0]) > 1e-9 * np.abs(Br).max():
        raise RuntimeError("regular form failed: x'3 depends on the torque")  # pragma: no cover
    order = [1, 0, 2]  # (x'2, x'1, x'3) = (z2, z1, z3) to first order
    return Ar[np.ix_(order, order)], Ar[np.ix_(order, [3])]


def sliding_closed_loop_matrix(
    gains: SlidingGains, params: PendubotParams | None = None
) -> FloatArray:
    """The matrix ``A`` of eq. (42): linear sliding dynamics of ``(z2, z1, z3)`` on sigma = 0."""
    if not isinstance(gains, SlidingGains):
        raise TypeError(f"gains must be a SlidingGains, got {type(gains).__name__}")
    A0, B0 = sliding_linearisation(params)
    K = np.array([[gains.k2, gains.k1, gains.k3]])
    return A0 - B0 @ K


def compute_gains(
    poles: Sequence[float] = PAPER_POLES, params: PendubotParams | None = None
) -> SlidingGains:
    """Gains that place the eigenvalues of eq. (42) at ``poles`` (Ackermann, ``control.acker``).

    Parameters
    ----------
    poles : sequence of 3 floats (or complex, in conjugate pairs)
        Desired eigenvalues of the linearised sliding dynamics, 1/s. Repeated poles are
        allowed (Ackermann's formula; ``scipy.signal.place_poles`` refuses a multiplicity
        above rank B = 1).
    params : PendubotParams, optional
        Nominal model (default: the paper's).

    Returns
    -------
    SlidingGains

    Raises
    ------
    ValueError
        If ``poles`` does not hold three finite values, or a complex pole lacks its conjugate.
    """
    try:
        p = np.asarray(poles, dtype=np.complex128).ravel()
    except (TypeError, ValueError):
        raise TypeError("poles must be a sequence of three numbers") from None
    if p.shape != (3,):
        raise ValueError(f"poles must hold exactly 3 values, got {p.shape[0]}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"poles must be finite, got {poles}")
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj())):
        raise ValueError(f"complex poles must come in conjugate pairs, got {poles}")
    import control  # here: its import (scipy.signal, scipy.stats, pyplot) is most of a second

    A0, B0 = sliding_linearisation(params)
    K = np.asarray(control.acker(A0, B0, p), dtype=np.float64).ravel()
    return SlidingGains(k1=float(K[1]), k2=float(K[0]), k3=float(K[2]))


def make_gains(
    name: str,
    params: PendubotParams | None = None,
    poles: Sequence[float] = PAPER_POLES,
) -> SlidingGains:
    """``"paper"`` -> :data:`PAPER_GAINS`; ``"computed"`` -> :func:`compute_gains`."""
    if not isinstance(name, str):
        raise TypeError(f"gains name must be a str, got {type(name).__name__}")
    if name == "paper":
        return PAPER_GAINS
    if name == "computed":
        return compute_gains(poles, params)
    raise ValueError(f"gains must be one of {GAIN_NAMES}, got {name!r}")

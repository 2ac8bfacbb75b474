r"""The exosystem that generates the reference (the paper's Section III, eq. (5)).

.. math::
    \dot w = S w, \qquad S = \begin{pmatrix} 0 & \alpha \\ -\alpha & 0 \end{pmatrix},
    \qquad r(w) = w_2

Its flow is a rotation, so it is propagated exactly in closed form,
``w(t) = expm(S t) w(0)`` with ``expm(S t) = [[cos at, sin at], [-sin at, cos at]]``.
With ``w(0) = A (sin phi, cos phi)`` the reference is ``r(t) = A cos(alpha t + phi)``;
the paper's figure starts at the peak, ``w(0) = (0, 1)`` (``phi = 0``, ``A = 1``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pendubot_env.validation import as_float_array, as_state, check_positive

__all__ = [
    "exo_initial_state",
    "exo_matrix",
    "exo_propagate",
    "exo_transition",
    "reference",
    "reference_derivatives",
]


def exo_matrix(alpha: float) -> NDArray[np.float64]:
    """The exosystem matrix ``S = [[0, alpha], [-alpha, 0]]`` (Section III)."""
    a = check_positive(alpha, "alpha")
    return np.array([[0.0, a], [-a, 0.0]])


def exo_transition(alpha: float, t: float) -> NDArray[np.float64]:
    """State-transition matrix ``expm(S t)``, a rotation by ``-alpha t``."""
    a = check_positive(alpha, "alpha")
    ct, st = np.cos(a * t), np.sin(a * t)
    return np.array([[ct, st], [-st, ct]])


def exo_propagate(w: ArrayLike, alpha: float, t: ArrayLike) -> NDArray[np.float64]:
    """Exact exosystem state after time ``t``: ``w(t) = expm(S t) w``.

    Parameters
    ----------
    w : array_like, shape (..., 2)
        Exosystem state at time 0.
    alpha : float
        Frequency, rad/s (> 0).
    t : float or array_like, shape (...)
        Elapsed time(s), s. Broadcast against the leading dimensions of ``w``.

    Returns
    -------
    ndarray, shape (..., 2)
    """
    w = as_state(w, "w", size=2)
    a = check_positive(alpha, "alpha")
    t = as_float_array(t, "t")
    ct, st = np.cos(a * t), np.sin(a * t)
    return np.stack([ct * w[..., 0] + st * w[..., 1], -st * w[..., 0] + ct * w[..., 1]], axis=-1)


def exo_initial_state(amplitude: float, phase: ArrayLike) -> NDArray[np.float64]:
    """``w(0) = A (sin phase, cos phase)``, so that ``r(t) = A cos(alpha t + phase)``."""
    amp = check_positive(amplitude, "amplitude")
    phase = as_float_array(phase, "phase")
    return np.stack([amp * np.sin(phase), amp * np.cos(phase)], axis=-1)


def reference(w: ArrayLike) -> NDArray[np.float64]:
    """The reference ``r(w) = w2`` (Section III), rad."""
    return as_state(w, "w", size=2)[..., 1]


def reference_derivatives(w: ArrayLike, alpha: float) -> tuple[NDArray[np.float64], ...]:
    """``(r, dr/dt, d2r/dt2) = (w2, -alpha w1, -alpha^2 w2)`` along the exosystem."""
    w = as_state(w, "w", size=2)
    a = check_positive(alpha, "alpha")
    return w[..., 1], -a * w[..., 0], -(a**2) * w[..., 1]

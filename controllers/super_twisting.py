r"""Sliding surface and sliding-mode laws: super-twisting (eqs. (9)-(10)) and first-order.

The sliding variable (eq. (36)) is computed by :class:`SlidingSurface` from the state, the
exosystem state, a zero-output manifold and the gains. Its dynamics are affine in the torque,

.. math::
    \dot\sigma = a(x, w) + g(x)\,\tau,\qquad g = g_4(q_2) < 0,

(``sigma`` contains ``dq2`` with coefficient 1 and no other torque-driven term), which the
implicit discretisation uses as its one-step prediction.

The laws are pure, vectorised functions of ``sigma`` (shape ``(...)``) and the integral
``u1`` (same shape); the torque is in N m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.gains import SlidingGains
from controllers.manifold import ZeroOutputManifold
from controllers.regular_form import g4, regular_drift_unchecked, to_regular_unchecked
from pendubot_env.params import PendubotParams
from pendubot_env.validation import (
    as_float_array,
    as_state_and_exo,
    check_positive,
    check_real,
)

__all__ = [
    "DISCRETISATIONS",
    "EXPLICIT_BATCH_CONSTANTS",
    "GainConditions",
    "SlidingSurface",
    "SuperTwistingGains",
    "first_order_smc",
    "g4_bounds",
    "st_explicit_unchecked",
    "st_implicit_unchecked",
    "super_twisting_explicit",
    "super_twisting_explicit_batch",
    "super_twisting_gain_conditions",
    "super_twisting_implicit",
]

FloatArray = NDArray[np.float64]

#: Discretisations of the super-twisting law offered by :func:`super_twisting_explicit` and
#: :func:`super_twisting_implicit`.
DISCRETISATIONS = ("explicit", "implicit")


@dataclass(frozen=True)
class SuperTwistingGains:
    """Gains of the super-twisting law (eqs. (9)-(10)), N m / rad^(1/2) and N m / s.

    Parameters
    ----------
    M1, M2 : float
        Non-zero, of the same sign. Default: the paper's simulation values ``M1 = -1``,
        ``M2 = -1.5`` (Section V).

    Notes
    -----
    Eq. (10) is printed with ``M1, M2 > 0``, which holds for a positive input gain. Here
    ``d sigma / d tau = g4 < 0`` (see :func:`controllers.regular_form.g4`), so the gains must
    be negative for ``sigma = 0`` to attract; the paper's Section V uses negative values.
    """

    M1: float = -1.0
    M2: float = -1.5

    def __post_init__(self) -> None:
        m1 = check_real(self.M1, "M1")
        m2 = check_real(self.M2, "M2")
        if m1 == 0.0 or m2 == 0.0 or (m1 > 0.0) != (m2 > 0.0):
            raise ValueError(f"M1 and M2 must be non-zero and of the same sign, got {m1}, {m2}")
        object.__setattr__(self, "M1", m1)
        object.__setattr__(self, "M2", m2)


@dataclass(frozen=True, eq=False)
class SlidingSurface:
    r"""The sliding variable of eq. (36) for a manifold and a set of gains.

    Parameters
    ----------
    manifold : ZeroOutputManifold
        Its ``params`` are the nominal model used for the regular form.
    gains : SlidingGains
    """

    manifold: ZeroOutputManifold
    gains: SlidingGains

    def __post_init__(self) -> None:
        if not isinstance(self.manifold, ZeroOutputManifold):
            raise TypeError(
                f"manifold must be a ZeroOutputManifold, got {type(self.manifold).__name__}"
            )
        if not isinstance(self.gains, SlidingGains):
            raise TypeError(f"gains must be a SlidingGains, got {type(self.gains).__name__}")

    @property
    def params(self) -> PendubotParams:
        """The nominal model (the manifold's)."""
        return self.manifold.params

    def errors(self, x: ArrayLike, w: ArrayLike) -> FloatArray:
        r"""``z = (z1, z2, z3, z4)`` of eqs. (29), (31), (33), (34).

        Parameters
        ----------
        x : array_like, shape (4,) or (N, 4)
            Plant state ``(q1, q2, dq1, dq2)``.
        w : array_like, shape (2,) or (N, 2)
            Exosystem state; broadcast against ``x``.

        Returns
        -------
        ndarray, shape (..., 4)
        """
        e, _, _ = self._errors_and_rates(x, w, rates=False)
        k2 = self.gains.k2
        return np.stack([e[..., 0], e[..., 1], e[..., 2], e[..., 3] + k2 * e[..., 1]], axis=-1)

    def sigma(self, x: ArrayLike, w: ArrayLike) -> FloatArray:
        r"""``sigma = z4 + k1 z1 + k3 z3`` (eq. (36)); shape ``(...)``."""
        e, _, _ = self._errors_and_rates(x, w, rates=False)
        return self._combine(e)

    def sigma_dynamics(
        self, x: ArrayLike, w: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        r"""``(sigma, a, g)`` with ``d sigma / dt = a + g tau`` along the nominal model (eq. (37)).

        ``a`` (1/s^2 units of ``sigma`` per second) is the drift at zero torque, ``g = g4(q2)``.
        """
        e, de, g = self._errors_and_rates(x, w, rates=True)
        return self._combine(e), self._combine(de), g

    # ------------------------------------------------------------------ helpers
    def _combine(self, e: FloatArray) -> FloatArray:
        k = self.gains
        return np.asarray(e[..., 3] + k.k2 * e[..., 1] + k.k1 * e[..., 0] + k.k3 * e[..., 2])

    def _errors_and_rates(
        self, x: ArrayLike, w: ArrayLike, *, rates: bool
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        x, w = as_state_and_exo(x, w)
        xr = to_regular_unchecked(x, self.params)
        pi, dpi = self.manifold.evaluate_unchecked(w)
        e = xr - pi
        if not rates:
            return e, e, e
        f, g = regular_drift_unchecked(xr, self.params)
        return e, f - dpi, g


def super_twisting_explicit(
    sigma: ArrayLike,
    u1: ArrayLike,
    dt: float,
    gains: SuperTwistingGains,
    tau_max: float,
) -> tuple[FloatArray, FloatArray]:
    r"""One sample of the super-twisting law, explicit (forward-Euler) discretisation.

    .. math::
        \tau_k = \operatorname{sat}\!\left(-M_1 |\sigma_k|^{1/2}\operatorname{sign}\sigma_k
        + u_{1,k}\right),\qquad
        u_{1,k+1} = \operatorname{clip}\!\left(u_{1,k} - M_2 \operatorname{sign}(\sigma_k)\,dt,
        \; \pm\tau_{max}\right)

    (eqs. (9)-(10), sampled once per control period, torque held over the period).

    Parameters
    ----------
    sigma : array_like, shape (...)
        Sliding variable at the sample.
    u1 : array_like, shape (...)
        Integral term, N m.
    dt : float
        Control period, s (> 0).
    gains : SuperTwistingGains
    tau_max : float
        Torque limit, N m (> 0).

    Returns
    -------
    tau : ndarray
        Saturated torque, N m.
    u1_next : ndarray
        Integral at the next sample.

    Notes
    -----
    Anti-windup: the integral is clamped to ``[-tau_max, tau_max]`` (it is the part of the
    torque that compensates the drift, which the actuator cannot exceed), so it cannot wind
    up while the torque saturates. The accuracy of this scheme is ``sigma = O(dt^2)``, with
    a band that grows with the effective gain ``|g4| |M1|`` (about 84 ``|M1|`` near upright).
    """
    sigma = as_float_array(sigma, "sigma")
    u1 = as_float_array(u1, "u1")
    dt = check_positive(dt, "dt")
    tau_max = check_positive(tau_max, "tau_max")
    _check_st(gains)
    return st_explicit_unchecked(sigma, u1, dt, gains.M1, gains.M2, tau_max)


def st_explicit_unchecked(
    sigma: FloatArray, u1: FloatArray, dt: float, M1: float, M2: float, tau_max: float
) -> tuple[FloatArray, FloatArray]:
    """:func:`super_twisting_explicit` without the argument checks."""
    s = np.sign(sigma)
    tau = -M1 * np.sqrt(np.abs(sigma)) * s + u1
    u1_next = np.clip(u1 - M2 * s * dt, -tau_max, tau_max)
    return np.clip(tau, -tau_max, tau_max), u1_next


#: The order of :func:`super_twisting_explicit_batch`'s ``constants``.
EXPLICIT_BATCH_CONSTANTS = ("theta2", "theta3", "alpha", "k1", "k2", "k3", "dt", "M1", "M2",
                            "tau_max")  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def super_twisting_explicit_batch(
    obs: NDArray[np.floating[Any]],
    u1: NDArray[np.float64],
    c0: NDArray[np.float64],
    c1: NDArray[np.float64],
    constants: NDArray[np.float64],
    action: NDArray[np.float32],
) -> None:
    r"""Compiled :meth:`SlidingSurface.sigma` and :func:`super_twisting_explicit` for a batch.

    The same equations as the numpy path, row by row: the regular form (eq. (14)),
    ``x'_3 = dq1 + c(q2) dq2``; the manifold ``pi'(w)`` (eqs. (21)-(24)) from the
    coefficients ``c0`` of ``pi'_1`` and ``c1`` of ``L_s pi'_1`` (``C[i, j]`` multiplies
    ``w1**i w2**j``); ``sigma = e4 + k2 e2 + k1 e1 + k3 e3`` (eq. (36)); then one explicit
    super-twisting sample (eqs. (9)-(10)). Rounding differs from the numpy path at the ulp
    level only (another order of the polynomial sums).

    Parameters
    ----------
    obs : ndarray of float32 or float64, shape (N, 6+)
        ``(q1, q2, dq1, dq2, w1, w2, ...)``.
    u1 : ndarray, shape (N,)
        Super-twisting integral, N m; replaced by its next value.
    c0, c1 : ndarray, shape (n, n)
        The manifold's polynomial coefficients.
    constants : ndarray, shape (10,)
        ``(theta2, theta3, alpha, k1, k2, k3, dt, M1, M2, tau_max)``
        (:data:`EXPLICIT_BATCH_CONSTANTS`).
    action : ndarray of float32, shape (N, 1)
        Out: ``tau / tau_max`` in [-1, 1].
    """
    th2, th3, alpha, k1, k2, k3 = (
        constants[0], constants[1], constants[2], constants[3], constants[4], constants[5],
    )  # fmt: skip
    dt, M1, M2, tau_max = constants[6], constants[7], constants[8], constants[9]
    n1 = c0.shape[0]
    for r in range(obs.shape[0]):
        q1, q2 = float(obs[r, 0]), float(obs[r, 1])
        dq1, dq2 = float(obs[r, 2]), float(obs[r, 3])
        w1, w2 = float(obs[r, 4]), float(obs[r, 5])
        xr3 = dq1 + th2 / (th2 + th3 * math.cos(q2)) * dq2
        pi1 = 0.0
        l1 = 0.0
        p1 = 1.0
        for i in range(n1):
            a0 = 0.0
            a1 = 0.0
            p2 = 1.0
            for j in range(n1 - i):
                a0 += c0[i, j] * p2
                a1 += c1[i, j] * p2
                p2 *= w2
            pi1 += a0 * p1
            l1 += a1 * p1
            p1 *= w1
        pi4 = -alpha * w1
        pi3 = l1 + th2 / (th2 + th3 * math.cos(w2)) * pi4
        sigma = (dq2 - pi4) + k2 * (q2 - w2) + k1 * (q1 - pi1) + k3 * (xr3 - pi3)
        sg = 1.0 if sigma > 0.0 else (-1.0 if sigma < 0.0 else 0.0)
        u = u1[r]
        tau = -M1 * math.sqrt(abs(sigma)) * sg + u
        u1[r] = min(max(u - M2 * sg * dt, -tau_max), tau_max)
        tau = min(max(tau, -tau_max), tau_max)
        action[r, 0] = min(max(tau / tau_max, -1.0), 1.0)


def super_twisting_implicit(
    sigma: ArrayLike,
    drift: ArrayLike,
    gain: ArrayLike,
    u1: ArrayLike,
    dt: float,
    gains: SuperTwistingGains,
    tau_max: float,
) -> tuple[FloatArray, FloatArray]:
    r"""One sample of the super-twisting law, implicit (backward-Euler) discretisation.

    The scheme of Brogliato, Polyakov and Efimov (*The implicit discretization of the
    super-twisting sliding-mode control algorithm*, IEEE TAC 65(8), 2020), applied to the
    nominal one-step prediction of ``sigma``. With ``d sigma/dt = a + g tau`` (a and g from
    the nominal model at the sample), the torque held over ``[t_k, t_k + h]`` is chosen so
    that the predicted ``sigma_{k+1}`` and the integral satisfy the implicit equations

    .. math::
        \sigma_{k+1} = \sigma_k + h\,(a + g\,\tau_k),\qquad
        \tau_k = -M_1 |\sigma_{k+1}|^{1/2}\operatorname{sign}\sigma_{k+1} + u_{1,k+1},\qquad
        u_{1,k+1} = u_{1,k} - h M_2\,\lambda_k,\quad \lambda_k \in \operatorname{Sgn}(\sigma_{k+1})

    with the set-valued sign. With ``K1 = g M1 > 0``, ``K2 = g M2 > 0`` and
    ``xi = sigma_k + h (a + g u_{1,k})`` this is
    ``sigma_{k+1} + h K1 |sigma_{k+1}|^{1/2} sign(sigma_{k+1}) + h^2 K2 lambda = xi``, whose
    unique solution is, in closed form (a quadratic in ``r = |sigma_{k+1}|^{1/2}``):

    * ``|xi| <= h^2 K2``: ``sigma_{k+1} = 0``, ``lambda = xi / (h^2 K2)``;
    * otherwise ``sigma_{k+1} = sign(xi) r^2`` with
      ``r = (-h K1 + sqrt(h^2 K1^2 + 4 (|xi| - h^2 K2))) / 2`` and ``lambda = sign(xi)``.

    Parameters
    ----------
    sigma, drift, gain, u1 : array_like, shape (...)
        ``sigma_k``, ``a``, ``g`` (see :meth:`SlidingSurface.sigma_dynamics`) and the integral
        (N m).
    dt, gains, tau_max
        As in :func:`super_twisting_explicit`.

    Returns
    -------
    tau, u1_next : ndarray
        Saturated torque (N m) and the integral at the next sample.

    Notes
    -----
    The prediction uses the controller's nominal model (drift and input gain); the plant's
    mismatch enters as an unmodelled disturbance, which, as with any one-step implicit
    scheme, leaves a ``sigma`` offset of order ``h`` times the mismatch in ``d sigma/dt``.
    ``K1`` and ``K2`` are floored at a tiny positive value should the state leave the region
    where ``g M1 > 0``. The same anti-windup clamp as the explicit scheme is applied to
    ``u1`` and the torque is saturated after the implicit solve.
    """
    sigma = as_float_array(sigma, "sigma")
    a = as_float_array(drift, "drift")
    g = as_float_array(gain, "gain")
    u1 = as_float_array(u1, "u1")
    h = check_positive(dt, "dt")
    tau_max = check_positive(tau_max, "tau_max")
    _check_st(gains)
    return st_implicit_unchecked(sigma, a, g, u1, h, gains.M1, gains.M2, tau_max)


def st_implicit_unchecked(
    sigma: FloatArray,
    a: FloatArray,
    g: FloatArray,
    u1: FloatArray,
    h: float,
    M1: float,
    M2: float,
    tau_max: float,
) -> tuple[FloatArray, FloatArray]:
    """:func:`super_twisting_implicit` without the argument checks."""
    tiny = 1e-12
    k1 = np.maximum(g * M1, tiny)
    k2 = np.maximum(g * M2, tiny)
    xi = sigma + h * (a + g * u1)
    thr = h * h * k2
    axi = np.abs(xi)
    inside = axi <= thr
    r = 0.5 * (-h * k1 + np.sqrt(h * h * k1 * k1 + 4.0 * np.maximum(axi - thr, 0.0)))
    s_next = np.where(inside, 0.0, np.sign(xi) * r * r)
    lam = np.where(inside, xi / thr, np.sign(xi))
    u1_next = u1 - h * M2 * lam
    tau = -M1 * np.sqrt(np.abs(s_next)) * np.sign(s_next) + u1_next
    return np.clip(tau, -tau_max, tau_max), np.clip(u1_next, -tau_max, tau_max)


def first_order_smc(sigma: ArrayLike, K: float, tau_max: float) -> FloatArray:
    r"""The first-order (discontinuous) law of the paper's reference [4]: ``tau = -K sign(sigma)``.

    Parameters
    ----------
    sigma : array_like, shape (...)
    K : float
        Switching gain, N m; negative for this plant (``g4 < 0``), like ``M1, M2``.
    tau_max : float
        Torque limit, N m; the result is saturated at it.

    Returns
    -------
    ndarray
        Torque, N m.
    """
    sigma = as_float_array(sigma, "sigma")
    k = check_real(K, "K")
    if k == 0.0:
        raise ValueError("K must be non-zero")
    tau_max = check_positive(tau_max, "tau_max")
    return np.asarray(np.clip(-k * np.sign(sigma), -tau_max, tau_max))


def _check_st(gains: object) -> None:
    if not isinstance(gains, SuperTwistingGains):
        raise TypeError(f"gains must be a SuperTwistingGains, got {type(gains).__name__}")


# ----------------------------------------------------------------- gain conditions
def g4_bounds(
    params: PendubotParams | None = None, q2_max: float = 0.5 * math.pi
) -> tuple[float, float]:
    """``(min |g4|, max |g4|)`` over ``|q2| <= q2_max`` (eq. (3)'s admissible region), 1/(kg m^2).

    ``|g4|`` decreases monotonically in ``|q2|`` on ``[0, pi/2]``: the extremes are at
    ``q2 = 0`` and ``q2 = q2_max``.
    """
    if params is None:
        params = PendubotParams()
    q2_max = check_positive(q2_max, "q2_max")
    if q2_max > 0.5 * math.pi:
        raise ValueError(f"q2_max must be in (0, pi/2], got {q2_max}")
    q = np.linspace(0.0, q2_max, 2001)
    v = np.abs(g4(q, params))
    return float(v.min()), float(v.max())


@dataclass(frozen=True)
class GainConditions:
    """Result of :func:`super_twisting_gain_conditions`.

    Attributes
    ----------
    k1, k2 : float
        Effective gains ``g_min |M1|``, ``g_min |M2|`` in the units of ``sigma``.
    k1_min, k2_min : float
        Their lower bounds (``inf`` if ``k1 <= 2 delta``).
    satisfied : bool
    """

    k1: float
    k2: float
    k1_min: float
    k2_min: float
    satisfied: bool


def super_twisting_gain_conditions(
    gains: SuperTwistingGains, g_min: float, delta: float
) -> GainConditions:
    r"""Sufficient conditions of Section IV-C (from Moreno & Osorio, CDC 2008, ref. [11]).

    With the closed loop written as ``d sigma/dt = -k1 |sigma|^(1/2) sign(sigma) + v + rho``,
    ``dv/dt = -k2 sign(sigma)``, ``k_i = g_min |M_i|``, and a perturbation bounded by
    ``|rho| <= delta |sigma|^(1/2)``, finite-time convergence to ``sigma = 0`` holds if

    .. math::
        k_1 > 2\delta,\qquad k_2 > k_1 \frac{5\delta k_1 + 4\delta^2}{2(k_1 - 2\delta)} .

    Parameters
    ----------
    gains : SuperTwistingGains
    g_min : float
        Lower bound of ``|g4|`` on the admissible region (:func:`g4_bounds`), > 0.
    delta : float
        Perturbation bound, >= 0.

    Notes
    -----
    The OCR of these conditions is garbled ("M1 > 95/50", "M2 > M1 ... 5 M1 delta + 4 delta^2
    / 2 (M1 - 2 delta)"); this is the form of Moreno & Osorio's theorem that it matches, with
    the input gain's lower bound folded into the effective gains. It is a sufficient check,
    not a design rule: the paper's ``M1 = -1``, ``M2 = -1.5`` are far from it for the true
    drift (which is not of the ``delta |sigma|^(1/2)`` class), yet the loop converges.
    """
    _check_st(gains)
    g_min = check_positive(g_min, "g_min")
    delta = check_positive(delta, "delta", strict=False)
    k1 = g_min * abs(gains.M1)
    k2 = g_min * abs(gains.M2)
    k1_min = 2.0 * delta
    if k1 > k1_min:
        k2_min = k1 * (5.0 * delta * k1 + 4.0 * delta**2) / (2.0 * (k1 - 2.0 * delta))
    else:
        k2_min = math.inf
    return GainConditions(k1, k2, k1_min, k2_min, bool(k1 > k1_min and k2 > k2_min))

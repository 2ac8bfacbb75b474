r"""The zero-output manifold ``pi'(w)`` of the regulator (the paper's eqs. (21)-(27)).

In regular coordinates (see :mod:`controllers.regular_form`) the manifold is

.. math::
    \pi'_2 = w_2 \;(24),\qquad \pi'_4 = L_s \pi'_2 = -\alpha w_1 \;(21),\qquad
    \pi'_3 = L_s \pi'_1 + c(w_2)\,\pi'_4 \;(22),

    L_s \pi'_3 = f_3(\pi'(w)) \;(23),

with ``L_s = alpha (w2 d/dw1 - w1 d/dw2)`` the derivative along the exosystem
``dw/dt = s(w) = (alpha w2, -alpha w1)``. Only ``pi'_1`` is free; three versions are provided,
all polynomials in ``w`` (so eqs. (21)-(22) hold exactly by construction):

* ``"paper"`` — the cubic of eq. (25) with the coefficients printed in Section V;
* ``"constraint"`` — the steady-state constraint (27), ``pi'_1 = pi/2 - w2`` (link 2 vertical);
* ``"computed"`` — the package's own solution of eq. (23): a polynomial of any order whose
  Taylor coefficients at ``w = 0`` are computed from the model for any parameters and ``alpha``
  (:func:`computed_manifold`).

Polynomials are stored as arrays ``C`` of shape ``(n + 1, n + 1)`` with ``C[i, j]`` the
coefficient of ``w1**i * w2**j`` (entries with ``i + j > n`` are zero).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.regular_form import regular_drift
from pendubot_env.params import PendubotParams
from pendubot_env.validation import as_state, check_int, check_positive

__all__ = [
    "MANIFOLD_NAMES",
    "PAPER_ALPHA",
    "PAPER_COEFFICIENTS",
    "PAPER_MONOMIALS",
    "ZeroOutputManifold",
    "computed_manifold",
    "constraint_manifold",
    "make_manifold",
    "paper_manifold",
    "regulator_residual",
]

FloatArray = NDArray[np.float64]

#: Names accepted by :func:`make_manifold`.
MANIFOLD_NAMES = ("paper", "constraint", "computed")

#: The exosystem frequency for which the paper computed its coefficients (Section V), rad/s.
PAPER_ALPHA = 0.3

#: Exponents ``(i, j)`` of ``w1**i w2**j`` for the paper's ``a0 ... a9`` (eq. (25)).
PAPER_MONOMIALS: tuple[tuple[int, int], ...] = (
    (0, 0),
    (1, 0),
    (0, 1),
    (2, 0),
    (1, 1),
    (0, 2),
    (3, 0),
    (2, 1),
    (1, 2),
    (0, 3),
)

#: The paper's ``a0 ... a9`` (Section V), in the order of :data:`PAPER_MONOMIALS`.
PAPER_COEFFICIENTS: tuple[float, ...] = (
    1.5708,
    -2.5675e-4,
    -0.99828,
    9.0455e-7,
    1.7821e-8,
    1.128e-4,
    -1.9783e-5,
    2.7605e-3,
    -2.4734e-7,
    -8.9727e-4,
)


# --------------------------------------------------------------------------------------
# Truncated bivariate polynomial algebra (degree <= n), used to solve eq. (23) order by order.
# --------------------------------------------------------------------------------------
def _empty(n: int) -> FloatArray:
    return np.zeros((n + 1, n + 1))


def _truncate(c: FloatArray) -> FloatArray:
    n = c.shape[0] - 1
    i, j = np.indices(c.shape)
    return np.where(i + j <= n, c, 0.0)


def _mul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Product of two polynomials, truncated to total degree n."""
    n = a.shape[0] - 1
    out = _empty(n)
    for i, j in zip(*np.nonzero(a), strict=True):
        d = n - i - j
        if d < 0:
            continue
        # b's terms of degree <= d, shifted by (i, j)
        sub = _truncate_to(b, d)
        out[i : i + d + 1, j : j + d + 1] += a[i, j] * sub
    return out


def _truncate_to(b: FloatArray, d: int) -> FloatArray:
    sub = np.array(b[: d + 1, : d + 1], copy=True)
    i, j = np.indices(sub.shape)
    sub[i + j > d] = 0.0
    return sub


def _lie(c: FloatArray, alpha: float) -> FloatArray:
    """``L_s p = alpha (w2 dp/dw1 - w1 dp/dw2)`` (degree preserving)."""
    n = c.shape[0] - 1
    out = _empty(n)
    i, j = np.indices(c.shape)
    # w2 * d/dw1 : w1^i w2^j -> i w1^(i-1) w2^(j+1)
    out[:-1, 1:] += (i * c)[1:, :-1]
    # -w1 * d/dw2 : w1^i w2^j -> -j w1^(i+1) w2^(j-1)
    out[1:, :-1] -= (j * c)[:-1, 1:]
    return _truncate(alpha * out)


def _series(u: FloatArray, coeffs: list[float]) -> FloatArray:
    """``sum_k coeffs[k] u^k`` for ``u`` with zero constant term (truncated)."""
    n = u.shape[0] - 1
    out = _empty(n)
    power = _empty(n)
    power[0, 0] = 1.0
    for k, ck in enumerate(coeffs):
        if k > 0:
            power = _mul(power, u)
        out += ck * power
    return out


def _sin(u: FloatArray) -> FloatArray:
    n = u.shape[0] - 1
    return _series(
        u, [0.0 if k % 2 == 0 else (-1.0) ** (k // 2) / math.factorial(k) for k in range(n + 1)]
    )


def _cos(u: FloatArray) -> FloatArray:
    n = u.shape[0] - 1
    return _series(
        u, [(-1.0) ** (k // 2) / math.factorial(k) if k % 2 == 0 else 0.0 for k in range(n + 1)]
    )


def _eval(c: FloatArray, w1: FloatArray, w2: FloatArray) -> FloatArray:
    n = c.shape[0] - 1
    k = np.arange(n + 1)
    p1 = w1[..., None] ** k
    p2 = w2[..., None] ** k
    return np.asarray(np.einsum("...i,...j,ij->...", p1, p2, c))


def _passive_residual(p: FloatArray, alpha: float, params: PendubotParams) -> FloatArray:
    r"""Truncated Taylor series of ``D21 * (f3(pi') - L_s pi'_3)`` for ``pi'_1 = pi/2 + p``.

    On the manifold the elbow row of the equations of motion reads
    ``D21(w2) L_s^2 pi1 + D22 L_s^2 w2 + theta3 sin(w2) (L_s pi1)^2 + theta5 cos(pi1 + w2)
    + mu2 L_s w2 = 0``, which is eq. (23) multiplied by ``D21(w2)``.
    """
    n = p.shape[0] - 1
    _, th2, th3, _, th5 = params.theta
    w1 = _empty(n)
    w2 = _empty(n)
    if n >= 1:
        w1[1, 0] = 1.0
        w2[0, 1] = 1.0
    lp = _lie(p, alpha)
    l2p = _lie(lp, alpha)
    d21 = th3 * _cos(w2)
    d21[0, 0] += th2
    res = _mul(d21, l2p)
    res += th2 * (-(alpha**2)) * w2
    res += th3 * _mul(_sin(w2), _mul(lp, lp))
    res -= th5 * _sin(p + w2)  # cos(pi/2 + p + w2) = -sin(p + w2)
    res += params.mu2 * (-alpha) * w1
    return res


def _solve_taylor(order: int, alpha: float, params: PendubotParams) -> FloatArray:
    """Coefficients of ``p = pi1 - pi/2`` solving eq. (23) to ``O(|w|^(order+1))``.

    Order by order: the degree-k part of the residual is affine in the degree-k part of ``p``
    (its linear part is ``D21(0) L_s^2 p_k - theta5 p_k``, invertible because the
    eigenvalues of ``L_s^2`` on degree-k polynomials are ``-(alpha m)^2 <= 0`` while
    ``theta5 > 0``), so each degree is one small linear solve.
    """
    p = _empty(order)
    for k in range(1, order + 1):
        monos = [(i, k - i) for i in range(k + 1)]
        r0 = _passive_residual(p, alpha, params)
        b = np.array([r0[m] for m in monos])
        cols = []
        for m in monos:
            trial = p.copy()
            trial[m] = 1.0
            rk = _passive_residual(trial, alpha, params)
            cols.append([rk[mm] - r0[mm] for mm in monos])
        lin = np.array(cols).T
        sol = np.linalg.solve(lin, -b)
        for m, v in zip(monos, sol, strict=True):
            p[m] = v
    return p


# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ZeroOutputManifold:
    r"""A zero-output manifold ``pi'(w)`` with a polynomial ``pi'_1`` (eqs. (21)-(25)).

    Parameters
    ----------
    pi1_coefficients : array_like, shape (n + 1, n + 1)
        ``C[i, j]`` multiplies ``w1**i w2**j`` in ``pi'_1(w)`` (rad); entries with
        ``i + j > n`` must be zero.
    alpha : float
        Exosystem frequency, rad/s (> 0).
    params : PendubotParams
        Nominal model (enters ``pi'_3`` through ``c(w2)``).
    name : str
        A label (``"paper"``, ``"constraint"``, ``"computed"`` or anything else).

    Notes
    -----
    ``pi'_2``, ``pi'_3`` and ``pi'_4`` are derived from ``pi'_1`` by eqs. (21), (22) and (24),
    so those equations hold exactly; how well eq. (23) holds depends on ``pi'_1``
    (:func:`regulator_residual`).
    """

    pi1_coefficients: FloatArray
    alpha: float
    params: PendubotParams
    name: str = "custom"
    _l1: FloatArray = field(init=False, repr=False)
    _l2: FloatArray = field(init=False, repr=False)
    coefficient_stack: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        c = np.array(self.pi1_coefficients, dtype=np.float64)
        if c.ndim != 2 or c.shape[0] != c.shape[1] or c.shape[0] < 1:
            raise ValueError(
                f"pi1_coefficients must be a square array of shape (n+1, n+1), got {c.shape}"
            )
        if not np.all(np.isfinite(c)):
            raise ValueError("pi1_coefficients must be finite")
        if np.any(_truncate(c) != c):
            raise ValueError("pi1_coefficients must be zero where i + j > n")
        if c.shape[0] == 1:
            c = np.pad(c, ((0, 1), (0, 1)))
        c.setflags(write=False)
        object.__setattr__(self, "pi1_coefficients", c)
        object.__setattr__(self, "alpha", check_positive(self.alpha, "alpha"))
        if not isinstance(self.params, PendubotParams):
            raise TypeError(f"params must be a PendubotParams, got {type(self.params).__name__}")
        l1 = _lie(c, self.alpha)
        l2 = _lie(l1, self.alpha)
        object.__setattr__(self, "_l1", l1)
        object.__setattr__(self, "_l2", l2)
        # (n+1, 3(n+1)): pi1, L_s pi1, L_s^2 pi1 side by side, evaluated with one matmul
        stack = np.concatenate([c, l1, l2], axis=1)
        stack.setflags(write=False)
        object.__setattr__(self, "coefficient_stack", stack)

    @property
    def order(self) -> int:
        """Total degree ``n`` of the polynomial ``pi'_1``."""
        return int(self.pi1_coefficients.shape[0] - 1)

    def pi1(self, w: ArrayLike) -> FloatArray:
        """``pi'_1(w)``, rad; ``w`` of shape (2,) or (..., 2)."""
        w = as_state(w, "w", size=2)
        return _eval(self.pi1_coefficients, w[..., 0], w[..., 1])

    def evaluate(self, w: ArrayLike) -> tuple[FloatArray, FloatArray]:
        r"""The manifold and its derivative along the exosystem.

        Parameters
        ----------
        w : array_like, shape (2,) or (..., 2)
            Exosystem state ``(w1, w2)``, rad.

        Returns
        -------
        pi : ndarray, shape (..., 4)
            ``(pi'_1, pi'_2, pi'_3, pi'_4)`` (regular coordinates).
        dpi : ndarray, shape (..., 4)
            ``L_s pi'(w)``, the time derivative of ``pi'(w(t))`` along the exosystem:
            ``L_s pi'_2 = pi'_4``, ``L_s pi'_4 = -alpha^2 w2`` and
            ``L_s pi'_3 = L_s^2 pi'_1 + c'(w2) alpha^2 w1^2 - c(w2) alpha^2 w2``.
        """
        return self.evaluate_unchecked(as_state(w, "w", size=2))

    def evaluate_unchecked(self, w: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`evaluate` without the argument checks, for callers that validated ``w``."""
        w1, w2 = w[..., 0], w[..., 1]
        a = self.alpha
        _, th2, th3, _, _ = self.params.theta
        cos2 = np.cos(w2)
        d21 = th2 + th3 * cos2
        c = th2 / d21
        dc = th2 * th3 * np.sin(w2) / (d21 * d21)
        n1 = self.pi1_coefficients.shape[0]
        k = np.arange(n1)
        p1 = w1[..., None] ** k
        p2 = w2[..., None] ** k
        vals = ((p1 @ self.coefficient_stack).reshape((*w1.shape, 3, n1)) * p2[..., None, :]).sum(
            axis=-1
        )
        pi1, l1, l2 = vals[..., 0], vals[..., 1], vals[..., 2]
        pi4 = -a * w1
        pi = np.stack([pi1, w2, l1 + c * pi4, pi4], axis=-1)
        dpi = np.stack([l1, pi4, l2 + dc * a * a * w1 * w1 - c * a * a * w2, -a * a * w2], axis=-1)
        return pi, dpi

    def coefficients(self) -> dict[tuple[int, int], float]:
        """Non-zero coefficients as ``{(i, j): C[i, j]}``."""
        c = self.pi1_coefficients
        return {(int(i), int(j)): float(c[i, j]) for i, j in zip(*np.nonzero(c), strict=True)}

    def paper_order_coefficients(self) -> tuple[float, ...]:
        """The ten coefficients of degree <= 3 in the order of the paper's ``a0 ... a9``."""
        c = np.pad(self.pi1_coefficients, ((0, 3), (0, 3)))
        return tuple(float(c[m]) for m in PAPER_MONOMIALS)


def _check_alpha_params(
    params: PendubotParams | None, alpha: float
) -> tuple[PendubotParams, float]:
    if params is None:
        params = PendubotParams()
    if not isinstance(params, PendubotParams):
        raise TypeError(f"params must be a PendubotParams or None, got {type(params).__name__}")
    return params, check_positive(alpha, "alpha")


def paper_manifold(
    params: PendubotParams | None = None, alpha: float = PAPER_ALPHA
) -> ZeroOutputManifold:
    r"""The paper's cubic approximation of ``pi'_1`` (eq. (25), coefficients of Section V).

    .. math::
        \pi'_1 = a_0 + a_1 w_1 + a_2 w_2 + a_3 w_1^2 + a_4 w_1 w_2 + a_5 w_2^2
        + a_6 w_1^3 + a_7 w_1^2 w_2 + a_8 w_1 w_2^2 + a_9 w_2^3

    Notes
    -----
    The OCR of eq. (25) swaps the places of ``a4`` and ``a5`` (it reads
    ``a3 w1^2 + a4 w1^2 + a5 w1 w2 + a5 w2^2 ...``). The order above is the one for which
    the paper's eq. (26) (``pi'_3 = L_s pi'_1 + c pi'_4``) is the Lie derivative of eq. (25):
    eq. (26) has ``a4 (w2^2 - w1^2)``, which is ``L_s (a4 w1 w2) / alpha``, and
    ``-2 a5 w1 w2 = L_s (a5 w2^2) / alpha``. It is also the order for which the printed
    values make physical sense: the large coefficients are those of ``w2``, ``w1^2 w2`` and
    ``w2^3`` — the odd, ``w1``-even monomials that eq. (23) allows when friction is zero.
    The coefficients were computed for ``alpha = 0.3`` and the printed parameters; with
    other values they are used as printed.
    """
    params, alpha = _check_alpha_params(params, alpha)
    c = _empty(3)
    for m, a in zip(PAPER_MONOMIALS, PAPER_COEFFICIENTS, strict=True):
        c[m] = a
    return ZeroOutputManifold(c, alpha, params, name="paper")


def constraint_manifold(
    params: PendubotParams | None = None, alpha: float = PAPER_ALPHA
) -> ZeroOutputManifold:
    r"""The constraint manifold of eq. (27): ``pi'_1 = pi/2 - w2`` (link 2 held vertical).

    Notes
    -----
    ``pi'_3`` follows from eq. (22): ``pi'_3 = L_s pi'_1 + c(w2) pi'_4 = alpha w1 (1 - c(w2))``.
    The OCR's "``pi'_{3a} = alpha w``" is truncated; ``alpha w1`` alone (without
    ``-c(w2) alpha w1``) is not consistent with eq. (22) and does not track.
    """
    params, alpha = _check_alpha_params(params, alpha)
    c = _empty(1)
    c[0, 0] = 0.5 * math.pi
    c[0, 1] = -1.0
    return ZeroOutputManifold(c, alpha, params, name="constraint")


def computed_manifold(
    params: PendubotParams | None = None, alpha: float = PAPER_ALPHA, order: int = 5
) -> ZeroOutputManifold:
    r"""The package's solution of the regulator equations (22)-(23), a polynomial of ``order``.

    ``pi'_1 = pi/2 + p(w)`` with ``p`` the Taylor polynomial (total degree ``order``) of the
    exact solution at ``w = 0``: the coefficients are the unique ones for which the residual
    of eq. (23) is ``O(|w|^(order + 1))``. They are computed from the model, order by order,
    with exact truncated polynomial arithmetic (one small linear solve per degree).

    Parameters
    ----------
    params : PendubotParams, optional
        Nominal model (default: the paper's).
    alpha : float
        Exosystem frequency, rad/s (> 0).
    order : int
        Total degree of the polynomial, >= 1 (3 is the paper's cubic ansatz).

    Notes
    -----
    Viscous elbow friction ``mu2`` is included (it brings in the ``w1``-odd monomials). The
    elbow's Coulomb friction ``coulomb2 sign(dq2)`` is not analytic at ``w1 = 0`` and is left
    out of eq. (23); the sliding-mode loop treats it as a disturbance.
    """
    params, alpha = _check_alpha_params(params, alpha)
    return _computed_manifold(params, alpha, check_int(order, "order", minimum=1))


@functools.lru_cache(maxsize=64)
def _computed_manifold(params: PendubotParams, alpha: float, order: int) -> ZeroOutputManifold:
    # one solve per (model, alpha, order): the suites build an expert per group of episodes
    # with the same nominal model; the manifold is immutable (read-only arrays), so shared
    p = _solve_taylor(order, alpha, params)
    p[0, 0] = 0.5 * math.pi
    return ZeroOutputManifold(p, alpha, params, name="computed")


def make_manifold(
    name: str,
    params: PendubotParams | None = None,
    alpha: float = PAPER_ALPHA,
    order: int = 5,
) -> ZeroOutputManifold:
    """The manifold called ``name`` (one of :data:`MANIFOLD_NAMES`); ``order`` only for
    ``"computed"``."""
    if not isinstance(name, str):
        raise TypeError(f"manifold name must be a str, got {type(name).__name__}")
    if name == "paper":
        return paper_manifold(params, alpha)
    if name == "constraint":
        return constraint_manifold(params, alpha)
    if name == "computed":
        return computed_manifold(params, alpha, order)
    raise ValueError(f"manifold must be one of {MANIFOLD_NAMES}, got {name!r}")


def regulator_residual(manifold: ZeroOutputManifold, w: ArrayLike) -> FloatArray:
    r"""Residual of the regulator equations at ``w``: ``f_i(pi'(w)) - L_s pi'_i(w)``, i = 1..3.

    Returns
    -------
    ndarray, shape (..., 3)
        Component 0 is eq. (22) (rad/s), component 1 eq. (21) (rad/s), both zero to rounding
        by construction; component 2 is eq. (23) (rad/s^2), the only one an approximate
        ``pi'_1`` leaves non-zero. (The fourth row of the regular form carries the input and
        is not a regulator equation.)
    """
    pi, dpi = manifold.evaluate(w)
    f, _ = regular_drift(pi, manifold.params)
    return (f - dpi)[..., :3]

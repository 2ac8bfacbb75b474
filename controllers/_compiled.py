r"""The implicit super-twisting law compiled (numba), batched over N rows.

The readable definition is numpy: :meth:`controllers.super_twisting.SlidingSurface.sigma_dynamics`
(the regular form of eq. (14), the manifold of eqs. (21)-(24) and its derivative along the
exosystem, the drift and input gain of eqs. (15)-(16), the sliding variable of eq. (36)) and
:func:`controllers.super_twisting.super_twisting_implicit` (the closed-form implicit solve).
:func:`implicit_super_twisting_batch` is the same equations, row by row, in one compiled
pass; ``tests/test_super_twisting.py`` checks it against the numpy functions over many random
states. The dynamics are :func:`pendubot_env.model.accel_core`, the package's single source
of the equations of motion, compiled in (its products fused: one rounding where numpy
rounds twice), and the manifold polynomials are summed in another order than numpy's, so
the two agree to rounding, not to the bit.

The numba cache of this file is stamped with the sources of the env's kernels (the model
included), so an edit of ``accel_core`` recompiles it (``pendubot_env/_kernels/cache.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from pendubot_env.model import accel_core

__all__ = ["IMPLICIT_BATCH_CONSTANTS", "implicit_super_twisting_batch"]

#: The order of :func:`implicit_super_twisting_batch`'s ``constants``.
IMPLICIT_BATCH_CONSTANTS = ("alpha", "k1", "k2", "k3", "dt", "M1", "M2", "tau_max")

_accel = numba.njit(cache=True, forceinline=True)(accel_core)


@numba.njit(cache=True, forceinline=True)
def _manifold(
    c0: NDArray[np.float64],
    c1: NDArray[np.float64],
    c2: NDArray[np.float64],
    w1: float,
    w2: float,
) -> tuple[float, float, float]:
    """``pi'_1``, ``L_s pi'_1`` and ``L_s^2 pi'_1`` at ``w`` (``C[i, j]`` multiplies
    ``w1**i w2**j``)."""
    n1 = c0.shape[0]
    p0 = p1 = p2 = 0.0
    x1 = 1.0
    for i in range(n1):
        a0 = a1 = a2 = 0.0
        x2 = 1.0
        for j in range(n1 - i):
            a0 += c0[i, j] * x2
            a1 += c1[i, j] * x2
            a2 += c2[i, j] * x2
            x2 *= w2
        p0 += a0 * x1
        p1 += a1 * x1
        p2 += a2 * x1
        x1 *= w1
    return p0, p1, p2


@numba.njit(cache=True, error_model="numpy")
def implicit_super_twisting_batch(
    obs: NDArray[np.floating[Any]],
    u1: NDArray[np.float64],
    c0: NDArray[np.float64],
    c1: NDArray[np.float64],
    c2: NDArray[np.float64],
    coeffs: NDArray[np.float64],
    constants: NDArray[np.float64],
    tau: NDArray[np.float64],
    sigma: NDArray[np.float64],
    action: NDArray[np.float32],
) -> None:
    r"""One sample of the implicit super-twisting law for every row, in place.

    Parameters
    ----------
    obs : ndarray of float32 or float64, shape (N, 6+)
        ``(q1, q2, dq1, dq2, w1, w2, ...)``: the plant state (rad, rad/s) and the exosystem's.
    u1 : ndarray, shape (N,)
        The super-twisting integral, N m; replaced by its next value (clamped to
        ``+-tau_max``).
    c0, c1, c2 : ndarray, shape (n, n)
        The manifold's ``pi'_1``, ``L_s pi'_1`` and ``L_s^2 pi'_1`` coefficients
        (:attr:`controllers.manifold.ZeroOutputManifold.coefficient_stack`, split).
    coeffs : ndarray, shape (9,)
        The nominal model's :attr:`~pendubot_env.params.PendubotParams.coefficients`.
    constants : ndarray, shape (8,)
        ``(alpha, k1, k2, k3, dt, M1, M2, tau_max)`` (:data:`IMPLICIT_BATCH_CONSTANTS`).
    tau, sigma : ndarray, shape (N,)
        Out: the saturated torque (N m) and the sliding variable (eq. (36)).
    action : ndarray of float32, shape (N, 1)
        Out: ``tau / tau_max`` in [-1, 1].
    """
    cf = (
        coeffs[0], coeffs[1], coeffs[2], coeffs[3], coeffs[4],
        coeffs[5], coeffs[6], coeffs[7], coeffs[8],
    )  # fmt: skip
    th1, th2, th3 = cf[0], cf[1], cf[2]
    alpha, k1, k2, k3 = constants[0], constants[1], constants[2], constants[3]
    h, M1, M2, tau_max = constants[4], constants[5], constants[6], constants[7]
    aa = alpha * alpha
    for r in range(obs.shape[0]):
        # float64 from here on (numba's float() keeps a float32 a float32)
        q1, q2 = np.float64(obs[r, 0]), np.float64(obs[r, 1])
        dq1, x4 = np.float64(obs[r, 2]), np.float64(obs[r, 3])
        w1, w2 = np.float64(obs[r, 4]), np.float64(obs[r, 5])
        # regular form, eq. (14), and its drift and input gain, eqs. (15)-(16)
        s2, cq2 = math.sin(q2), math.cos(q2)
        d21 = th2 + th3 * cq2
        c = th2 / d21
        x3 = dq1 + th2 / (th2 + th3 * cq2) * x4
        v1 = x3 - c * x4
        ddq1, ddq2 = _accel(math.cos(q1), math.cos(q1 + q2), s2, cq2, v1, x4, 0.0, cf)
        dc = th2 * th3 * s2 / (d21 * d21)
        f3 = ddq1 + c * ddq2 + dc * x4 * x4
        g = -d21 / ((th1 + 2.0 * th3 * cq2) * th2 - d21 * d21)
        # the manifold pi'(w) and L_s pi'(w), eqs. (21)-(24)
        pi1, l1, l2 = _manifold(c0, c1, c2, w1, w2)
        cw = math.cos(w2)
        d21w = th2 + th3 * cw
        cr = th2 / d21w
        dcr = th2 * th3 * math.sin(w2) / (d21w * d21w)
        pi4 = -alpha * w1
        pi3 = l1 + cr * pi4
        dpi3 = l2 + dcr * aa * w1 * w1 - cr * aa * w2
        # sigma = e4 + k2 e2 + k1 e1 + k3 e3 (eq. (36)) and its drift
        s = (x4 - pi4) + k2 * (q2 - w2) + k1 * (q1 - pi1) + k3 * (x3 - pi3)
        a = (ddq2 - -aa * w2) + k2 * (x4 - pi4) + k1 * (v1 - l1) + k3 * (f3 - dpi3)
        # the implicit solve (super_twisting_implicit)
        kk1 = max(g * M1, 1e-12)
        kk2 = max(g * M2, 1e-12)
        u = u1[r]
        xi = s + h * (a + g * u)
        thr = h * h * kk2
        axi = abs(xi)
        sg = 1.0 if xi > 0.0 else (-1.0 if xi < 0.0 else 0.0)
        if axi <= thr:
            s_next, lam = 0.0, xi / thr
        else:
            rr = 0.5 * (-h * kk1 + math.sqrt(h * h * kk1 * kk1 + 4.0 * (axi - thr)))
            s_next, lam = sg * rr * rr, sg
        un = u - h * M2 * lam
        sn = 1.0 if s_next > 0.0 else (-1.0 if s_next < 0.0 else 0.0)
        t = -M1 * math.sqrt(abs(s_next)) * sn + un
        t = min(max(t, -tau_max), tau_max)
        u1[r] = min(max(un, -tau_max), tau_max)
        tau[r] = t
        sigma[r] = s
        action[r, 0] = min(max(t / tau_max, -1.0), 1.0)

"""Sine and cosine as inlinable, branch-free float64 arithmetic, for the compiled kernels.

Numba calls the C library for ``math.sin`` and ``math.cos``; such a call cannot be
vectorised by LLVM, and with 16 evaluations of the dynamics per control period (4 RK4
substeps) those calls are most of the cost of a batched step. :func:`sincos_reduced` is the
same algorithm as musl/fdlibm (Cody-Waite reduction by pi/2, then the minimax polynomials of
``__sin`` and ``__cos`` on [-pi/4, pi/4]) written as plain arithmetic, so that a loop over
a batch compiles to SIMD code. It differs from the C library's ``sin`` and ``cos`` by at most
1 ulp for ``|x| <= SINCOS_MAX_ARG`` (``tests/test_trig.py``).

:func:`sincos` is the checked version used by the scalar kernels: beyond
``SINCOS_MAX_ARG`` it falls back to the C library. Both give bit-identical results inside
that range, which is what makes the single and the batched environment agree exactly.
"""

from __future__ import annotations

import math

import numba

__all__ = ["SINCOS_MAX_ARG", "sincos", "sincos_reduced"]

#: Largest ``|x|`` for which :func:`sincos_reduced` is used (its error grows slowly with
#: ``|x|``: 1 ulp against the C library up to here, 2 ulp at ``2**19``).
SINCOS_MAX_ARG = 1024.0

_TOINT = 1.5 / 2.220446049250313e-16  # 1.5 / eps: adding it rounds to an integer
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11  # next 33 bits
_PIO2_2T = 2.02226624879595063154e-21  # pi/2 - PIO2_1 - PIO2_2
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@numba.njit(cache=True, inline="always")
def sincos_reduced(x: float) -> tuple[float, float]:
    """``(sin x, cos x)`` for ``|x| <= SINCOS_MAX_ARG``, branch-free (see the module notes).

    Outside that range (and for NaN or inf) both values are NaN, so that a batched kernel can
    detect the rows it must recompute with :func:`sincos`.
    """
    fn = (x * _INVPIO2 + _TOINT) - _TOINT  # nearest integer to x / (pi/2)
    r = (x - fn * _PIO2_1) - fn * _PIO2_2
    r = r - fn * _PIO2_2T
    z = r * r
    w = z * z
    # musl __sin(r, 0, 0)
    pr = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    s = r + z * r * (_S1 + z * pr)
    # musl __cos(r, 0)
    qr = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    c0 = 1.0 - hz
    c = c0 + (((1.0 - c0) - hz) + z * qr)
    n = int(fn) & 3 if abs(fn) < 4.0e18 else 0  # NaN compares False: n = 0, result NaN
    odd = (n & 1) == 1
    sin_x = c if odd else s
    cos_x = s if odd else c
    sin_x = -sin_x if (n & 2) == 2 else sin_x
    cos_x = -cos_x if ((n + 1) & 2) == 2 else cos_x
    inside = abs(x) <= SINCOS_MAX_ARG
    return (sin_x if inside else math.nan), (cos_x if inside else math.nan)


@numba.njit(cache=True)
def sincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)``: :func:`sincos_reduced`, or the C library beyond its range."""
    if abs(x) <= SINCOS_MAX_ARG:
        return sincos_reduced(x)
    return math.sin(x), math.cos(x)

"""Sine and cosine as inlinable, branch-free float64 arithmetic, for the compiled kernels.

Numba calls the C library for ``math.sin`` and ``math.cos``; such a call cannot be
vectorised by LLVM, and with 16 evaluations of the dynamics per control period (4 RK4
substeps) those calls would be most of the cost of a batched step. :func:`sincos_reduced`
is the algorithm of musl/fdlibm (Cody-Waite reduction by pi/2, then the minimax polynomials
of ``__sin`` and ``__cos`` on [-pi/4, pi/4]) written as plain arithmetic with explicit fused
multiply-adds (:func:`pendubot_env._kernels.fma.fma`), so that a loop over a batch compiles to SIMD
code. It differs from the C library's ``sin`` and ``cos`` by at most 1 ulp for
``|x| <= SINCOS_MAX_ARG`` (``tests/test_trig.py``).

:func:`sincos` is the checked version used by the scalar kernels: beyond
``SINCOS_MAX_ARG`` it falls back to the C library. Both give bit-identical results inside
that range, which is what makes the single and the batched environment agree exactly.

:func:`sincos_shift` gives ``sin(q + d)`` and ``cos(q + d)`` from ``sin q``, ``cos q`` and a
small ``d`` (``|d| <= SHIFT_MAX_ARG``) by the addition theorems, with Taylor polynomials for
``sin d`` and ``cos d - 1``: the RK4 stages evaluate the dynamics at angles ``q + c h dq``
close to the substep's ``q``, and the shift costs half of a full evaluation; the kernels
also carry the sines from one substep to the next with it (an angle moves by ``h dq`` in a
substep), so that a control period evaluates one full sine and cosine per angle. Its absolute
error is about an ulp of 1 whatever ``|q|`` (the angle ``q + d`` is never rounded), so it is
as accurate as ``sin(q + d)`` with a rounded sum ``q + d``, and more accurate for large ``q``.
:func:`sincos_shift_checked` falls back to :func:`sincos` of ``q + d`` for a larger ``d``.
"""

from __future__ import annotations

import math

import numba

from pendubot_env._kernels.fma import fma

__all__ = [
    "SHIFT_MAX_ARG",
    "SINCOS_MAX_ARG",
    "sincos",
    "sincos_reduced",
    "sincos_shift",
    "sincos_shift_checked",
]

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


@numba.njit(cache=True, forceinline=True)
def sincos_reduced(x: float) -> tuple[float, float]:
    """``(sin x, cos x)`` for ``|x| <= SINCOS_MAX_ARG``, branch-free (see the module notes).

    Outside that range (and for NaN or inf) both values are NaN, so that a batched kernel can
    detect the rows it must recompute with :func:`sincos`.
    """
    fn = (x * _INVPIO2 + _TOINT) - _TOINT  # nearest integer to x / (pi/2)
    r = fma(-fn, _PIO2_1, x)  # fn * _PIO2_1 is exact for |fn| < 2**20
    r = fma(-fn, _PIO2_2, r)
    r = fma(-fn, _PIO2_2T, r)
    z = r * r
    w = z * z
    # musl __sin(r, 0, 0)
    pr = fma(z * w, fma(z, _S6, _S5), fma(z, fma(z, _S4, _S3), _S2))
    s = fma(z * r, fma(z, pr, _S1), r)
    # musl __cos(r, 0)
    qr = fma(w * w, fma(z, fma(z, _C6, _C5), _C4), z * fma(z, fma(z, _C3, _C2), _C1))
    hz = 0.5 * z
    c0 = 1.0 - hz
    c = c0 + fma(z, qr, (1.0 - c0) - hz)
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


#: Largest ``|d|`` for which :func:`sincos_shift` is used: its Taylor polynomials of degree
#: 9 and 10 leave out terms below 3e-18 up to here. (An RK4 stage of the env's default 2.5 ms
#: substep moves an angle by ``h dq``: this is 50 rad/s; faster rows take the checked path.)
SHIFT_MAX_ARG = 0.125

_T3, _T5, _T7, _T9 = -1 / 6, 1 / 120, -1 / 5040, 1 / 362880
_T4, _T6, _T8, _T10 = 1 / 24, -1 / 720, 1 / 40320, -1 / 3628800


@numba.njit(cache=True, forceinline=True)
def sincos_shift(s: float, c: float, q: float, d: float) -> tuple[float, float]:
    """``(sin(q + d), cos(q + d))`` from ``s = sin q``, ``c = cos q``; branch-free.

    For ``|d| <= SHIFT_MAX_ARG``; outside (and for NaN) both values are NaN, as for
    :func:`sincos_reduced`. ``q`` itself is not used: it is an argument so that this and
    :func:`sincos_shift_checked` are interchangeable in the RK4 stages.
    """
    z = d * d
    sin_d = fma(d * z, fma(z, fma(z, fma(z, _T9, _T7), _T5), _T3), d)
    cos_d1 = fma(z * z, fma(z, fma(z, fma(z, _T10, _T8), _T6), _T4), -0.5 * z)
    sin_x = s + fma(s, cos_d1, c * sin_d)
    cos_x = c + fma(c, cos_d1, -(s * sin_d))
    inside = abs(d) <= SHIFT_MAX_ARG
    return (sin_x if inside else math.nan), (cos_x if inside else math.nan)


@numba.njit(cache=True, forceinline=True)
def sincos_shift_checked(s: float, c: float, q: float, d: float) -> tuple[float, float]:
    """:func:`sincos_shift`, or :func:`sincos` of ``q + d`` beyond ``SHIFT_MAX_ARG``."""
    if abs(d) <= SHIFT_MAX_ARG:
        return sincos_shift(s, c, q, d)
    return sincos(q + d)

"""The exponential as inlinable, branch-free float64 arithmetic, for the compiled kernels.

``math.exp`` in compiled code is a call to the C library, which keeps a loop from being
vectorised; the env's tracking reward ``exp(-|e| / scale)`` is computed in the batched
step's per-row loop. :func:`exp_inline` is fdlibm's ``e_exp.c`` (reduction by ``ln 2``, a
degree-5 rational approximation of ``exp`` on ``[-ln2/2, ln2/2]``, scaling by ``2**k``)
written without branches: over- and underflow, subnormal results and NaN are handled by
selects. It is within 1 ulp of the C library's ``exp`` (``tests/test_trig.py``).
"""

from __future__ import annotations

import math

import numba

from pendubot_env._kernels.fma import float_from_bits, fma

__all__ = ["exp_inline"]

_TOINT = 1.5 / 2.220446049250313e-16  # 1.5 / eps: adding it rounds to an integer
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_P1 = 1.66666666666666019037e-01
_P2 = -2.77777777770155933842e-03
_P3 = 6.61375632143793436117e-05
_P4 = -1.65339022054652515390e-06
_P5 = 4.13813679705723846039e-08
_OVERFLOW = 7.09782712893383973096e02  # exp(x) is inf above
_UNDERFLOW = -7.45133219101941108420e02  # exp(x) is 0 below
_TWO_M1000 = 9.33263618503218878990e-302  # 2**-1000


@numba.njit(cache=True, forceinline=True)
def exp_inline(x: float) -> float:
    """``exp(x)`` for every float64 ``x`` (inf above 709.78, 0 below -745.13, NaN for NaN)."""
    # clamp (NaN to -746 too) so that k stays in range; the ends are fixed below
    xc = x if -746.0 <= x <= 710.0 else (710.0 if x > 710.0 else -746.0)
    kf = (xc * _INV_LN2 + _TOINT) - _TOINT  # nearest integer to x / ln 2
    hi = fma(-kf, _LN2_HI, xc)  # exact: kf * _LN2_HI has at most 43 bits
    lo = kf * _LN2_LO
    r = hi - lo
    z = r * r
    p = fma(z, fma(z, fma(z, fma(z, _P5, _P4), _P3), _P2), _P1)
    c = fma(-z, p, r)
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    k = int(kf)
    # 2**k as a float; k < -1021 (a subnormal result) and k = 1024 are scaled in two steps
    small = k < -1021
    big = k > 1023
    k1 = k + 1000 if small else (k - 1 if big else k)
    post = _TWO_M1000 if small else (2.0 if big else 1.0)
    y = (y * float_from_bits((k1 + 1023) << 52)) * post
    y = math.inf if x > _OVERFLOW else y
    y = 0.0 if x < _UNDERFLOW else y
    return x if x != x else y

"""A fused multiply-add and a bit cast as numba intrinsics (numba exposes neither).

* :func:`fma` is ``a * b + c`` with a single rounding (``llvm.fma.f64``) in compiled code.
  Fusing by hand, rather than letting the compiler contract products and sums
  (``fastmath={"contract"}``), keeps the arithmetic defined by the source: the scalar and
  the vectorised loops of a kernel then round identically. Called from Python (numpy
  arrays included) it is ``a * b + c`` rounded twice, a difference of at most an ulp.
* :func:`float_from_bits` reinterprets an ``int64`` as a ``float64`` (to build ``2**k``
  without a libm call).

With ``NUMBA_DISABLE_JIT=1`` both run as plain Python.
"""

from __future__ import annotations

import struct
from typing import Any

import numba
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic, overload

__all__ = ["float_from_bits", "fma"]


def fma(a: Any, b: Any, c: Any) -> Any:
    """``a * b + c``; fused (one rounding) in compiled code, two roundings in Python.

    Parameters
    ----------
    a, b, c : float or ndarray
        Broadcastable operands.

    Returns
    -------
    float or ndarray
    """
    return a * b + c


@intrinsic
def _fma_f64(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64"
        )
        return builder.call(fn, args)

    return sig, codegen


@overload(fma, inline="always")
def _fma_overload(a: Any, b: Any, c: Any) -> Any:
    if all(isinstance(t, types.Float | types.Integer) for t in (a, b, c)):

        def impl(a: Any, b: Any, c: Any) -> float:  # pragma: no cover - compiled
            return _fma_f64(float(a), float(b), float(c))  # type: ignore[call-arg]

        return impl
    return None


def _float_from_bits_py(bits: int) -> float:
    return float(struct.unpack("<d", struct.pack("<q", int(bits)))[0])


@intrinsic
def _float_from_bits_jit(typingctx: Any, bits: Any) -> Any:
    if not isinstance(bits, types.Integer):
        return None
    sig = types.float64(types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        value = context.cast(builder, args[0], signature.args[0], types.int64)
        return builder.bitcast(value, ir.DoubleType())

    return sig, codegen


if numba.config.DISABLE_JIT:  # type: ignore[attr-defined]
    float_from_bits: Any = _float_from_bits_py
else:
    float_from_bits = _float_from_bits_jit

"""A fused multiply-add as a numba intrinsic (numba does not expose ``llvm.fma``).

:func:`fma` is ``a * b + c`` with a single rounding (``llvm.fma.f64``) in compiled code.
Fusing by hand, rather than letting the compiler contract products and sums
(``fastmath={"contract"}``), keeps the arithmetic defined by the source: the scalar and the
vectorised loops of a kernel then round identically. Called from Python (numpy arrays
included, and with ``NUMBA_DISABLE_JIT=1``) it is ``a * b + c`` rounded twice, a difference
of at most an ulp.
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic, overload

__all__ = ["fma"]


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

"""Compiler helpers for the kernels: a fused multiply-add, a bit cast and wide SIMD vectors.

Three small LLVM-level tools that numba does not expose, written as numba intrinsics:

* :func:`fma` is ``a * b + c`` with a single rounding (``llvm.fma.f64``). Fusing by hand,
  rather than letting the compiler contract products and sums (``fastmath={"contract"}``),
  keeps the arithmetic defined by the source: a scalar kernel and its SIMD version then
  round identically, which is what makes the single and the batched environment agree bit
  for bit. Called from Python (numpy arrays included) it is ``a * b + c`` rounded twice,
  a difference of at most an ulp per call.
* :func:`float_from_bits` reinterprets an ``int64`` as a ``float64`` (to build ``2**k``
  without a libm call).
* :func:`prefer_wide_vectors`, called first in a compiled kernel, asks LLVM for 512-bit
  vectors in that function when the CPU has AVX-512. LLVM defaults to 256-bit vectors on
  such CPUs (``prefer-vector-width=256``); the RK4 loop runs 1.3x-1.5x faster with 512-bit
  ones (``docs/performance.md``). It sets the function attribute
  ``"prefer-vector-width"="512"`` on the kernel alone, never the process-wide CPU features,
  and it changes only the speed: the lanes compute the same IEEE operations either way.
  Set ``PENDUBOT_VECTOR_WIDTH=256`` before the first compilation (the kernels are cached
  on disk; delete the caches, see ``docs/performance.md``) to keep LLVM's default.

With ``NUMBA_DISABLE_JIT=1`` the three run as plain Python.

:class:`NoAliasCompiler` is a numba compiler pipeline (``njit(pipeline_class=...)``) that
declares the function's array arguments ``noalias`` to LLVM, as numba itself does for its
parallel loops: a loop that reads and writes many arrays then vectorises without run-time
overlap checks (LLVM gives up past a handful of array pairs). A function compiled with it
must never be called with overlapping array arguments.
"""

from __future__ import annotations

import contextlib
import os
import struct
from typing import Any

import numba
from llvmlite import ir
from numba.core import cgutils, types
from numba.core.compiler import Compiler
from numba.extending import intrinsic, overload

__all__ = [
    "NoAliasCompiler",
    "float_from_bits",
    "fma",
    "prefer_wide_vectors",
    "wide_vectors_enabled",
]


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


def _host_has_avx512() -> bool:
    try:
        import llvmlite.binding as llvm

        features = llvm.get_host_cpu_features()
    except Exception:  # pragma: no cover - an llvmlite without the query
        return False
    return bool(features.get("avx512f", False))


_WIDE = os.environ.get("PENDUBOT_VECTOR_WIDTH", "512") != "256" and _host_has_avx512()


def wide_vectors_enabled() -> bool:
    """Whether the kernels ask LLVM for 512-bit vectors (AVX-512 present, not disabled)."""
    return _WIDE


@intrinsic
def _prefer_wide_vectors_jit(typingctx: Any) -> Any:
    sig = types.none()

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        if _WIDE:
            attrs = builder.function.attributes
            # llvmlite's AttributeSet knows only enum attributes; a string attribute is
            # written out verbatim by its set-level add (a future llvmlite: the default)
            with contextlib.suppress(Exception):
                set.add(attrs, '"prefer-vector-width"="512"')
        return context.get_dummy_value()

    return sig, codegen


def _prefer_wide_vectors_py() -> None:
    return None


if numba.config.DISABLE_JIT:  # type: ignore[attr-defined]
    float_from_bits: Any = _float_from_bits_py
    prefer_wide_vectors: Any = _prefer_wide_vectors_py
else:
    float_from_bits = _float_from_bits_jit
    prefer_wide_vectors = _prefer_wide_vectors_jit


class NoAliasCompiler(Compiler):
    """numba's compiler with the ``noalias`` flag set (see the module notes).

    Numba's array arguments are passed to LLVM as pointers; with the flag each one gets the
    ``noalias`` attribute: the memory read or written through one argument is accessed
    through no other during the call. The caller guarantees it. Only the speed differs:
    the same IEEE operations run in the same order per element.
    """

    def __init__(
        self,
        typingctx: Any,
        targetctx: Any,
        library: Any,
        args: Any,
        return_type: Any,
        flags: Any,
        locals: Any,
    ) -> None:
        flags = flags.copy()
        flags.noalias = True
        super().__init__(typingctx, targetctx, library, args, return_type, flags, locals)

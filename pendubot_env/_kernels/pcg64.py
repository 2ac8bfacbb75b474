"""Uniform draws from many numpy ``PCG64`` generators at once, inside compiled kernels.

Every sub-environment of the batched env owns a ``numpy.random.Generator`` (as in
Gymnasium's ``SyncVectorEnv``), and an autoreset draws five uniforms from it. Calling
``Generator.random(5)`` once per resetting row from Python costs about a microsecond each,
which is most of a batched step's bookkeeping. This module keeps the 128-bit states of the
generators in one ``uint64`` array and reproduces ``Generator.random`` exactly:

* ``PCG64`` step: ``state = state * M + inc (mod 2**128)`` (the LCG of O'Neill's PCG with
  the default 128-bit multiplier), then the XSL-RR output ``rotr64(hi ^ lo, hi >> 58)``;
* ``Generator.random()``: ``(next_uint64 >> 11) * 2**-53``.

:func:`load_states` reads the states from the generators (through the documented
``bit_generator.state`` dict) and :func:`store_states` writes them back, so the
generators stay the source of truth whenever Python code looks at them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic, overload
from numpy.typing import NDArray

__all__ = ["load_states", "next_double", "store_states"]

_MASK64 = (1 << 64) - 1
_MULT_HI = np.uint64(2549297995355413924)
_MULT_LO = np.uint64(4865540595714422341)
_U32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_S11 = np.uint64(11)
_S58 = np.uint64(58)
_S63 = np.uint64(63)
_ONE = np.uint64(1)
_ZERO = np.uint64(0)
_TWO_M53 = 1.0 / 9007199254740992.0


def _mulhi(a: np.uint64, b: np.uint64) -> np.uint64:
    """High 64 bits of the 128-bit product ``a * b`` (compiled: one 64x64 -> 128 multiply)."""
    a0, a1 = a & _U32, a >> _S32
    b0, b1 = b & _U32, b >> _S32
    p00 = a0 * b0
    p01 = a0 * b1
    p10 = a1 * b0
    mid = (p00 >> _S32) + (p01 & _U32) + (p10 & _U32)
    return a1 * b1 + (p01 >> _S32) + (p10 >> _S32) + (mid >> _S32)


@intrinsic
def _mulhi_u64(typingctx: Any, a: Any, b: Any) -> Any:
    # LLVM's i128 product, which x86-64 computes with a single mul / mulx instruction
    sig = types.uint64(types.uint64, types.uint64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        i128 = ir.IntType(128)
        p = builder.mul(builder.zext(args[0], i128), builder.zext(args[1], i128))
        return builder.trunc(builder.lshr(p, ir.Constant(i128, 64)), ir.IntType(64))

    return sig, codegen


@overload(_mulhi, inline="always")
def _mulhi_overload(a: Any, b: Any) -> Any:
    if isinstance(a, types.Integer) and isinstance(b, types.Integer):

        def impl(a: Any, b: Any) -> Any:  # pragma: no cover - compiled
            return _mulhi_u64(np.uint64(a), np.uint64(b))  # type: ignore[call-arg]

        return impl
    return None


@numba.njit(cache=True, forceinline=True)
def next_double(s: NDArray[np.uint64], i: int) -> float:
    """Advance row ``i`` of ``s`` (``state_hi, state_lo, inc_hi, inc_lo``); next uniform."""
    hi, lo = s[i, 0], s[i, 1]
    new_lo = lo * _MULT_LO
    new_hi = _mulhi(lo, _MULT_LO) + hi * _MULT_LO + lo * _MULT_HI
    lo2 = new_lo + s[i, 3]
    carry = _ONE if lo2 < new_lo else _ZERO
    hi2 = new_hi + s[i, 2] + carry
    s[i, 0], s[i, 1] = hi2, lo2
    x = hi2 ^ lo2
    rot = hi2 >> _S58
    out = (x >> rot) | (x << ((-rot) & _S63))
    return float(out >> _S11) * _TWO_M53


def _next_double_py(s: NDArray[np.uint64], i: int) -> float:
    """:func:`next_double` in Python integers, for ``NUMBA_DISABLE_JIT=1`` (numpy's uint64
    scalars warn on the wrap-around that the compiled code relies on)."""
    state = (int(s[i, 0]) << 64) | int(s[i, 1])
    inc = (int(s[i, 2]) << 64) | int(s[i, 3])
    mult = (int(_MULT_HI) << 64) | int(_MULT_LO)
    state = (state * mult + inc) & ((1 << 128) - 1)
    hi, lo = state >> 64, state & _MASK64
    s[i, 0], s[i, 1] = hi, lo
    x, rot = hi ^ lo, hi >> 58
    out = ((x >> rot) | (x << ((-rot) & 63))) & _MASK64
    return float(out >> 11) * _TWO_M53


if numba.config.DISABLE_JIT:  # type: ignore[attr-defined]
    next_double = _next_double_py  # type: ignore[assignment]


def load_states(
    generators: Sequence[np.random.Generator], rows: Sequence[int], s: NDArray[np.uint64]
) -> None:
    """Copy the PCG64 states of ``generators[i]`` for ``i`` in ``rows`` into ``s[i]``.

    Raises ``TypeError`` for a generator whose bit generator is not ``PCG64``.
    """
    for i in rows:
        st = generators[i].bit_generator.state
        if st["bit_generator"] != "PCG64":
            raise TypeError(f"generator {i} must use PCG64, got {st['bit_generator']}")
        state, inc = st["state"]["state"], st["state"]["inc"]
        s[i] = (state >> 64, state & _MASK64, inc >> 64, inc & _MASK64)


def store_states(
    generators: Sequence[np.random.Generator], rows: Sequence[int], s: NDArray[np.uint64]
) -> None:
    """Write ``s[i]`` back into ``generators[i]`` for ``i`` in ``rows``."""
    for i in rows:
        bg = generators[i].bit_generator
        st = dict(bg.state)
        hi, lo, ihi, ilo = (int(v) for v in s[i])
        st["state"] = {"state": (hi << 64) | lo, "inc": (ihi << 64) | ilo}
        bg.state = st

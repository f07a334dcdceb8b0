"""An ``exp`` that LLVM vectorises (numba's ``math.exp`` calls libm one value at a time).

Cody-Waite range reduction ``x = k*ln2 + r`` with ``|r| <= ln2/2``, a degree-13 Taylor polynomial
for ``exp(r)`` (truncation error below 4e-18), and ``2**k`` assembled in the exponent bits. The
rounding of ``x/ln2`` to the integer ``k`` uses the 1.5*2**52 shifter, so no float-to-integer
conversion is needed (AVX2 has none for 64-bit integers). Accurate to 1 ulp over the clamped range
``[-708, 709]`` (2 ulp when evaluated for latency, ``serial``). It needs IEEE arithmetic
(``fastmath`` would fold the shifter away). The reduction and the polynomial are explicit fused
multiply-adds (:func:`fma`): one rounding each, half the instructions, and the same value
wherever the function is inlined.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ._jit import kernel_function

LOG2E = 1.4426950408889634
LN2_HI = 6.93147180369123816490e-01  # ln 2 split so that k * LN2_HI is exact
LN2_LO = 1.90821492927058770002e-10
SHIFTER = 6755399441055744.0  # 1.5 * 2**52: adding it rounds to an integer in the low bits
SHIFTER_BITS = 0x4338000000000000  # its bit pattern

_C = [1.0 / f for f in (
    1, 1, 2, 6, 24, 120, 720, 5040, 40320, 362880, 3628800, 39916800, 479001600, 6227020800,
)]  # fmt: skip
C0, C1, C2, C3, C4, C5, C6, C7, C8, C9, C10, C11, C12, C13 = _C


@intrinsic
def _float_bits(typingctx, x):
    """The bit pattern of a float64 as an int64."""
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _bits_float(typingctx, x):
    """The float64 whose bit pattern is an int64."""
    if x != types.int64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@intrinsic
def fma(typingctx, a, b, c):
    """``a*b + c`` rounded once (``llvm.fma``: one instruction where the CPU has FMA)."""
    if not (a == b == c == types.float64):
        return None

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return types.float64(types.float64, types.float64, types.float64), codegen


@kernel_function
def exp(x: float, serial: bool = False) -> float:
    """``e**x`` to 1 ulp for ``x`` in [-708, 709] (clamped outside).

    ``serial``: the polynomial by Estrin's scheme, a dependency chain of 5 multiply-adds instead
    of 13, for code that computes one value at a time and waits for it (the exact path's
    refined steps), to 2 ulp; by default Horner's, fewer instructions, for the vectorised
    lanes. A constant ``serial`` is folded away (numba compiles a specialisation for it).
    """
    if not (serial and -708.0 <= x <= 709.0):  # serial: a rare branch, off the dependency chain
        x = min(max(x, -708.0), 709.0)
    t = fma(x, LOG2E, SHIFTER)
    k = t - SHIFTER
    r = fma(-k, LN2_LO, fma(-k, LN2_HI, x))
    if serial:
        r2 = r * r
        r4 = r2 * r2
        low = fma(r2, fma(r, C3, C2), fma(r, C1, C0))
        mid = fma(r2, fma(r, C7, C6), fma(r, C5, C4))
        high = fma(r2, fma(r, C11, C10), fma(r, C9, C8))
        p = fma(r4 * r4, fma(r4, fma(r, C13, C12), high), fma(r4, mid, low))
    else:
        p = fma(r, C13, C12)
        p = fma(r, p, C11)
        p = fma(r, p, C10)
        p = fma(r, p, C9)
        p = fma(r, p, C8)
        p = fma(r, p, C7)
        p = fma(r, p, C6)
        p = fma(r, p, C5)
        p = fma(r, p, C4)
        p = fma(r, p, C3)
        p = fma(r, p, C2)
        p = fma(r, p, C1)
        p = fma(r, p, C0)
    two_k = _bits_float((_float_bits(t) - SHIFTER_BITS + 1023) << 52)
    return p * two_k

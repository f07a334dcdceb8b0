"""An ``exp`` that LLVM vectorises (numba's ``math.exp`` calls libm one value at a time).

Cody-Waite range reduction ``x = k*ln2 + r`` with ``|r| <= ln2/2``, a degree-13 Taylor polynomial
for ``exp(r)`` (truncation error below 4e-18), and ``2**k`` assembled in the exponent bits. The
rounding of ``x/ln2`` to the integer ``k`` uses the 1.5*2**52 shifter, so no float-to-integer
conversion is needed (AVX2 has none for 64-bit integers). Accurate to 1 ulp over the clamped range
``[-708, 709]``; it needs IEEE arithmetic (no ``fastmath``, which would fold the shifter away).
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ._jit import kernel_inline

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


@kernel_inline
def exp(x: float) -> float:
    """``e**x`` to 1 ulp for ``x`` in [-708, 709] (clamped outside)."""
    x = min(max(x, -708.0), 709.0)
    t = x * LOG2E + SHIFTER
    k = t - SHIFTER
    r = (x - k * LN2_HI) - k * LN2_LO
    p = C12 + r * C13
    p = C11 + r * p
    p = C10 + r * p
    p = C9 + r * p
    p = C8 + r * p
    p = C7 + r * p
    p = C6 + r * p
    p = C5 + r * p
    p = C4 + r * p
    p = C3 + r * p
    p = C2 + r * p
    p = C1 + r * p
    p = C0 + r * p
    two_k = _bits_float((_float_bits(t) - SHIFTER_BITS + 1023) << 52)
    return p * two_k

"""The one set of numba options every kernel function is compiled with, as three decorators.

``error_model="numpy"``: a division by zero gives inf or nan (then flagged as non-finite by the
kernel) instead of raising inside a parallel loop, and saves the checks. No ``fastmath``, not
even contraction: LLVM would fuse ``a*b + c`` differently in the vectorised fast path and the
scalar exact path, and they must agree bit for bit (fused multiply-adds are written out where
they pay, in :func:`drillmc.kernel.fastexp.exp`). ``cache=True``: compiled code is kept on disk,
so a warm start does not compile.
"""

from numba import njit

OPTIONS = {"cache": True, "error_model": "numpy"}
"""Shared by every kernel function (and by the speed-of-light kernel in ``benchmarks/``)."""

kernel_function = njit(**OPTIONS)
"""Decorator for the kernel's larger scalar functions (the exact path, the drivers)."""

kernel_inline = njit(inline="always", **OPTIONS)
"""Decorator for the small functions of the fast path: inlined in numba's IR, so that a loop over
lanes calling them has no call left in it and LLVM can vectorise it (LLVM's own inliner gives up
on the RK4 step, whose four stages are too large for its threshold)."""

kernel_entry = njit(parallel=True, nogil=True, **OPTIONS)
"""Decorator for the block driver: threads over samples, the GIL released."""

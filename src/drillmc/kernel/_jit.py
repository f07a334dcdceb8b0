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

kernel_inline = njit(**OPTIONS)
"""Decorator for the small functions of the fast path. They are left to LLVM's inliner, which
inlines them once numba links a caller's module (the kernel's rate is the same as with numba's
IR-level ``inline="always"``, and its results bit for bit): IR-level inlining retyped every
inlined body at every call site and cost 6 of the 21 s of a cold start."""

kernel_entry = njit(parallel=True, nogil=True, **OPTIONS)
"""Decorator for the block driver: threads over samples, the GIL released."""

"""The one set of numba options every kernel function is compiled with.

``error_model="numpy"``: a division by zero gives inf or nan (then flagged as non-finite by the
kernel) instead of raising inside a parallel loop, and saves the checks. ``cache=True``: compiled
code is kept on disk, so a warm start does not compile.
"""

from numba import njit

kernel_function = njit(cache=True, error_model="numpy")
"""Decorator for the kernel's larger scalar functions (the exact path, the drivers)."""

kernel_inline = njit(cache=True, error_model="numpy", inline="always")
"""Decorator for the small functions of the fast path: inlined in numba's IR, so that a loop over
lanes calling them has no call left in it and LLVM can vectorise it (LLVM's own inliner gives up
on the RK4 step, whose four stages are too large for its threshold)."""

kernel_entry = njit(parallel=True, nogil=True, cache=True, error_model="numpy")
"""Decorator for the block driver: threads over samples, the GIL released."""

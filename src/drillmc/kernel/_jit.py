"""The one set of numba options every kernel function is compiled with, as two decorators.

``error_model="numpy"``: a division by zero gives inf or nan (then flagged as non-finite by the
kernel) instead of raising inside a parallel loop, and saves the checks. No ``fastmath``, not
even contraction: LLVM would fuse ``a*b + c`` differently in the vectorised fast path and the
scalar exact path, and they must agree bit for bit (fused multiply-adds are written out where
they pay, in :func:`drillmc.kernel.fastexp.exp`). The entry's compiled code is kept on disk
(:mod:`drillmc.kernel._cache`: numba's cache, keyed on every module compiled into the kernel, not
only the entry's), so a warm start does not compile.
"""

from numba import njit
from numba.extending import register_jitable

from ._cache import enable
from ._deferred import compiles_deferred

OPTIONS = {"cache": True, "error_model": "numpy"}
"""Shared by every kernel function (and by the speed-of-light kernels in ``benchmarks/``, whose
entries are :func:`cached` as the kernel's are: they compile the kernel's functions in)."""


def cached(dispatcher):
    """Re-cache a numba dispatcher on disk under every module compiled into it
    (:class:`drillmc.kernel._cache.SourceTreeCache`), its compiles emitting machine code for the
    entry alone (:mod:`drillmc.kernel._deferred`): the decorator above ``@njit`` of an entry that
    compiles kernel functions in."""
    return compiles_deferred(enable(dispatcher))


CALLEE_OPTIONS = {"error_model": "numpy", "no_cfunc_wrapper": True}
"""Every kernel function's but the entry's (:data:`kernel_function`, and the laws', tops' and
physics' overloads): numba's error model as the entry's, and no C wrapper (numba builds one for
every function it may hand to C; a callee compiled into its caller is never handed, and the
wrappers were 0.8 s of a chain kernel's cold start)."""

kernel_function = register_jitable(**CALLEE_OPTIONS)
"""Decorator for every kernel function but the entry: compiled into its caller (a numba
overload), so that only the entry is a dispatcher with a library of its own, and left to LLVM's
inliner, which inlines the small ones into the lane loops and vectorises those. Numba's IR-level
``inline="always"`` retyped every inlined body at every call site (6 of the 21 s a cold start
took), and a dispatcher per function emitted machine code for each (0.8 s more); the kernel's
rate and results are the same either way, bit for bit."""


def kernel_entry(fn):
    """Decorator for a block driver: threads over samples, the GIL released, cached on disk
    under every module compiled into it (:class:`drillmc.kernel._cache.SourceTreeCache`)."""
    return cached(njit(parallel=True, nogil=True, error_model=OPTIONS["error_model"])(fn))

"""Machine code for the kernel's entries only: its callees' LLVM modules are linked, not compiled.

Numba compiles every function a kernel entry calls (each law, top, RK4 stage, ...) into a library
of its own, and *finalizes* each one: it links the callee's own callees into it, runs LLVM's
module optimisation over the result and emits machine code for it. The caller then links the
callee's module and does it all again, one level up. The chain kernel is six calls deep, so its
innermost functions were optimised and turned into machine code six times, and a parallel entry's
three wrappers (the gufunc, its wrapper and the thread pool's) each did the whole body again. Of a
4-sample chain run's 17 s cold start, 9.8 s were LLVM, and most of that was this repetition.

While a kernel entry compiles (:func:`deferring`), a library that numba finalizes only links its
callees' modules; its module optimisation and machine code are *deferred* until something needs
them: a pointer to a function it defines (the entry's wrapper, the gufunc's), its object code (the
on-disk cache), its assembly. A callee's library, which nothing calls but through its callers'
linked copies, is never optimised alone: its caller optimises it once, inlined where LLVM
chooses, with the same passes as before, so the kernel's machine code does the same arithmetic
(no fast-math, no contraction: LLVM's passes keep every floating-point result) and the results
are the same bit for bit (``tests/test_deferred.py``).

A function's *environment* (a global the runtime fills with a pointer) is filled when the
function's code is first in the execution engine: a deferred library's is filled when a caller
that linked it is. A library that numba finalizes outside :func:`deferring` (any other numba
code in the process) is finalized as numba does it.

The patch is to numba's ``JITCodeLibrary`` and ``JITCPUCodegen``, and it is installed only where
the numba methods it stands in for or relies on are, to the character, those it was written
against (:data:`REVIEWED`, the digest of their source: numba 0.68); under any other numba every
library is finalized as numba does it, and the kernels compile as before this module.
``DRILLMC_DEFER_LINKING=0`` leaves numba alone, too.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import inspect
import os
import threading

from numba.core import codegen as _codegen

_Library = getattr(_codegen, "JITCodeLibrary", None)
_Codegen = getattr(_codegen, "JITCPUCodegen", None)

#: A parallel entry's loop body (numba's gufunc), and the prefixes of a Python wrapper's symbol
#: (numba's mangled and older plain spellings).
_GUFUNC, _PYTHON_WRAPPER = "__numba_parfor_gufunc", ("_ZN7cpython", "cpython.")

_state = threading.local()
_pending_env: dict[str, object] = {}  # environments whose global no code in the engine defines yet


def _active() -> bool:
    return getattr(_state, "depth", 0) > 0


@contextlib.contextmanager
def deferring():
    """Defer the optimisation and machine code of every library finalized inside (see above)."""
    _state.depth = getattr(_state, "depth", 0) + 1
    try:
        yield
    finally:
        _state.depth -= 1


def _write_env(engine, name: str, env) -> bool:
    address = engine.get_global_value_address(name)
    if not address:
        return False
    (ctypes.c_void_p * 1).from_address(address)[0] = ctypes.c_void_p(id(env))
    return True


#: The digests of numba's sources (:func:`numba_digest`) the patch was reviewed against.
REVIEWED = frozenset({"231ff05efe33a0de"})  # numba 0.68.1


def numba_digest() -> str | None:
    """The digest of numba's own methods that the patch replaces or relies on (their source), or
    ``None`` where one is missing; taken before the patch is installed (:data:`DIGEST`)."""
    library = _codegen.CPUCodeLibrary
    try:
        methods = (library.finalize, library._finalize_final_module,
                   library._get_module_for_linking, library.add_linking_library,
                   _Library.get_pointer_to_function, _Codegen.set_env)  # fmt: skip
        sources = [inspect.getsource(method) for method in methods]
    except (AttributeError, OSError, TypeError):
        return None
    return hashlib.sha256("".join(sources).encode()).hexdigest()[:16]


def _install() -> bool:
    if _Library is None or _Codegen is None or os.environ.get("DRILLMC_DEFER_LINKING") == "0":
        return False
    if DIGEST not in REVIEWED:
        return False

    finalize = _Library.finalize
    pointer = _Library.get_pointer_to_function
    finalize_module = _Library._finalize_final_module

    def complete(self) -> None:
        """Optimise the deferred library's module and emit its machine code, as numba would
        have at finalize."""
        if self.__dict__.pop("_drillmc_deferred", False):
            self._optimize_final_module()
            self._final_module.verify()
            self._finalize_final_module()

    def deferred_finalize(self) -> None:
        if not _active():
            return finalize(self)
        _codegen.require_global_compiler_lock()
        self._codegen._check_llvm_bugs()
        self._raise_if_finalized()
        seen = set()
        for library in self._linking_libraries:  # numba's linking, in numba's order
            if library not in seen:
                self._reload_init.update(library._reload_init)
                seen.add(library)
                self._final_module.link_in(library._get_module_for_linking(), preserve=True)
        self._drillmc_deferred = True
        self._finalized = True

    def get_pointer_to_function(self, name: str) -> int:
        self._ensure_finalized()
        if self.__dict__.get("_drillmc_deferred"):
            try:
                defined = not self._final_module.get_function(name).is_declaration
            except NameError:
                defined = False
            if not defined:  # what numba's answers for a symbol the library does not define
                return 0
            if self.name.startswith(_GUFUNC) and name.startswith(_PYTHON_WRAPPER):
                return 0  # a parfor body's Python wrapper: numba asks, and never calls it
            complete(self)
        return pointer(self, name)

    def completing(method):
        def completed(self, *args, **kwargs):
            self._ensure_finalized()
            complete(self)
            return method(self, *args, **kwargs)

        completed.__name__, completed.__doc__ = method.__name__, method.__doc__
        return completed

    def finalize_final_module(self) -> None:
        finalize_module(self)
        engine = self._codegen._engine
        for name in [n for n in _pending_env if _write_env(engine, n, _pending_env[n])]:
            del _pending_env[name]

    def set_env(self, env_name: str, env) -> None:
        if not _write_env(self._engine, env_name, env):
            _pending_env[env_name] = env  # a deferred library's: filled with its caller's code

    _Library.finalize = deferred_finalize
    _Library.get_pointer_to_function = get_pointer_to_function
    _Library._finalize_final_module = finalize_final_module
    for name in ("serialize_using_object_code", "get_llvm_str", "get_asm_str"):
        setattr(_Library, name, completing(getattr(_Library, name)))
    _Library.has_dynamic_globals = property(completing(_Library.has_dynamic_globals.fget))
    _Codegen.set_env = set_env
    return True


DIGEST = numba_digest()
"""This process's numba's digest (:func:`numba_digest`)."""
INSTALLED = _install()
"""Whether numba's libraries defer as described above (otherwise :func:`deferring` changes
nothing)."""


def compiles_deferred(dispatcher):
    """``dispatcher`` (a numba ``Dispatcher``), its compiles :func:`deferring`; a plain function
    (``NUMBA_DISABLE_JIT``) is returned as it is."""
    compile_ = getattr(dispatcher, "compile", None)
    if compile_ is None or not INSTALLED:
        return dispatcher

    def compile(sig):
        with deferring():
            return compile_(sig)

    dispatcher.compile = compile
    return dispatcher

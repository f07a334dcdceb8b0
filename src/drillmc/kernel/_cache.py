"""numba's on-disk cache, keyed on every module compiled into a kernel, not only the entry's.

numba's own cache (``cache=True``) stamps a dispatcher's index with its entry's source file and
keys each entry by the entry's bytecode: a function the entry calls from another module (a law's
slip torque, a top's rates, ``kernel/rk4``) or a constant it reads from one (``kernel/layout``)
can change and the old machine code is loaded. :class:`SourceTreeCache` is numba's
:class:`~numba.core.caching.FunctionCache` (the same locators, so ``NUMBA_CACHE_DIR`` and the
in-tree ``__pycache__`` work as before) whose entries carry a *manifest*, derived, not listed:

- every Python function compiled into the kernel is recorded while numba compiles it (a
  listener on numba's ``numba:compile`` events, nested: a callee's functions are its caller's),
  and every library the kernel links (its callees compiled earlier in the process, or loaded
  from this cache with their own manifest) adds its functions;
- the manifest holds the SHA-256 of each of their source files, and a digest of each plain value
  (number, string, tuple, array) they read from a module's globals, or as an attribute of a
  module global (``layout.LANES``): numba freezes those into the machine code, and they may be
  imported from a module nothing compiled comes from (``schema``);
- and the file each of their modules is imported from: an entry is keyed by its entry's file
  (where it is kept) and its signature, which names a plugin's law or top by its module and
  class (:mod:`drillmc.plugins`), not by the file; another copy of the plugin (another
  environment's, a checkout on ``PYTHONPATH``) is another file, and a miss.

Loading an entry recomputes the manifest's digests (a few dozen files, a millisecond or two);
any difference is a miss, and the kernel compiles afresh and replaces the entry. numba's own
package is left out: its version is part of every cache index already. An index that names a
class which no longer imports (a plugin's columns tuple, its package uninstalled) is read as an
empty one: its kernels compile afresh and the index is written anew, without it.

Not covered: a value a typing function computes and closes over in its implementation that
comes from outside every recorded module (the registry's laws and tops are functions, which are
recorded); an ``@intrinsic``'s code generator, which compiles no Python function.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import sys
import weakref
from types import CodeType, FunctionType, ModuleType

import numba
import numpy as np
from numba.core import event
from numba.core.caching import CompileResultCacheImpl, FunctionCache, IndexDataCacheFile

#: The manifest's format; an entry of another is stale.
FORMAT = 2
_NUMBA_DIR = os.path.dirname(os.path.abspath(numba.__file__)) + os.sep

# What each library the kernel may link was compiled from: the set of Python functions compiled
# into it (recorded at compile time) or, for one loaded from this cache, its manifest.
_SOURCES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class _Recorder(event.Listener):
    """Records, per dispatcher compile, the Python functions compiled inside it (numba compiles
    under its global lock, so the compiles nest on one stack)."""

    def __init__(self) -> None:
        self.frames: list[set] = []

    def on_start(self, ev) -> None:
        self.frames.append(set())

    def on_end(self, ev) -> None:
        functions = self.frames.pop() if self.frames else set()
        dispatcher = ev.data["dispatcher"]
        py_func = getattr(dispatcher, "py_func", None)
        if isinstance(py_func, FunctionType):
            functions.add(py_func)
        for cres in list(getattr(dispatcher, "overloads", {}).values()):
            library = getattr(cres, "library", None)
            if library is not None and library not in _SOURCES:
                _SOURCES[library] = functions
        if self.frames:
            self.frames[-1] |= functions


_RECORDER = _Recorder()
event.register("numba:compile", _RECORDER)


def _tracked(path: str) -> bool:
    return path.endswith(".py") and os.path.isfile(path) and not os.path.abspath(
        path).startswith(_NUMBA_DIR)  # fmt: skip


def _file_digest(path: str) -> str | None:
    try:
        with open(path, "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()
    except OSError:
        return None


def _value_digest(value, depth: int = 0) -> str | None:
    """A digest of a value numba freezes into machine code, ``None`` for anything else
    (functions and classes: compiled ones are recorded by their file, types are in the
    signature)."""
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes)):
        return f"{type(value).__name__}:{value!r}"
    if isinstance(value, (np.ndarray, np.generic)):
        a = np.asarray(value)
        if a.dtype.hasobject:
            return None
        h = hashlib.sha256(np.ascontiguousarray(a).view(np.uint8).tobytes()).hexdigest()
        return f"array:{a.dtype.str}:{a.shape}:{h}"
    if isinstance(value, tuple) and depth < 4:
        parts = [_value_digest(v, depth + 1) for v in value]
        return "tuple:(" + ",".join("?" if p is None else p for p in parts) + ")"
    return None


def _names(code: CodeType) -> set[str]:
    """Every global or attribute name a code object and the code nested in it read."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, CodeType):
            names |= _names(const)
    return names


_MISSING = object()


def _module(name: str) -> ModuleType | None:
    """The module ``name``, imported if it is not yet; ``None`` if it is gone."""
    mod = sys.modules.get(name)
    if mod is None:
        try:
            mod = importlib.import_module(name)
        except Exception:  # noqa: BLE001 - a module gone is a stale entry
            return None
    return mod


def _module_file(mod: ModuleType | None) -> str | None:
    """The real path of the file ``mod`` was imported from (``None``: none)."""
    path = getattr(mod, "__file__", None)
    return os.path.realpath(path) if isinstance(path, str) else None


def _lookup(module: str, name: str, attr: str):
    mod = _module(module)
    if mod is None:
        return _MISSING
    value = mod.__dict__.get(name, _MISSING)
    if attr and value is not _MISSING:
        value = getattr(value, attr, _MISSING)
    return value


def manifest(functions, nested=()) -> dict:
    """The manifest of a kernel compiled from ``functions`` (and linking libraries whose
    manifests are ``nested``): ``{"format", "files": {path: sha256}, "values": {(module, name,
    attr): digest}, "modules": {module: the real path of its file}}``."""
    files: dict[str, str] = {}
    values: dict[tuple[str, str, str], str] = {}
    modules: dict[str, str] = {}
    for m in nested:
        files.update(m["files"])
        values.update(m["values"])
        modules.update(m["modules"])
    for fn in functions:
        path = fn.__code__.co_filename
        if not _tracked(path):
            continue
        if path not in files:
            digest = _file_digest(path)
            if digest is not None:
                files[path] = digest
        module = sys.modules.get(fn.__module__ or "")
        if module is None or module.__dict__ is not fn.__globals__:
            continue  # generated code: no module to find its globals in again
        origin = _module_file(module)
        if origin is not None:
            modules[fn.__module__] = origin
        names = _names(fn.__code__)
        for name in names:
            value = fn.__globals__.get(name, _MISSING)
            if value is _MISSING:
                continue
            if isinstance(value, ModuleType):
                if value.__name__.split(".")[0] in ("numba", "numpy"):
                    continue
                for attr in names:
                    digest = _value_digest(getattr(value, attr, None))
                    if hasattr(value, attr) and digest is not None:
                        values[(fn.__module__, name, attr)] = digest
                continue
            digest = _value_digest(value)
            if digest is not None:
                values[(fn.__module__, name, "")] = digest
    return {"format": FORMAT, "files": files, "values": values, "modules": modules}


def is_fresh(m) -> bool:
    """Every file and value of the manifest ``m`` is as it was when the entry was compiled, and
    each of its modules is imported from the file it was compiled from."""
    if not isinstance(m, dict) or m.get("format") != FORMAT:
        return False
    for path, digest in m["files"].items():
        if _file_digest(path) != digest:
            return False
    for name, path in m["modules"].items():
        if _module_file(_module(name)) != path:
            return False
    for (module, name, attr), digest in m["values"].items():
        value = _lookup(module, name, attr)
        if value is _MISSING or _value_digest(value) != digest:
            return False
    return True


def library_manifest(library) -> dict:
    """The manifest of a compiled library: its own functions' and every library it links."""
    functions: set = set()
    nested = []
    seen: set[int] = set()
    todo = [library]
    while todo:
        lib = todo.pop()
        if id(lib) in seen:
            continue
        seen.add(id(lib))
        sources = _SOURCES.get(lib)
        if isinstance(sources, dict):
            nested.append(sources)
        elif sources is not None:
            functions |= sources
        todo.extend(getattr(lib, "_linking_libraries", ()))
    return manifest(functions, nested)


class _Impl(CompileResultCacheImpl):
    """numba's compile-result cache with the manifest beside each entry."""

    def get_filename_base(self, fullname: str, abiflags: str) -> str:
        # Its own index and data files: numba's plain cache's never read as these.
        return "tree-" + super().get_filename_base(fullname, abiflags)

    def reduce(self, cres):
        return library_manifest(cres.library), super().reduce(cres)

    def rebuild(self, target_context, payload):
        if not (isinstance(payload, tuple) and len(payload) == 2 and is_fresh(payload[0])):
            return None  # stale: numba compiles afresh and overwrites the entry
        m, reduced = payload
        cres = super().rebuild(target_context, reduced)
        _SOURCES[cres.library] = m
        return cres


class _IndexFile(IndexDataCacheFile):
    """numba's index and data files, but an index that cannot be read back because it names a
    class that no longer imports (a plugin's columns tuple in a signature, the plugin gone, or
    renamed) is an empty index rather than an error: every kernel run from it would raise."""

    def _load_index(self):
        try:
            return super()._load_index()
        except OSError:
            raise
        except Exception:  # noqa: BLE001 - unpickling a signature runs the plugin's imports
            return {}


class SourceTreeCache(FunctionCache):
    """A dispatcher's on-disk cache whose entries are valid while every module compiled into
    them is unchanged and imported from the same file (module docstring)."""

    _impl_class = _Impl

    def __init__(self, py_func) -> None:
        super().__init__(py_func)
        self._cache_file.__class__ = _IndexFile


def enable(dispatcher):
    """Cache ``dispatcher`` (a numba ``Dispatcher``) on disk with :class:`SourceTreeCache`; a
    plain function (``NUMBA_DISABLE_JIT``) is returned as it is."""
    if not isinstance(dispatcher, numba.core.dispatcher.Dispatcher):
        return dispatcher
    dispatcher._cache = SourceTreeCache(dispatcher.py_func)
    return dispatcher

"""Memory: what a run will hold, against what this process may have.

:func:`memory_needed` counts, by the setting that drives it, the memory a run of a configuration
holds (:mod:`drillmc.ensemble`, :mod:`drillmc.store`, :mod:`drillmc.kernel`); it is what
``drillmc run`` checks (:func:`check_memory`) before it samples or allocates anything, so that a
run too large for the machine is refused in one line instead of failing with a ``MemoryError``
(or being killed) part of the way through. :func:`memory_available` is the least of the limits
this process is under: the physical memory available, the address space left under ``ulimit -v``
(``RLIMIT_AS``), and the memory left under the process's cgroup limit (a container's, a batch
job's), whichever are set.

The figures count the large arrays and are meant not to undercount them; they are not exact to
the byte (Python objects, HDF5's own buffers and numba's compiled code are in the margin).

A user's data file (a measured record, a parameter table) is counted the same way before it is
read (:func:`check_data`): its bytes, which :mod:`drillmc.datafile` reads whole, and, once they
are in memory, the values they can hold (one row a line at most), before any is parsed.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from .errors import ConfigError
from .schema import SUMMARY_NAMES

try:
    import resource
except ImportError:  # not on Windows
    resource = None  # type: ignore[assignment]

#: Per-sample summary columns (:data:`drillmc.schema.SUMMARY_NAMES`).
N_SUMMARY = len(SUMMARY_NAMES)
#: The kernel's state slab: ``(groups, N_STATE, LANES)`` float64 (:func:`drillmc.kernel.start`;
#: not imported, which would import numba; a test holds the two equal).
N_STATE, LANES = 25, 64
#: The kernel's per-thread scratch of one group of lanes (parameters 19 rows, state 21, work 9,
#: and two tiles of 64 output times) [bytes].
THREAD_SCRATCH = (19 + 21 + 9 + 2 * 64) * LANES * 8
#: What a Python list entry of a small tuple or integer costs, roughly [bytes].
LIST_ENTRY = 128
#: The run must fit with this factor and this many bytes to spare.
MARGIN_FACTOR = 1.25
MARGIN_BYTES = 200 * 10**6

#: glibc's ``mallopt`` parameters (``malloc.h``): the size from which an allocation is mapped
#: afresh, and the freed memory at the heap's top returned to the system beyond it.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: :func:`reuse_freed_memory`'s: arrays up to glibc's largest mapping threshold on 64 bits come
#: from the heap, and up to this much freed heap is kept [bytes].
HEAP_ARRAYS, HEAP_KEPT = 32 * 2**20, 512 * 2**20

#: The settings :func:`memory_needed` keys its figures by.
KEYS = (
    "simulation.t_end",
    "simulation.n_samples",
    "output.chunk_samples",
    "output.chunk_times",
    "drive.top_speed",
)
#: The copies of a measured drive's knots (time and speed, float64) a run holds at most: the
#: configuration's, the kernel's table of them, and on ``--resume`` the file's /drive read back
#: (twice: checked, and as the stored configuration's), and its comparison with the new one's.
DRIVE_COPIES = 5
#: Reading a data file must fit with :data:`MARGIN_FACTOR` and this many bytes to spare (less
#: than a run's: what follows the reading, a run, is checked with its own margin).
DATA_MARGIN_BYTES = 20 * 10**6
#: Reading a data file: bytes per value parsed (the float64 value, and as much again for the
#: array's growth while it is parsed, or for a copy in another dtype or order).
VALUE_BYTES = 16


class Config(Protocol):
    """What this module reads of a validated configuration (a :class:`drillmc.config.Config`).

    A protocol, not the class: :mod:`drillmc.config` reads its data files through
    :mod:`drillmc.datafile`, which counts them here (:func:`check_data`), so this module stands
    below the configuration and imports nothing of it.
    """

    @property
    def n_samples(self) -> int: ...
    @property
    def n_times(self) -> int: ...
    @property
    def chunk_samples(self) -> int: ...
    @property
    def chunk_times(self) -> int: ...
    @property
    def dtype(self) -> str: ...
    @property
    def compression(self) -> str: ...
    @property
    def speeds(self) -> str: ...
    @property
    def trajectories(self) -> bool: ...
    @property
    def model(self) -> Any: ...  # a drillmc.models model: names, summaries, outputs, n_inertias
    @property
    def drive(self) -> Any: ...  # its measured knots' .time, if any


@dataclass(frozen=True)
class _Item:
    key: str  # the setting that drives it
    nbytes: int
    what: str  # for a message: what it is
    hint: str  # for a message: what to change


def reuse_freed_memory() -> bool:
    """Have glibc's ``malloc`` serve arrays up to :data:`HEAP_ARRAYS` from freed memory it
    keeps, instead of mapping fresh pages for each and returning them when it is freed.

    A calibration allocates the same arrays every generation, a few megabytes each (the
    candidates' signals, their filtered copies); by glibc's default each is mapped afresh and
    each of its pages faults on first touch: 295,000 page faults in 20 generations of a
    two-inertia fit, against 52,000 with this (the same peak memory). Whatever the process
    frees is kept for its next arrays, up to :data:`HEAP_KEPT`.

    Returns
    -------
    bool
        Whether it was set: ``False`` where the C library has no ``mallopt`` (not glibc).
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc: its allocator's own rules stand
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, HEAP_ARRAYS)) and bool(
        mallopt(_M_TRIM_THRESHOLD, HEAP_KEPT)
    )


def memory_needed(config: Config, *, in_memory: bool) -> dict[str, int]:
    """The memory a run of ``config`` holds at most, by the setting that drives it [bytes].

    ``drillmc run`` checks this (:func:`check_memory`) before it samples or allocates anything.

    Parameters
    ----------
    config
        A validated configuration.
    in_memory
        The run keeps its results in memory (``drillmc.run(config)`` with no path) rather than
        writing them to a file.

    Returns
    -------
    dict
        Bytes by setting (:data:`KEYS`):

        ``"simulation.t_end"``
            The time grid (16 bytes an output time: the grid and the integers it is made
            from), a whole block's trajectories (``2 x min(chunk_samples, n_samples) x n_times``
            values: a block is integrated again in one piece if one of its samples fails, and
            read whole to check it when a run is resumed), and the list of windows.
        ``"output.chunk_samples"``, ``"output.chunk_times"``
            The run's buffers: two windows of both trajectories, ``min(chunk_samples,
            n_samples) x min(chunk_times, n_times)`` values each, and for a file the padding
            chunk (and HDF5's filter buffers under gzip), under whichever of the two settings
            exceeds its default more; under ``output.chunk_samples`` also a block's parameters,
            kernel state and summaries.
        ``"drive.top_speed"``
            A measured drive's knots, time and speed in float64, in :data:`DRIVE_COPIES`
            copies (0 without one).
        ``"simulation.n_samples"``
            The parameter matrix (13 float64 a sample); what the result holds: its parameters
            (13 a sample, read twice from a file: once to read its configuration back) and
            per-sample summaries (11 a sample, and in memory the store's matrix of them too);
            the bookkeeping of blocks; and ``in_memory``: the whole trajectories, ``2 x
            n_samples x n_times`` values of ``output.dtype``.
    """
    totals = dict.fromkeys(KEYS, 0)
    for item in _items(config, in_memory=in_memory):
        totals[item.key] += item.nbytes
    return totals


def memory_available() -> int:
    """The memory this process may still take [bytes]: the least of the physical memory
    available (``MemAvailable`` of ``/proc/meminfo``, else ``sysconf``), the address space left
    under ``ulimit -v`` (``RLIMIT_AS`` less this process's ``VmSize``; unlimited: no limit),
    and what is left under the process's cgroup memory limit, if any; ``sys.maxsize`` if none
    of them can be read."""
    limits = _limits()
    return min(nbytes for nbytes, _ in limits) if limits else sys.maxsize


def check_memory(config: Config, *, in_memory: bool) -> None:
    """Refuse a run of ``config`` that would not fit the memory this process may have.

    The run must fit with a margin: ``need * MARGIN_FACTOR + MARGIN_BYTES`` bytes.

    Parameters
    ----------
    config
        A validated configuration.
    in_memory
        As for :func:`memory_needed`.

    Raises
    ------
    ConfigError
        Naming the setting that needs the most memory, what it holds, how much the process can
        have under which limit (physical memory, ``ulimit -v``, cgroup), and what to change.
    """
    limits = _limits()
    if not limits:
        return
    items = _items(config, in_memory=in_memory)
    need = sum(item.nbytes for item in items)
    wanted = math.ceil(need * MARGIN_FACTOR) + MARGIN_BYTES
    have, where = min(limits)
    if wanted <= have:
        return
    totals = memory_needed(config, in_memory=in_memory)
    key = max(totals, key=lambda k: totals[k])
    mine = sorted((i for i in items if i.key == key), key=lambda i: -i.nbytes)
    parts = "; ".join(f"{i.what}: {_size(i.nbytes)}" for i in mine[:2] if i.nbytes)
    raise ConfigError(
        key,
        f"the run needs about {_size(need)} of memory ({parts}), {_size(wanted)} with a safety "
        f"margin, and this process can have {_size(have)} ({where}); {mine[0].hint}",
    )


def check_data(what: str, nbytes: int, values: int = 0, *, key: str) -> None:
    """Refuse to read a data file that would not fit the memory this process may have.

    The file's ``nbytes`` (read whole) and ``values`` float64 values parsed from it
    (:data:`VALUE_BYTES` each) must fit, times :data:`MARGIN_FACTOR` and
    :data:`DATA_MARGIN_BYTES` to spare; a file is checked before it is read (``values`` 0) and
    again, its bytes in memory, before its values are parsed.

    Parameters
    ----------
    what
        What is read, for the message: ``"reading 'drive.csv'"``.
    key
        The setting or option that named the file.

    Raises
    ------
    ConfigError
        Keyed ``key``: how much the file and its values need, and how much this process can
        have under which limit.
    """
    need = nbytes + VALUE_BYTES * values
    wanted = math.ceil(need * MARGIN_FACTOR) + DATA_MARGIN_BYTES
    limits = _limits()
    if not limits or wanted <= min(limits)[0]:
        return
    have, where = min(limits)
    parts = f"its {_size(nbytes)}" + (
        f" and up to {values:,} values parsed from them" if values else ""
    )
    raise ConfigError(
        key,
        f"{what} needs about {_size(need)} of memory ({parts}), {_size(wanted)} with a safety "
        f"margin, and this process can have {_size(have)} ({where}); give a smaller file",
    )


# --------------------------------------------------------------------------------------------
# What a run holds


#: What to change, for a message: to lower what the run's length drives, its chunks, its samples.
_LONGER = "lower simulation.t_end or raise simulation.output_dt"
_CHUNKS = "lower output.chunk_samples or output.chunk_times (the defaults are 128 x 1024)"
_SAMPLES = "lower simulation.n_samples"


@dataclass(frozen=True)
class _Sizes:
    """The sizes of a run's arrays that the items are counted from."""

    n: int  # samples
    n_times: int  # output times
    itemsize: int  # bytes of a stored trajectory value (output.dtype)
    dtype: str  # output.dtype
    rows: int  # samples of a block (chunk_samples, clipped to the run)
    width: int  # output times of a window (chunk_times, clipped to the run)
    n_par: int  # parameters a sample (the model's columns)
    n_summary: int  # per-sample summaries (the model's)
    n_out: int  # trajectories the kernel computes, each (sample, time) array counted once

    @property
    def chunk(self) -> int:
        """Bytes of one window of one trajectory: ``rows x width`` values."""
        return self.rows * self.width * self.itemsize


def _sizes(config: Config) -> _Sizes:
    """The sizes of ``config``'s run that its memory is counted from."""
    return _Sizes(
        n=config.n_samples,
        n_times=config.n_times,
        itemsize=np.dtype(config.dtype).itemsize,
        dtype=config.dtype,
        rows=min(config.chunk_samples, config.n_samples),
        width=min(config.chunk_times, config.n_times),
        n_par=len(config.matrix_names),
        n_summary=len(config.summaries),  # the module's N_SUMMARY is the paper model's
        # a chain's speeds: one per inertia; the paper's model has two
        n_out=sum(
            config.model.n_inertias if f.dims else 1
            for f in config.model.outputs(config.speeds == "all")
        ),
    )


def _items(config: Config, *, in_memory: bool) -> list[_Item]:
    """Every large array a run of ``config`` holds, by the setting that drives it, in the order
    :func:`check_memory` names them."""
    s = _sizes(config)
    return [
        *_time_items(s),
        _buffer_item(s, config, in_memory=in_memory),
        _block_item(s),
        *_sample_items(s, config, in_memory=in_memory),
        *_drive_items(config),
        *_held_items(s, config, in_memory=in_memory),
    ]


def _time_items(s: _Sizes) -> list[_Item]:
    """What the run's length drives (``simulation.t_end``): the time grid, a whole block's
    trajectories and the list of windows."""
    n_windows = -(-s.n_times // s.width)
    return [
        _Item(
            "simulation.t_end",
            16 * s.n_times,
            f"the time grid of {s.n_times:,} output times",
            _LONGER,
        ),
        _Item(
            "simulation.t_end",
            s.n_out * s.rows * s.n_times * s.itemsize + s.rows * s.n_summary * 8,
            f"a whole block's trajectories, {_count(s.rows, 'sample')} x {s.n_times:,} times of "
            f"{s.dtype}, computed in one piece to blank a failed sample",
            f"{_LONGER}, or lower output.chunk_samples (the samples of a block)",
        ),
        _Item(
            "simulation.t_end",
            n_windows * LIST_ENTRY,
            f"the list of {n_windows:,} windows of {s.width:,} output times",
            f"{_LONGER}, or raise output.chunk_times (the default is 1024)",
        ),
    ]


def _buffer_item(s: _Sizes, config: Config, *, in_memory: bool) -> _Item:
    """The run's window buffers, under the chunk setting raised furthest above its default."""
    chunk_key = "output.chunk_samples" if s.rows / 128 >= s.width / 1024 else "output.chunk_times"
    buffers = 2 * s.n_out * s.chunk
    which = "both trajectories" if s.n_out == 2 else f"the {s.n_out} trajectories"
    buffer_what = f"two windows of {which}, {s.rows:,} x {s.width:,} {s.dtype} each"
    if not in_memory:
        # the padding chunk (store.Chunks), and under gzip HDF5's chunk and its compressed copy
        buffers += s.chunk * (3 if config.compression == "gzip" else 1)
        buffer_what += ", and the padding chunk"
    return _Item(chunk_key, buffers, buffer_what, _CHUNKS)


def _block_item(s: _Sizes) -> _Item:
    """A block's parameters, the kernel's state of its lanes and summaries, and the kernel
    threads' scratch (``output.chunk_samples``)."""
    groups = -(-s.rows // LANES)
    return _Item(
        "output.chunk_samples",
        s.rows * (s.n_par + 3 * s.n_summary) * 8
        + groups * N_STATE * LANES * 8
        + _threads() * THREAD_SCRATCH,
        f"a block's parameters, kernel state and summaries ({s.rows:,} samples)",
        _CHUNKS,
    )


def _sample_items(s: _Sizes, config: Config, *, in_memory: bool) -> list[_Item]:
    """What the number of samples drives (``simulation.n_samples``): the parameter matrix, the
    result's parameters and summaries, and the list of blocks."""
    n_blocks = -(-s.n // config.chunk_samples)
    return [
        _Item(
            "simulation.n_samples",
            s.n * s.n_par * 8,
            f"the parameter matrix of {s.n:,} samples x {s.n_par} float64",
            _SAMPLES,
        ),
        _Item(
            "simulation.n_samples",
            # the result's parameters and summaries; from a file the parameters are read twice
            # (once to read the stored configuration back), in memory the summaries are held
            # both as the store's matrix and as the result's columns
            s.n * (2 * s.n_par + s.n_summary) * 8
            if not in_memory
            else s.n * (s.n_par + 2 * s.n_summary) * 8,
            f"the result's parameters and per-sample summaries of {s.n:,} samples",
            _SAMPLES,
        ),
        _Item(
            "simulation.n_samples",
            n_blocks * LIST_ENTRY,
            f"the list of {n_blocks:,} blocks",
            f"{_SAMPLES}, or raise output.chunk_samples",
        ),
    ]


def _drive_items(config: Config) -> list[_Item]:
    """A measured drive's knots (``drive.top_speed``), in their copies; none without one."""
    if config.drive is None:
        return []
    knots = len(config.drive.time)
    return [
        _Item(
            "drive.top_speed",
            DRIVE_COPIES * 16 * knots,
            f"the measured drive's {knots:,} knots, time and speed in float64, in up to "
            f"{DRIVE_COPIES} copies",
            "give a record sampled more coarsely, or lower simulation.t_end (only the "
            "record's knots that cover the run are kept)",
        )
    ]


def _held_items(s: _Sizes, config: Config, *, in_memory: bool) -> list[_Item]:
    """The whole trajectories a run in memory holds (``simulation.n_samples``); none for a run
    into a file or one that keeps no trajectories."""
    if not (in_memory and config.trajectories):
        return []
    hint = f"{_SAMPLES}, or write the run to a file (drillmc.run's path)"
    if s.dtype != "float32":
        hint += ", or store float32 (output.dtype)"
    return [
        _Item(
            "simulation.n_samples",
            s.n_out * s.n * s.n_times * s.itemsize,
            f"the trajectories held in memory, {s.n_out} x {s.n:,} samples x {s.n_times:,} "
            f"times of {s.dtype}",
            hint,
        )
    ]


def _threads() -> int:
    """The kernel's thread count as numba will choose it, without importing numba."""
    try:
        return max(1, int(os.environ.get("NUMBA_NUM_THREADS", "")))
    except ValueError:
        return os.cpu_count() or 1


# --------------------------------------------------------------------------------------------
# What this process may have


def _limits() -> list[tuple[int, str]]:
    """Every memory limit that can be read: ``(bytes left, what it is)``."""
    limits = []
    for find in (_physical, _address_space, _cgroup):
        try:
            found = find()
        except (OSError, ValueError):
            found = None
        if found is not None:
            limits.append(found)
    return limits


def _physical() -> tuple[int, str] | None:
    kb = _field(Path("/proc/meminfo"), "MemAvailable")
    if kb is not None:
        return kb * 1024, "the physical memory available"
    try:
        pages = os.sysconf("SC_AVPHYS_PAGES")
        page = os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None
    return (pages * page, "the physical memory free") if pages > 0 and page > 0 else None


def _address_space() -> tuple[int, str] | None:
    if resource is None:
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY or soft < 0:
        return None
    kb = _field(Path("/proc/self/status"), "VmSize")
    mapped = 1024 * kb if kb is not None else 0
    return (
        max(soft - mapped, 0),
        f"ulimit -v {soft // 1024:,} kB, of which this process already maps {_size(mapped)}",
    )


def _cgroup(proc: Path = Path("/proc")) -> tuple[int, str] | None:
    """The least memory left under the limits of this process's cgroup and its ancestors
    (cgroup v2 ``memory.max``, or v1 ``memory.limit_in_bytes``); reclaimable page cache
    (``inactive_file``) counts as left. ``proc``: where procfs is."""
    best: tuple[int, str] | None = None
    for directory, (limit_file, usage_file, inactive) in _cgroup_directories(proc):
        limit = _read_int(directory / limit_file)
        if limit is None or limit >= 2**62:  # "max", or v1's "unlimited" (2**63 - a page)
            continue
        usage = _read_int(directory / usage_file) or 0
        cache = _field(directory / "memory.stat", inactive, separator=" ") or 0
        left = max(limit - usage + cache, 0)
        if best is None or left < best[0]:
            best = (
                left,
                f"the cgroup memory limit {_size(limit)} ({directory / limit_file}), of which "
                f"{_size(max(usage - cache, 0))} is in use",
            )
    return best


_V2 = ("memory.max", "memory.current", "inactive_file")
_V1 = ("memory.limit_in_bytes", "memory.usage_in_bytes", "total_inactive_file")


def _cgroup_directories(proc: Path) -> list[tuple[Path, tuple[str, str, str]]]:
    """This process's memory cgroup directories, its own first and then its ancestors up to
    the mount, with the names of their limit, usage and reclaimable-cache entries."""
    paths: dict[str, str] = {}  # "v2" or "v1" -> the cgroup's path
    for line in (proc / "self" / "cgroup").read_text().splitlines():
        number, _, rest = line.partition(":")
        controllers, _, path = rest.partition(":")
        if number == "0" and controllers == "":
            paths.setdefault("v2", path)
        elif "memory" in controllers.split(","):
            paths["v1"] = path
    mounts: dict[str, tuple[str, str]] = {}  # "v2"/"v1" -> (root within the hierarchy, mount)
    for line in (proc / "self" / "mountinfo").read_text().splitlines():
        fields, _, tail = line.partition(" - ")
        first, second = fields.split(), tail.split()
        if len(first) < 5 or len(second) < 3:
            continue
        root, mount = _unescape(first[3]), _unescape(first[4])
        if second[0] == "cgroup2":
            mounts.setdefault("v2", (root, mount))
        elif second[0] == "cgroup" and "memory" in second[2].split(","):
            mounts.setdefault("v1", (root, mount))
    found = []
    for version, names in (("v1", _V1), ("v2", _V2)):
        if version not in paths or version not in mounts:
            continue
        root, mount = mounts[version]
        path = paths[version]
        relative = os.path.relpath(path, root) if path.startswith(root) else path.lstrip("/")
        top = Path(mount)
        directory = top / relative if relative != "." else top
        if not directory.is_dir():  # a cgroup namespace: the mount is the process's own cgroup
            directory = top
        while True:
            if (directory / names[0]).exists():
                found.append((directory, names))
            if directory == top or directory.parent == directory:
                break
            directory = directory.parent
    return found


def _unescape(field: str) -> str:
    """A mountinfo path, its octal escapes (``\\040`` for a space) undone."""
    return re.sub(r"\\([0-7]{3})", lambda m: chr(int(m.group(1), 8)), field)


def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def _field(path: Path, name: str, *, separator: str = ":") -> int | None:
    """The first number after ``name`` in a ``name: value`` file (``/proc/meminfo``), or
    ``None`` if the file or the line is missing."""
    try:
        text = path.read_text()
    except OSError:
        return None
    for line in text.splitlines():
        key, sep, value = line.partition(separator)
        if sep and key.strip() == name:
            words = value.split()
            return int(words[0]) if words and words[0].isdigit() else None
    return None


def _count(n: int, noun: str) -> str:
    return f"{n:,} {noun}" + ("" if n == 1 else "s")


def _size(nbytes: float) -> str:
    """Bytes as a short decimal figure: ``16.1 GB``."""
    for unit, scale in (("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{int(nbytes)} bytes"

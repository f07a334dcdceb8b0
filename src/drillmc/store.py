"""Where an ensemble's results go: a chunked HDF5 file, or memory (same interface).

HDF5 layout (names are part of the interface; every dataset has ``units`` and ``long_name``)::

    /time                  (time)           float64  s       dimension scale
    /sample                (sample)         int64    1       dimension scale
    /bit_speed             (sample, time)   float32|float64  rad/s   chunked
    /torque_on_bit         (sample, time)   float32|float64  N m     chunked
    /parameters/<name>     (sample)         float64  one per model parameter, fixed ones too
    /summary/<name>        (sample)         int8 flags, int32 counts, float64 otherwise
    /progress/block_done   (block)          int8     1 once a block of samples is written

Root attributes: ``config`` (the effective configuration as TOML), ``drillmc_version``,
``seed``, ``n_samples``, ``n_times``, ``block_size`` and ``complete`` (0 until every sample is
written, then 1). Trajectories are written a block of ``block_size`` samples at a time, a block
being one row of chunks; unwritten values read as NaN (the fill value).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import tomllib
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ._version import __version__
from .config import (
    PARAMETER_LONG_NAMES,
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    Config,
    config_from_dict,
)
from .errors import DrillmcError, StoreError
from .kernel import SUMMARY_NAMES
from .lock import Lock, holder, writer_name
from .sidecar import file_kind, fsync_directory

#: Per-sample summaries: (stored dtype, units, long name).
SUMMARY_META: dict[str, tuple[str, str, str]] = {
    "nonfinite": ("int8", "1", "1 if the state left the finite range (sample excluded)"),
    "stick_slip_before": ("int8", "1", "1 if a stick phase begins in (t_breakaway, t1)"),
    "stick_slip_after": ("int8", "1", "1 if a stick phase begins in [t2, t_end]"),
    "n_stick": ("int32", "1", "number of stick phases after the first break-away"),
    "stuck_fraction": ("float64", "1", "fraction of [0, t_end] spent stuck"),
    "peak_speed": ("float64", "rad/s", "largest bit speed on the output grid"),
    "severity_before": (
        "float64", "1",
        "stick-slip severity (max w - min w)/(2 Omega) over [t1 - 5 s, t1); 0 if the run ends "
        "before that window",
    ),
    "severity_after": (
        "float64", "1", "stick-slip severity (max w - min w)/(2 Omega) over [t_end - 10 s, t_end]",
    ),
    "int_w2": ("float64", "rad2/s", "integral of w^2 over [0, t_end], trapezoidal"),
    "int_T2": ("float64", "N2 m2 s", "integral of T_fb^2 over [0, t_end], trapezoidal"),
    "t_breakaway": ("float64", "s", "first break-away; t_end if the bit never breaks away"),
}  # fmt: skip
assert tuple(SUMMARY_META) == SUMMARY_NAMES

TRAJECTORIES: dict[str, tuple[str, str]] = {
    "bit_speed": ("rad/s", "bit speed"),
    "torque_on_bit": ("N m", "torque on bit"),
}


def n_blocks(n_samples: int, block_size: int) -> int:
    return -(-n_samples // block_size)


def block_slice(i: int, n_samples: int, block_size: int) -> slice:
    """The samples of block ``i``."""
    return slice(i * block_size, min((i + 1) * block_size, n_samples))


@dataclass
class Result:
    """An ensemble's results, from memory or from an open HDF5 file.

    ``bit_speed`` and ``torque_on_bit`` are ``(sample, time)`` arrays [rad/s], [N m] (h5py
    datasets for a file: index them to read); everything else is read into memory.
    """

    config: Config | None
    config_text: str
    time: np.ndarray
    bit_speed: Any
    torque_on_bit: Any
    parameters: dict[str, np.ndarray]
    summary: dict[str, np.ndarray]
    complete: bool
    path: Path | None = None
    block_crc32: np.ndarray | None = None
    version: str = __version__
    _file: h5py.File | None = field(default=None, repr=False)

    @property
    def identity(self) -> str:
        """A digest naming this result: its configuration, the drillmc version that wrote it and
        every block's CRC32 (what an analysis file records as its source)."""
        h = hashlib.sha256()
        h.update(self.config_text.encode() + b"\0" + self.version.encode() + b"\0")
        if self.block_crc32 is not None:
            h.update(np.ascontiguousarray(self.block_crc32, dtype="<u4").tobytes())
        return h.hexdigest()

    @property
    def n_samples(self) -> int:
        return int(self.bit_speed.shape[0])

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> Result:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Blocks:
    """What both stores share: a whole block is its windows (``write_window``), then its
    summaries (``write_summary``), each store's own."""

    def write_block(
        self, i: int, bit_speed: np.ndarray, torque_on_bit: np.ndarray, summary: np.ndarray
    ) -> None:
        """Write block ``i`` whole: :meth:`write_window` over all output times, then
        :meth:`write_summary`."""
        self.write_window(i, 0, bit_speed, torque_on_bit)
        self.write_summary(i, summary)


class MemoryStore(_Blocks):
    """Holds a run in memory; the interface of :class:`HDF5Store`."""

    def __init__(self, config: Config, parameters: np.ndarray) -> None:
        self.config = config
        self.block_size = config.chunk_samples
        n, n_times = config.n_samples, config.n_times
        self.parameters = parameters
        self.arrays = {name: np.full((n, n_times), np.nan, config.dtype) for name in TRAJECTORIES}
        self.summary = np.full((n, len(SUMMARY_NAMES)), np.nan)
        self.done = np.zeros(n_blocks(n, self.block_size), bool)
        self.complete = False

    def write_window(
        self, i: int, k0: int, bit_speed: np.ndarray, torque_on_bit: np.ndarray
    ) -> None:
        rows = block_slice(i, self.config.n_samples, self.block_size)
        cols = slice(k0, k0 + bit_speed.shape[1])
        self.arrays["bit_speed"][rows, cols] = bit_speed
        self.arrays["torque_on_bit"][rows, cols] = torque_on_bit

    def write_summary(self, i: int, summary: np.ndarray) -> None:
        self.summary[block_slice(i, self.config.n_samples, self.block_size)] = summary
        self.done[i] = True

    def done_blocks(self) -> set[int]:
        return set(np.flatnonzero(self.done).tolist())

    def finalize(self) -> None:
        if not self.done.all():
            raise RuntimeError(f"{int((~self.done).sum())} blocks were never computed")
        self.complete = True

    def close(self) -> None:
        pass

    def result(self) -> Result:
        c = self.config
        return Result(
            config=c,
            config_text=c.to_toml(),
            time=output_times(c),
            bit_speed=self.arrays["bit_speed"],
            torque_on_bit=self.arrays["torque_on_bit"],
            parameters={n: self.parameters[:, j].copy() for j, n in enumerate(PARAMETER_NAMES)},
            summary=dict(zip(SUMMARY_NAMES, summary_columns(self.summary), strict=True)),
            complete=self.complete,
        )


_INTEGER = {n for n, (dtype, _, _) in SUMMARY_META.items() if dtype.startswith("int")}


def output_times(config: Config) -> np.ndarray:
    """The output grid ``k * output_dt`` [s], 0 and ``t_end`` included."""
    return np.arange(config.n_times) * config.output_dt


PARTIAL = ".partial"
CREATING = ".creating"
#: Settings that do not change a run's results: ``--resume`` accepts another value.
OPERATIONAL = ("output.fsync",)


def partial_path(path: Path) -> Path:
    """Where a run writes until it is complete: ``OUT.h5.partial``."""
    return path.with_name(path.name + PARTIAL)


def estimated_bytes(config: Config) -> int:
    """Disk space a run's file needs, uncompressed [bytes]."""
    n = config.n_samples
    itemsize = np.dtype(config.dtype).itemsize
    per_sample = 2 * config.n_times * itemsize + 8 * (len(PARAMETER_NAMES) + len(SUMMARY_NAMES))
    return n * per_sample + 8 * config.n_times + 1_000_000


class HDF5Store(_Blocks):
    """Writes a run into a chunked HDF5 file, one block of samples at a time, crash-safely.

    The run writes ``OUT.h5.partial`` and renames it to ``OUT.h5`` once every block is written
    and ``complete = 1``: a file under the output's own name is always complete. The partial
    file's whole layout (every dataset, the parameters; without compression every chunk
    allocated at its final place) is written and flushed before any sample, so that afterwards
    a run writes raw data only, never HDF5 metadata, and a kill at any moment leaves a file that
    opens. Each block is written, flushed, then recorded with its CRC32 in ``/progress`` and
    flushed again; ``--resume`` keeps the recorded blocks whose data still match their CRC32 and
    computes the rest. A lock file (:mod:`drillmc.lock`) keeps a second writer out.
    """

    def __init__(self, file: h5py.File, config: Config, path: Path, lock: Lock) -> None:
        self.file = file
        self.config = config
        self.path = path
        self.partial = partial_path(path)
        self.lock = lock
        self.block_size = config.chunk_samples  # the file's attribute is checked against it
        self.fsync = config.fsync  # off: a power loss may lose blocks (--resume recomputes them)
        # handles looked up once: h5py resolves a path on every f["..."]
        self._trajectories = [file[name] for name in TRAJECTORIES]
        self._summary = [file["summary"][name] for name in SUMMARY_NAMES]
        self._done = file["progress/block_done"]
        self._crc = file["progress/block_crc32"]
        first = self._trajectories[0]
        self._chunks = Chunks(first.chunks, first.dtype, direct=first.compression is None)
        self._block = (-1, 0, 0)  # the block being written: (i, CRC32 so far, next output time)

    @classmethod
    def create(
        cls, path: str | Path, config: Config, parameters: np.ndarray, *, force: bool = False
    ) -> HDF5Store:
        """Start the run of ``config`` (parameter matrix ``parameters``) into ``path``.

        Raises
        ------
        StoreError
            The output (or an interrupted run of it) exists and ``force`` is false, another run
            is writing it, the disk is too small, or the file cannot be created.
        """
        path = Path(path)
        partial = partial_path(path)
        check_writable(path, force=force)
        lock = Lock.acquire(path)  # first: a second run is told who writes, nothing else
        staging = path.with_name(path.name + CREATING)
        try:
            # again, now that no other run can interfere
            preflight(path, config, force=force, locked=True)
            check_writable(staging, force=True)
            if force:
                partial.unlink(missing_ok=True)
            try:
                with h5py.File(staging, "w") as file:
                    _layout(file, config, parameters)
                os.replace(staging, partial)
                file = _open_for_writing(partial)
            except OSError as exc:
                raise StoreError(f"cannot create {str(partial)!r}: {_reason(exc)}") from None
        except BaseException:
            staging.unlink(missing_ok=True)
            lock.release()
            raise
        return cls(file, config, path, lock)

    @classmethod
    def resume(cls, path: str | Path, config: Config, parameters: np.ndarray) -> HDF5Store:
        """Reopen the interrupted run of ``config`` in ``OUT.h5.partial`` to finish it.

        ``parameters`` (the matrix sampled again from the seed) must equal the stored one.

        Raises
        ------
        StoreError
            The partial file is damaged, or holds a different run (the message says what
            differs), or another run is writing it.
        """
        path = Path(path)
        partial = partial_path(path)
        lock = Lock.acquire(path)
        try:
            if os.path.lexists(path):  # finished by another run since we looked
                raise StoreError(f"{str(path)!r} was completed by another run; nothing to resume")
            check_writable(partial, force=True)
            try:
                file = _open_for_writing(partial)
            except OSError as exc:
                raise StoreError(
                    f"{str(partial)!r} cannot be resumed: it is damaged ({_reason(exc)}); start "
                    "over with --force"
                ) from None
            try:
                check_same_run(file, config, partial)
                check_layout(file, partial, resumable=True)
                for j, name in enumerate(PARAMETER_NAMES):
                    if not np.array_equal(file["parameters"][name][:], parameters[:, j]):
                        raise StoreError(
                            f"{str(partial)!r} holds a different run: its parameters.{name} "
                            "differ from those sampled now (a changed parameter table?)"
                        )
                store = cls(file, config, path, lock)
                store._verify()
            except BaseException:
                file.close()
                raise
        except BaseException:
            lock.release()
            raise
        return store

    def _verify(self) -> None:
        """Forget every recorded block whose data no longer match its CRC32."""
        n = self.config.n_samples
        for i in sorted(self.done_blocks()):
            rows = block_slice(i, n, self.block_size)
            try:
                arrays = [ds[rows] for ds in self._trajectories + self._summary]
            except _H5_ERRORS as exc:
                raise StoreError(
                    f"{str(self.partial)!r} cannot be resumed: block {i} is unreadable "
                    f"({_reason(exc)}); start over with --force"
                ) from None
            crc = self._chunks.crc32(arrays[:2])
            if summary_crc32(arrays[2:], crc) != int(self._crc[i]):
                self._done[i] = 0
        self.file.flush()

    def write_window(
        self, i: int, k0: int, bit_speed: np.ndarray, torque_on_bit: np.ndarray
    ) -> None:
        """Write block ``i``'s trajectories at output times ``k0..`` (``(rows, width)`` each).

        A block's windows come in order from ``k0 = 0``, each starting on a chunk boundary;
        the block counts as written only once :meth:`write_summary` records it.
        """
        rows = block_slice(i, self.config.n_samples, self.block_size)
        block, crc, k_next = self._block
        if k0 == 0:
            crc = 0
        elif block != i or k0 != k_next:
            raise RuntimeError(f"block {i}: window at {k0} does not follow the one before")
        with self._failures(rows):
            crc = self._chunks.write(self._trajectories, rows.start, k0,
                                     (bit_speed, torque_on_bit), crc)  # fmt: skip
        self._block = (i, crc, k0 + bit_speed.shape[1])

    def write_summary(self, i: int, summary: np.ndarray) -> None:
        """Write block ``i``'s summaries and record the block, with its CRC32, as written."""
        rows = block_slice(i, self.config.n_samples, self.block_size)
        block, crc, k_next = self._block
        if block != i or k_next != self.config.n_times:
            raise RuntimeError(f"block {i}: its trajectories are not all written")
        columns = summary_columns(summary)
        with self._failures(rows):
            for ds, data in zip(self._summary, columns, strict=True):
                ds[rows] = data
            self._sync()  # the block's data on disk first, then its record
            self._crc[i] = summary_crc32(columns, crc)
            self._done[i] = 1
            self._sync()
        self._block = (-1, 0, 0)

    def _sync(self) -> None:
        """Flush HDF5's buffers to the file and, with ``fsync``, the file to the disk."""
        self.file.flush()
        if self.fsync:
            os.fsync(self.file.id.get_vfd_handle())

    @contextmanager
    def _failures(self, rows: slice) -> Iterator[None]:
        """A failed write as a :class:`StoreError` that says what is kept and what to do."""
        try:
            yield
        except (OSError, RuntimeError) as exc:  # h5py raises RuntimeError for a failed flush
            raise StoreError(
                f"cannot write samples {rows.start}-{rows.stop - 1} to {str(self.partial)!r}: "
                f"{_reason(exc)}; the {self.samples_done()} samples written before are kept: "
                "free space and continue with --resume"
            ) from None

    def done_blocks(self) -> set[int]:
        return set(np.flatnonzero(self._done[:]).tolist())

    def samples_done(self) -> int:
        return samples_in(self.done_blocks(), self.config.n_samples, self.block_size)

    def finalize(self) -> None:
        """Mark the file complete and give it the output's name.

        Raises
        ------
        RuntimeError
            A block is missing (a bug: a run computes every block before it finalizes).
        """
        missing = n_blocks(self.config.n_samples, self.block_size) - len(self.done_blocks())
        if missing:
            raise RuntimeError(f"{missing} blocks of {self.partial} were never written")
        self.file.attrs["complete"] = 1
        self._sync()
        self.file.close()
        os.replace(self.partial, self.path)
        if self.fsync:
            fsync_directory(self.path.parent)

    def close(self) -> None:
        """Close the file (resumable if not complete) and release the lock."""
        self._trajectories, self._summary = [], []
        try:
            if self.file.id.valid:
                self.file.close()
        except (OSError, RuntimeError):
            pass  # e.g. a full disk refusing the last flush; the recorded blocks stay valid
        finally:
            self.lock.release()

    def result(self) -> Result:
        """The written file, opened again for reading (call after :meth:`close`)."""
        return open_result(self.path if self.path.exists() else self.partial)


class Chunks:
    """Writes the trajectories of a block a column of chunks at a time, and checksums them.

    Without compression (``direct``) each chunk is written whole with HDF5's direct chunk
    write: its bytes go to its place in the file as they are, in half the time of a hyperslab
    write (which gathers the chunk through HDF5's own buffers), and a chunk allocated at
    creation is overwritten in place, so no metadata changes. The CRC32 covers the chunks as
    laid out in the file, column of chunks by column, bit speed before torque on bit; the rows
    and columns of an edge chunk beyond the dataset are NaN (never read).
    """

    def __init__(self, chunks: tuple[int, int], dtype: np.dtype, *, direct: bool) -> None:
        self.buffer = np.full(chunks, np.nan, dtype)
        self.direct = direct

    def write(
        self,
        datasets: list[h5py.Dataset],
        row: int,
        k0: int,
        arrays: tuple[np.ndarray, ...],
        crc: int,
    ) -> int:
        """Write ``arrays`` (``(rows, width)``, one a dataset) at row ``row`` (a block's first)
        and column ``k0`` (a chunk's first); returns ``crc`` carried over their chunks."""
        for t0, j, part, chunk in self._chunks(arrays):
            crc = zlib.crc32(chunk, crc)
            if self.direct:
                datasets[j].id.write_direct_chunk((row, k0 + t0), chunk)
            else:
                rows, cols = part.shape
                datasets[j][row : row + rows, k0 + t0 : k0 + t0 + cols] = part
        return crc

    def crc32(self, arrays: list[np.ndarray]) -> int:
        """The CRC32 :meth:`write` gives for a whole block's trajectories, read back."""
        crc = 0
        for *_, chunk in self._chunks(arrays):
            crc = zlib.crc32(chunk, crc)
        return crc

    def _chunks(
        self, arrays: tuple[np.ndarray, ...] | list[np.ndarray]
    ) -> Iterator[tuple[int, int, np.ndarray, np.ndarray]]:
        """``(t0, j, part, chunk)`` in file order: column of chunks ``t0`` by column, array
        ``j`` within it; ``part`` is the array's own piece, ``chunk`` the chunk as stored (the
        piece itself if it is one whole chunk, else the reused buffer, padded with NaN)."""
        buf = self.buffer
        for t0 in range(0, arrays[0].shape[1], buf.shape[1]):
            for j, data in enumerate(arrays):
                part = data[:, t0 : t0 + buf.shape[1]]
                if part.shape == buf.shape and part.dtype == buf.dtype and part.flags.c_contiguous:
                    yield t0, j, part, part
                    continue
                rows, cols = part.shape
                buf[:rows, :cols] = part
                buf[rows:] = np.nan
                buf[:, cols:] = np.nan
                yield t0, j, part, buf


def _open_for_writing(path: Path) -> h5py.File:
    """Open a partial file to write blocks: without HDF5's raw-chunk cache (every block covers
    whole chunks), so that a failed write fails at once and leaves nothing unwritten behind."""
    return h5py.File(path, "r+", rdcc_nbytes=0)


def _reason(exc: BaseException) -> str:
    """The OS's words for an HDF5 write failure (its messages run over several lines)."""
    text = str(exc)
    for marker in ("error message = '", "errno = "):
        if marker in text:
            tail = text.split(marker, 1)[1]
            return tail.split("'", 1)[0] if marker.endswith("'") else f"errno {tail.split(',')[0]}"
    return " ".join(text.split())


def summary_crc32(columns: list[np.ndarray], crc: int) -> int:
    """``crc`` (the block's trajectories', :class:`Chunks`) carried over its summary columns."""
    for a in columns:
        crc = zlib.crc32(np.ascontiguousarray(a), crc)
    return crc


def summary_columns(summary: np.ndarray) -> list[np.ndarray]:
    """The kernel's summary matrix as stored: one array per column, in its dtype (a flag or
    count of a non-finite sample, NaN in the kernel's float matrix, is stored as 0)."""
    columns = []
    for j, name in enumerate(SUMMARY_NAMES):
        dtype = SUMMARY_META[name][0]
        column = summary[:, j]
        if name in _INTEGER:
            column = np.where(np.isnan(column), 0.0, column)
        columns.append(column.astype(dtype))
    return columns


def samples_in(blocks: set[int], n_samples: int, block_size: int) -> int:
    """How many samples the blocks ``blocks`` hold."""
    return sum(len(range(n_samples)[block_slice(i, n_samples, block_size)]) for i in blocks)


def check_same_run(file: h5py.File, config: Config, where: Path) -> None:
    """Refuse to continue a file that holds another run, saying what differs."""
    differences = []
    stored = str(file.attrs.get("config", ""))
    try:
        old = flatten(tomllib.loads(stored))
    except tomllib.TOMLDecodeError:
        old = {}
    new = flatten(config.to_dict())
    for key in sorted((set(old) | set(new)) - set(OPERATIONAL)):
        if old.get(key) != new.get(key):
            differences.append(f"{key} is {old.get(key)!r} in the file, {new.get(key)!r} now")
    version = str(file.attrs.get("drillmc_version", "?"))
    if version != __version__:
        differences.append(f"written by drillmc {version}, this is {__version__}")
    if int(file.attrs.get("n_times", -1)) != config.n_times:
        differences.append("the number of output times differs")
    if differences:
        shown = "; ".join(differences[:4]) + ("; ..." if len(differences) > 4 else "")
        raise StoreError(f"{str(where)!r} holds a different run: {shown}")


def flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested configuration as ``{"section.key": value}``."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and not (prefix.startswith("parameters") and "distribution"
                                            in value):  # fmt: skip
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def preflight(path: Path, config: Config, *, force: bool, locked: bool = False) -> None:
    """Every check a new run of ``config`` into ``path`` can fail, before any work is done.

    Called once before sampling (to refuse early) and again under the output's lock (where
    the answer cannot change under us).
    """
    check_writable(path, force=force)
    partial = partial_path(path)
    check_writable(partial, force=True)  # its own partial: replaced by --force, if regular
    writer = None if locked else holder(path)
    if writer is not None:
        raise StoreError(_being_written(path, writer))
    if os.path.lexists(partial) and not force:
        raise StoreError(
            f"an interrupted run of {str(path)!r} is in {str(partial)!r}; continue it with "
            "--resume, or start over with --force"
        )
    check_space(path, estimated_bytes(config) - (partial.stat().st_size if force and
                                                 partial.exists() else 0))  # fmt: skip


def _being_written(path: Path, writer: dict) -> str:
    return (
        f"{str(path)!r} is being written by {writer_name(writer)}; wait for it to finish or "
        "stop it"
    )


def check_space(path: Path, needed: int) -> None:
    """Refuse a run whose file would not fit the free disk space."""
    parent = path.parent if str(path.parent) else Path(".")
    free = shutil.disk_usage(parent).free
    if needed > free:
        raise StoreError(
            f"the output needs about {needed / 1e9:.3g} GB and {str(parent)!r} has "
            f"{free / 1e9:.3g} GB free; free space, or run fewer samples, times or float32"
        )


def check_writable(path: Path, *, force: bool) -> None:
    """Refuse an existing output without ``force`` (a dangling symbolic link included), anything
    but a regular file or a link even with it, and a directory we cannot write into."""
    try:
        mode: int | None = os.lstat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise StoreError(f"cannot write {str(path)!r}: {exc.strerror}") from None
    if mode is not None:
        if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
            raise StoreError(
                f"cannot write {str(path)!r}: it is {file_kind(mode)}, not a regular file; "
                "give another name (--force replaces regular files only)"
            )
        if not force:
            what = "a symbolic link" if stat.S_ISLNK(mode) else "exists"
            what = f"is {what}" if stat.S_ISLNK(mode) else what
            raise StoreError(f"{str(path)!r} {what}; use --force to overwrite it")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise StoreError(f"cannot write {str(path)!r}: directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise StoreError(f"cannot write {str(path)!r}: directory {str(parent)!r} is not writable")


def _layout(f: h5py.File, config: Config, parameters: np.ndarray) -> None:
    n, n_times, block = config.n_samples, config.n_times, config.chunk_samples
    f.attrs["title"] = "drillmc ensemble: drill-string stick-slip through a rock transition"
    f.attrs["config"] = config.to_toml()
    f.attrs["drillmc_version"] = __version__
    f.attrs["seed"] = config.seed
    f.attrs["n_samples"] = n
    f.attrs["n_times"] = n_times
    f.attrs["block_size"] = block
    f.attrs["complete"] = 0

    time = f.create_dataset("time", data=output_times(config))
    _describe(time, "s", "time")
    time.make_scale("time")
    sample = f.create_dataset("sample", data=np.arange(n, dtype=np.int64))
    _describe(sample, "1", "sample index")
    sample.make_scale("sample")

    chunks = (min(block, n), min(config.chunk_times, n_times))
    if config.compression == "gzip":
        # compressed chunks are placed as they are written (their size is not known before)
        storage = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
    else:
        # every chunk at its final place now (the file stays sparse until written): writing
        # samples later changes no metadata, so a kill mid-run cannot corrupt the file
        dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
        dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
        storage = {"dcpl": dcpl, "fill_time": "never"}
    for name, (units, long_name) in TRAJECTORIES.items():
        ds = f.create_dataset(
            name, shape=(n, n_times), dtype=config.dtype, chunks=chunks, fillvalue=np.nan,
            **storage,
        )  # fmt: skip
        _describe(ds, units, long_name)
        ds.dims[0].attach_scale(sample)
        ds.dims[1].attach_scale(time)

    group = f.create_group("parameters")
    for j, name in enumerate(PARAMETER_NAMES):
        ds = group.create_dataset(name, data=parameters[:, j])
        _describe(ds, PARAMETER_UNITS[name], PARAMETER_LONG_NAMES[name])
        ds.dims[0].attach_scale(sample)

    group = f.create_group("summary")
    for name, (dtype, units, long_name) in SUMMARY_META.items():
        fill = 0 if name in _INTEGER else np.nan
        ds = group.create_dataset(name, data=np.full(n, fill, dtype), fillvalue=fill)
        _describe(ds, units, long_name)
        ds.dims[0].attach_scale(sample)

    group = f.create_group("progress")
    ds = group.create_dataset("block_done", data=np.zeros(n_blocks(n, block), "int8"))
    _describe(ds, "1", f"1 once samples [i*{block}, (i+1)*{block}) are written")
    ds = group.create_dataset("block_crc32", data=np.zeros(n_blocks(n, block), "uint32"))
    _describe(ds, "1", "CRC32 of the block's trajectories and summaries as stored")


def _describe(ds: h5py.Dataset, units: str, long_name: str) -> None:
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name


#: What h5py raises for a damaged file or a missing object (beside its own messages).
_H5_ERRORS = (OSError, KeyError, RuntimeError, ValueError, TypeError, AttributeError)


def open_result(path: str | Path) -> Result:
    """Open a drillmc HDF5 file for reading (never for writing: a result is immutable).

    Raises
    ------
    StoreError
        The file is missing, not HDF5, not a drillmc result, or structurally damaged (one line
        saying what is wrong where; :func:`check_layout`).
    """
    path = Path(path)
    if not os.path.lexists(path):
        raise StoreError(f"{str(path)!r} does not exist")
    if not path.is_file():
        raise StoreError(f"{str(path)!r} is not a regular file")
    try:
        # without HDF5's file lock, so that a run being written (OUT.h5.partial) can be
        # inspected; its layout never changes after creation, and drillmc's own lock keeps
        # writers apart
        f = h5py.File(path, "r", locking=False)
    except OSError as exc:
        raise StoreError(f"{str(path)!r} is not a readable HDF5 file ({_reason(exc)})") from None
    try:
        if "drillmc_kind" in f.attrs:
            raise StoreError(
                f"{str(path)!r} is a drillmc {_text(f.attrs['drillmc_kind'])!r} analysis file, "
                f"not a result; give the result it names ({_text(f.attrs.get('source'))!r})"
            )
        config, facts = check_layout(f, path)
        try:
            time = f["time"][:]
            parameters = {n: f["parameters"][n][:] for n in PARAMETER_NAMES}
            summary = {n: f["summary"][n][:] for n in SUMMARY_NAMES}
        except _H5_ERRORS as exc:
            raise StoreError(f"{str(path)!r} is damaged ({_reason(exc)})") from None
        return Result(
            config=config,
            config_text=str(f.attrs["config"]),
            time=time,
            bit_speed=f["bit_speed"],
            torque_on_bit=f["torque_on_bit"],
            parameters=parameters,
            summary=summary,
            complete=facts.complete and not path.name.endswith(PARTIAL),
            path=path,
            block_crc32=facts.block_crc32,
            version=_text(f.attrs["drillmc_version"]),
            _file=f,
        )
    except BaseException:
        f.close()
        raise


@dataclass(frozen=True)
class Layout:
    """What :func:`check_layout` found in a result file, beyond its configuration."""

    complete: bool  # ``complete = 1`` and every block recorded as written
    block_done: np.ndarray
    block_crc32: np.ndarray


def _text(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def check_layout(f: h5py.File, path: Path, *, resumable: bool = False) -> tuple[Config, Layout]:
    """Check a result file's structure against its own stored configuration.

    Every attribute (``n_samples``, ``n_times``, ``block_size``, ``seed``, ``complete``) and
    every dataset's presence, shape and dtype must agree with the configuration the file stores;
    none is trusted alone. The stored configuration is read back with its tabulated parameters
    taken from the file (``/parameters``), never from the table's path.

    Returns
    -------
    (Config, Layout)

    Raises
    ------
    StoreError
        One line naming the first thing that is wrong, and where.
    """
    where = repr(str(path))
    try:
        attrs = f.attrs
        if "config" not in attrs or "bit_speed" not in f:
            raise StoreError(f"{where} is not a drillmc result file")
        for name in ("drillmc_version", "n_samples", "n_times", "block_size", "seed", "complete"):
            if name not in attrs:
                raise StoreError(f"{where} is damaged: the root attribute {name!r} is missing")
        for group in ("parameters", "summary", "progress"):
            if not isinstance(f.get(group), h5py.Group):
                raise StoreError(f"{where} is damaged: the group /{group} is missing")
        for name in PARAMETER_NAMES:
            if not isinstance(f["parameters"].get(name), h5py.Dataset):
                raise StoreError(f"{where} is damaged: /parameters/{name} is missing")
        text = _text(attrs["config"])
        try:
            raw = tomllib.loads(text)
        except (tomllib.TOMLDecodeError, RecursionError):
            raise StoreError(f"{where} is damaged: its configuration is not TOML") from None
        tables = {n: f["parameters"][n][:] for n in PARAMETER_NAMES}
        try:
            config = config_from_dict(raw, table_values=tables)
        except DrillmcError as exc:
            version = _text(attrs["drillmc_version"])
            raise StoreError(
                f"{where}: its stored configuration cannot be read by drillmc {__version__} "
                f"(written by {version}): {exc}"
            ) from None
        n, n_times, block = config.n_samples, config.n_times, config.chunk_samples
        for name, expected in (("n_samples", n), ("n_times", n_times), ("block_size", block),
                               ("seed", config.seed)):  # fmt: skip
            value = attrs[name]
            if not np.isscalar(value) or int(value) != expected:
                raise StoreError(
                    f"{where} is damaged: its attribute {name} = {value!r} disagrees with its "
                    f"configuration ({expected})"
                )
        complete_attr = attrs["complete"]
        if not np.isscalar(complete_attr) or int(complete_attr) not in (0, 1):
            raise StoreError(f"{where} is damaged: its attribute complete = {complete_attr!r}")
        chunks = (min(block, n), min(config.chunk_times, n_times))
        expected_datasets = {
            "time": ((n_times,), "f"),
            "sample": ((n,), "i"),
            **{name: ((n, n_times), "f") for name in TRAJECTORIES},
            **{f"parameters/{name}": ((n,), "f") for name in PARAMETER_NAMES},
            **{f"summary/{name}": ((n,), SUMMARY_META[name][0][0]) for name in SUMMARY_NAMES},
            "progress/block_done": ((n_blocks(n, block),), "i"),
            "progress/block_crc32": ((n_blocks(n, block),), "u"),
        }
        for name, (shape, kind) in expected_datasets.items():
            ds = f.get(name)
            if not isinstance(ds, h5py.Dataset):
                raise StoreError(f"{where} is damaged: /{name} is missing")
            if ds.shape != shape or ds.dtype.kind != kind:
                raise StoreError(
                    f"{where} is damaged: /{name} is {ds.dtype} {ds.shape}, expected {shape}"
                )
        for name in TRAJECTORIES:
            ds = f[name]
            if ds.dtype != np.dtype(config.dtype) or ds.chunks != chunks:
                raise StoreError(
                    f"{where} is damaged: /{name} is {ds.dtype} in chunks {ds.chunks}; its "
                    f"configuration says {config.dtype} in chunks {chunks}"
                )
        done = f["progress/block_done"][:]
        crc = f["progress/block_crc32"][:]
    except StoreError:
        raise
    except _H5_ERRORS as exc:
        raise StoreError(f"{where} is damaged ({_reason(exc)})") from None
    all_done = bool(np.all(done == 1))
    if int(complete_attr) == 1 and not all_done and not resumable:
        raise StoreError(
            f"{where} is damaged: it says complete, but {int((done != 1).sum())} of its "
            f"{len(done)} blocks are not recorded as written"
        )
    return config, Layout(complete=int(complete_attr) == 1 and all_done, block_done=done,
                          block_crc32=crc)  # fmt: skip


@dataclass(frozen=True)
class OutputState:
    """What is at an output path: the file found, how far its run got, and its layout."""

    file: Path
    complete: bool
    samples_done: int
    n_samples: int
    n_times: int
    block_size: int
    blocks_left: int
    dtype: str
    chunks: tuple[int, ...] | None
    compression: str | None
    config_text: str
    writer: dict | None

    @property
    def resume_action(self) -> str:
        """What ``drillmc run ... --resume`` would do with it."""
        if self.complete:
            return "nothing: the run is complete"
        if self.writer is not None:
            return f"refuse: {writer_name(self.writer)} is writing it"
        left = self.n_samples - self.samples_done
        return (
            f"compute the remaining {left} samples ({self.blocks_left} blocks of "
            f"{self.block_size}), keeping the {self.samples_done} already written and verified"
        )


def output_state(path: str | Path) -> OutputState:
    """Describe the output ``path``: the complete file, or else the interrupted ``.partial``.

    Raises
    ------
    StoreError
        Neither exists, or the file is not a readable drillmc result.
    """
    path = Path(path)
    target = path
    if not path.exists() and not path.name.endswith(PARTIAL) and partial_path(path).exists():
        target = partial_path(path)
    output = Path(str(target)[: -len(PARTIAL)]) if target.name.endswith(PARTIAL) else target
    with open_result(target) as result:
        ds = result.bit_speed
        config = result.config
        done = result._file["progress/block_done"][:]  # noqa: SLF001  (checked by open_result)
        block = config.chunk_samples
        return OutputState(
            file=target,
            complete=result.complete,
            samples_done=samples_in(set(np.flatnonzero(done == 1).tolist()), result.n_samples,
                                    block),  # fmt: skip
            n_samples=result.n_samples,
            n_times=len(result.time),
            block_size=block,
            blocks_left=int((done != 1).sum()),
            dtype=str(ds.dtype),
            chunks=ds.chunks,
            compression=ds.compression,
            config_text=result.config_text,
            writer=None if result.complete else holder(output),
        )

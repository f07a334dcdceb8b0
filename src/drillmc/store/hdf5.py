"""A run written into a chunked HDF5 file, one block of samples at a time, crash-safely."""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np

from ..config import Config
from ..errors import StoreError
from ..files import H5_ERRORS, fsync_directory, reason
from ..lock import Lock
from . import layout
from .base import Store, block_slice, n_blocks, samples_in, summary_columns
from .chunks import Chunks, summary_crc32
from .layout import CREATING, check_layout, check_same_run, partial_path
from .result import Result, open_result


class HDF5Store(Store):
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
        # a summary-only run (output.trajectories = false) has none: its windows write nothing
        self._names = layout.trajectory_names(config)
        self._trajectories = [file[name] for name in self._names]
        self._summary = [file["summary"][f.name] for f in config.summaries]
        self._done = file["progress/block_done"]
        self._crc = file["progress/block_crc32"]
        first = self._trajectories[0] if self._trajectories else None
        self._chunks = (
            None
            if first is None
            else Chunks(
                [ds.chunks for ds in self._trajectories],
                first.dtype,
                direct=first.compression is None,
            )
        )
        self._block = (-1, 0, 0)  # the block being written: (i, CRC32 so far, next output time)

    @classmethod
    def create(
        cls, path: str | Path, config: Config, parameters: np.ndarray, lock: Lock
    ) -> HDF5Store:
        """Start the run of ``config`` (parameter matrix ``parameters``) into ``path``.

        The caller (:func:`drillmc.store.lifecycle.open_run`) holds ``lock`` and has checked
        the path; the store releases the lock when it is closed.

        Raises
        ------
        StoreError
            The file cannot be created.
        """
        path = Path(path)
        partial = partial_path(path)
        staging = path.with_name(path.name + CREATING)
        try:
            # drillmc's own scratch name: a leftover (a killed run's, or a link) is removed,
            # never written through, and the file is made anew ("x": O_EXCL, which no link
            # passes)
            staging.unlink(missing_ok=True)
            with h5py.File(staging, "x") as file:
                layout.create(file, config, parameters)
            os.replace(staging, partial)
            file = _open_for_writing(partial)
        except OSError as exc:
            staging.unlink(missing_ok=True)
            raise StoreError(f"cannot create {str(partial)!r}: {reason(exc)}") from None
        except BaseException:
            staging.unlink(missing_ok=True)
            raise
        return cls(file, config, path, lock)

    @classmethod
    def resume(
        cls, path: str | Path, config: Config, parameters: np.ndarray, lock: Lock
    ) -> HDF5Store:
        """Reopen the interrupted run of ``config`` in ``OUT.h5.partial`` to finish it.

        ``parameters`` (the matrix sampled again from the seed) must equal the stored one. The
        caller holds ``lock``, as for :meth:`create`.

        Raises
        ------
        StoreError
            The partial file is damaged, or holds a different run (the message says what
            differs).
        """
        path = Path(path)
        partial = partial_path(path)
        try:
            file = _open_for_writing(partial)
        except OSError as exc:
            raise StoreError(
                f"{str(partial)!r} cannot be resumed: it is damaged ({reason(exc)}); start "
                "over with {force}",
                refers=("force",),
            ) from None
        try:
            check_same_run(file, config, partial)
            check_layout(file, partial, resumable=True)
            for j, name in enumerate(config.matrix_names):
                stored = file["parameters"][name][:]
                if not np.array_equal(stored, parameters[:, j], equal_nan=True):
                    raise StoreError(
                        f"{str(partial)!r} holds a different run: its parameters.{name} "
                        "differ from those sampled now (a changed parameter table?)"
                    )
            store = cls(file, config, path, lock)
            store._verify()
        except BaseException:
            file.close()
            raise
        return store

    def _verify(self) -> None:
        """Forget every recorded block whose data no longer match its CRC32."""
        n = self.config.n_samples
        for i in sorted(self.done_blocks()):
            rows = block_slice(i, n, self.block_size)
            try:
                arrays = [ds[rows] for ds in self._trajectories + self._summary]
            except H5_ERRORS as exc:
                raise StoreError(
                    f"{str(self.partial)!r} cannot be resumed: block {i} is unreadable "
                    f"({reason(exc)}); start over with {{force}}",
                    refers=("force",),
                ) from None
            k = len(self._trajectories)
            crc = self._chunks.crc32(arrays[:k]) if self._chunks is not None else 0
            if summary_crc32(arrays[k:], crc) != int(self._crc[i]):
                self._done[i] = 0
        self.file.flush()

    def write_window(self, i: int, k0: int, outputs: Mapping[str, np.ndarray]) -> None:
        """Write block ``i``'s trajectories at output times ``k0..`` (``{name: (rows,
        [inertia,] width)}``, at least the stored ones).

        A block's windows come in order from ``k0 = 0``, each starting on a chunk boundary;
        the block counts as written only once :meth:`write_summary` records it.
        """
        rows = block_slice(i, self.config.n_samples, self.block_size)
        block, crc, k_next = self._block
        if k0 == 0:
            crc = 0
        elif block != i or k0 != k_next:
            raise RuntimeError(f"block {i}: window at {k0} does not follow the one before")
        width = next(iter(outputs.values())).shape[-1] if outputs else 0
        if self._chunks is not None:
            arrays = tuple(outputs[name] for name in self._names)
            with self._failures(rows):
                crc = self._chunks.write(self._trajectories, rows.start, k0, arrays, crc)
        self._block = (i, crc, k0 + width)

    def write_summary(self, i: int, summary: np.ndarray) -> None:
        """Write block ``i``'s summaries and record the block, with its CRC32, as written."""
        rows = block_slice(i, self.config.n_samples, self.block_size)
        block, crc, k_next = self._block
        if self._chunks is not None and (block != i or k_next != self.config.n_times):
            raise RuntimeError(f"block {i}: its trajectories are not all written")
        if self._chunks is None:
            crc = 0  # a summary-only run: its CRC32 covers the summaries alone
        columns = summary_columns(summary, self.config.summaries)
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
                f"{reason(exc)}; the {self.samples_done()} samples written before are kept: "
                "free space and continue with {resume}",
                refers=("resume",),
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


def _open_for_writing(path: Path) -> h5py.File:
    """Open a partial file to write blocks: without HDF5's raw-chunk cache (every block covers
    whole chunks), so that a failed write fails at once and leaves nothing unwritten behind."""
    return h5py.File(path, "r+", rdcc_nbytes=0)

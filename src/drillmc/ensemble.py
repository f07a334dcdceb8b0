"""Running an ensemble: parameter matrix -> blocks -> kernel -> store.

The parameter matrix is built whole from the seed first; it is then cut into blocks of
``config.chunk_samples`` samples (one row of HDF5 chunks each). A block is computed from its
slice of the matrix alone, so neither the thread count nor the block size changes a result, and
an interrupted run resumed later gives the same file bit for bit.

A block is integrated window by window of ``config.chunk_times`` output times (one HDF5 chunk
per trajectory), the kernel's state carried across (:func:`drillmc.kernel.advance`): a window's
outputs stay in the cores' caches, where a whole block's (10 MB for the paper's) would not. The
kernel releases the GIL, so one writer thread stores window ``w`` while ``w + 1`` computes, into
the other of two reused buffers; a block is recorded once its summaries are written.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .config import Config
from .errors import ConfigError, StoreError
from .kernel import SUMMARY_NAMES, advance, integrate, start
from .resources import check_memory
from .sampling import parameter_matrix
from .store import (
    HDF5Store,
    MemoryStore,
    Result,
    block_slice,
    check_same_run,
    check_writable,
    n_blocks,
    open_result,
    partial_path,
    preflight,
    samples_in,
)


def run(
    config: Config,
    path: str | Path | None = None,
    *,
    force: bool = False,
    resume: bool = False,
    progress: bool | None = None,
    threads: int | None = None,
    scheduler: str | None = None,
) -> Result:
    """Run the ensemble ``config`` describes.

    Parameters
    ----------
    config
        A validated configuration (:func:`drillmc.load_config`).
    path
        An HDF5 file to write; ``None`` keeps the results in memory.
    force
        Overwrite an existing file (or an interrupted run of it).
    resume
        Continue an interrupted run of the same configuration into ``path`` (computing only the
        samples not yet written); a complete file is left as it is; no file starts the run.
    progress
        Show a progress bar on stderr; by default only when stderr is a terminal.
    threads
        Numba threads for the kernel; by default numba's (``NUMBA_NUM_THREADS``, else all cores).
    scheduler
        Run the blocks on a Dask cluster: a scheduler's address, or ``local[:N]`` for a
        ``LocalCluster`` of N worker processes (:mod:`drillmc.cluster`). The file is the same.

    Returns
    -------
    Result
        In memory, or the file opened for reading (close it, or use ``with``).

    Raises
    ------
    StoreError
        The output cannot be written, or ``resume`` finds a different run there.
    KeyboardInterrupt
        Interrupted: the block being written is finished, the file is left resumable.
    """
    if threads is not None:
        import numba  # noqa: PLC0415  (only to set the thread count)

        largest = numba.config.NUMBA_NUM_THREADS
        if not 1 <= threads <= largest:
            raise ConfigError(
                "--threads", f"{threads} is not allowed; this machine runs 1 to {largest} "
                "kernel threads (NUMBA_NUM_THREADS)"
            )
        numba.set_num_threads(threads)
    check_memory(config, in_memory=path is None)  # before anything is allocated or started
    if scheduler is None:
        return _run(config, path, force, resume, progress, None)
    from . import cluster  # noqa: PLC0415  (Dask only when asked for)

    with cluster.connect(scheduler) as connection:  # before any file is made
        return _run(config, path, force, resume, progress, connection)


def _run(config, path, force, resume, progress, connection) -> Result:
    if path is None:
        P = parameter_matrix(config)
        store: HDF5Store | MemoryStore = MemoryStore(config, P)
    else:
        path = Path(path)
        if resume and os.path.lexists(path):
            return _already_complete(path, config)
        if resume and os.path.lexists(partial_path(path)):
            check_writable(path, force=False)
            P = parameter_matrix(config)
            store = HDF5Store.resume(path, config, P)
        else:
            preflight(path, config, force=force)  # refuse before sampling, however large
            P = parameter_matrix(config)
            store = HDF5Store.create(path, config, P, force=force)
    try:
        if connection is None:
            _compute(config, P, store, progress)
        else:
            from . import cluster  # noqa: PLC0415

            cluster.compute(config, P, store, progress, *connection)
        store.finalize()
    finally:
        store.close()
    return store.result()


def _already_complete(path: Path, config: Config) -> Result:
    result = open_result(path)
    try:
        if not result.complete:
            raise StoreError(f"{str(path)!r} is not a complete drillmc run; use --force")
        check_same_run(result._file, config, path)  # noqa: SLF001
    except BaseException:
        result.close()
        raise
    return result


def _compute(
    config: Config, P: np.ndarray, store: HDF5Store | MemoryStore, progress: bool | None
) -> None:
    n, size = config.n_samples, store.block_size
    done = store.done_blocks()
    todo = [i for i in range(n_blocks(n, size)) if i not in done]
    show = sys.stderr.isatty() if progress is None else progress
    rows_max, n_times = min(size, n), config.n_times
    width = min(config.chunk_times, n_times)
    windows = [(k0, min(k0 + width, n_times)) for k0 in range(0, n_times, width)]
    buffers = [_buffers(config, rows_max, width) for _ in range(2)]
    summary = np.zeros((rows_max, len(SUMMARY_NAMES)))
    with (
        tqdm(
            total=n,
            initial=samples_in(done, n, size),
            unit="sample",
            disable=not show,
            desc="drillmc",
            smoothing=0.1,
        ) as bar,  # fmt: skip
        _Writer() as writer,
    ):
        # writing[b]: the last write that reads buffers[b]
        writing: list[Future[None] | None] = [None, None]
        for i in todo:
            rows = block_slice(i, n, size)
            block_P = np.ascontiguousarray(P[rows])
            nb = rows.stop - rows.start
            state = start(nb)
            for k, (k0, k1) in enumerate(windows):
                b = k % 2
                if writing[b] is not None:
                    writing[b].result()
                w, T = buffers[b]
                advance(config, block_P, state, (k0, k1), w, T, summary)
                writing[b] = writer.submit(store.write_window, i, k0, w[:nb, : k1 - k0],
                                           T[:nb, : k1 - k0])  # fmt: skip
            if summary[:nb, 0].any():
                # a sample went non-finite: blank it in every window, the whole block at once
                writer.submit(store.write_block, i, *integrate(config, block_P)).result()
            else:
                writer.submit(store.write_summary, i, summary[:nb].copy())
            bar.update(nb)


class _Writer:
    """One thread that runs the store's writes in the order submitted (the kernel releases the
    GIL, so they overlap the computing). The first failure skips every write after it and is
    raised in the caller: at its next :meth:`submit`, or on leaving the ``with``."""

    def __init__(self) -> None:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="drillmc-writer")
        self._error: BaseException | None = None

    def submit(self, write: Callable[..., None], *args: object) -> Future[None]:
        self._raise()
        return self._pool.submit(self._run, write, args)

    def _run(self, write: Callable[..., None], args: tuple[object, ...]) -> None:
        if self._error is None:
            try:
                write(*args)
            except BaseException as exc:  # noqa: BLE001  (raised in the caller's thread)
                self._error = exc

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    def __enter__(self) -> _Writer:
        return self

    def __exit__(self, kind: object, *rest: object) -> None:
        self._pool.shutdown(wait=True)
        if kind is None:
            self._raise()


def _buffers(config: Config, rows: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """One window's trajectories, touched once so that their pages are in place."""
    return np.zeros((rows, width), config.dtype), np.zeros((rows, width), config.dtype)

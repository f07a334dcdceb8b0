"""Running the blocks of a run: executors yield finished pieces, one drive loop stores them.

An executor computes the blocks it is given, from their slices of the parameter matrix alone,
and yields :class:`Piece` s: a window of a block's output times (:mod:`~.local`, which keeps a
window's outputs in cache and writes while the next computes) or a whole block (:mod:`~.cluster`,
one Dask task per block). :func:`drive` is the one loop that stores them: one writer thread (the
kernel releases the GIL, so writing overlaps computing), one progress report (to the caller's
:class:`~drillmc.progress.Progress`), one way of writing a finished block, whichever executor ran
it (the idea of a ``pool.map``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..config import Config
from ..design import Grid
from ..progress import Progress, reporting
from ..store import Store, n_blocks, samples_in


@dataclass
class Piece:
    """Output times ``k0..k0 + width`` of block ``block``; with ``summary`` the block's last.

    ``k0 == 0`` with ``summary`` and every output time is a whole block. ``submitted``, if
    given, is told the write's future (an executor that reuses the piece's buffers waits on it).
    """

    block: int
    k0: int
    outputs: dict[str, np.ndarray]
    """``{name: (rows, [inertia,] width)}``: the window's trajectories (:mod:`drillmc.kernel.
    blocks`), every one the kernel computes (the store keeps those it stores)."""
    summary: np.ndarray | None = None
    submitted: Callable[[Future[None]], None] | None = None


class Executor(Protocol):
    """Computes blocks; :meth:`pieces` yields each block's pieces in output-time order."""

    def pieces(
        self, config: Config, P: np.ndarray, todo: list[int], block_size: int
    ) -> Iterator[Piece]: ...


def drive(
    config: Config, P: np.ndarray, store: Store, executor: Executor, progress: Progress | None
) -> None:
    """Compute every block ``store`` lacks with ``executor`` and store it.

    Parameters
    ----------
    progress
        Told of the samples (:mod:`drillmc.progress`): one piece of work of
        ``config.n_samples``, those of the blocks ``store`` holds already done before (a resumed
        run's), then each block's samples as it is handed to be written; ``None``: no reports.
    """
    n, size = config.n_samples, store.block_size
    done = store.done_blocks()
    todo = [i for i in range(n_blocks(n, size)) if i not in done]
    with (
        reporting(progress, n, samples_in(done, n, size)) as advance,
        Writer() as writer,
    ):
        for piece in executor.pieces(config, P, todo, size):
            width = next(iter(piece.outputs.values())).shape[-1] if piece.outputs else 0
            whole = piece.k0 == 0 and (width == config.n_times or not config.trajectories)
            if piece.summary is not None and whole:
                future = writer.submit(
                    store.write_block, piece.block, piece.outputs, piece.summary
                )
            else:
                future = writer.submit(store.write_window, piece.block, piece.k0, piece.outputs)
                if piece.summary is not None:
                    future = writer.submit(store.write_summary, piece.block, piece.summary)
            if piece.submitted is not None:
                piece.submitted(future)
            if piece.summary is not None:
                advance(len(piece.summary))


def by_cell(config: Config) -> bool:
    """Whether the blocks of ``config`` are integrated cell by cell: a sweep of a setting
    outside ``parameters`` (``simulation.dt``) or of the kind of top, whose cells differ in
    more than their rows."""
    return isinstance(config.study, Grid) and bool(config.study.numerics_keys)


def cell_block(
    config: Config, P: np.ndarray, first: int
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The block of rows ``P`` (rows ``first ..`` of the matrix of a sweep :func:`by_cell`),
    each cell's rows under the cell's own configuration, in its model's columns: no
    trajectories (the sweep stores none) and the summaries. Neighbouring cells that differ
    only in their rows (the same kind of top and step, other axes aside) are one call of the
    kernel."""
    from ..kernel.blocks import summarize  # noqa: PLC0415  (numba only here)

    grid, per_cell = config.study, config.samples_per_cell
    numerics = [grid.keys.index(k) for k in grid.numerics_keys]

    def integration(c: int) -> tuple[float | str, ...]:
        values = grid.cell(c)
        return tuple(values[i] for i in numerics)

    summary = np.full((len(P), len(config.summaries)), np.nan)
    row = 0
    while row < len(P):
        c = (first + row) // per_cell
        end = c + 1  # the cells c .. end - 1 are integrated alike
        while end * per_cell - first < len(P) and integration(end) == integration(c):
            end += 1
        stop = min(len(P), end * per_cell - first)
        cell = config.cells[c]
        columns = config.summary_columns(cell)
        summary[row:stop, columns] = summarize(cell, P[row:stop][:, config.cell_columns(cell)])
        row = stop
    return {}, summary


class Writer:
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

    def __enter__(self) -> Writer:
        return self

    def __exit__(self, kind: object, *rest: object) -> None:
        self._pool.shutdown(wait=True)
        if kind is None:
            self._raise()

"""The interface every store has, and the blocks it is written in.

A run is cut along samples into blocks of ``chunk_samples`` (one row of HDF5 chunks each); a
block is written window by window of output times (:meth:`Store.write_window`, in order from 0),
then recorded with its summaries (:meth:`Store.write_summary`). Whoever drives a run (the drive
loop of :mod:`drillmc.executors`) sees only this interface, never which store it fills, as in
emcee's backends: an in-memory :class:`~drillmc.store.memory.MemoryStore` for the Python API and
the tests, an :class:`~drillmc.store.hdf5.HDF5Store` for files.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping

import numpy as np

from ..config import Config
from ..schema import SUMMARIES


def n_blocks(n_samples: int, block_size: int) -> int:
    return -(-n_samples // block_size)


def block_slice(i: int, n_samples: int, block_size: int) -> slice:
    """The samples of block ``i``."""
    return slice(i * block_size, min((i + 1) * block_size, n_samples))


def samples_in(blocks: set[int], n_samples: int, block_size: int) -> int:
    """How many samples the blocks ``blocks`` hold."""
    return sum(len(range(n_samples)[block_slice(i, n_samples, block_size)]) for i in blocks)


def output_times(config: Config) -> np.ndarray:
    """The output grid ``k * output_dt`` [s], 0 and ``t_end`` included."""
    return np.arange(config.n_times) * config.output_dt


_INTEGER = {f.name for f in SUMMARIES if f.dtype.startswith("int")}


def summary_columns(summary: np.ndarray, fields: tuple = SUMMARIES) -> list[np.ndarray]:
    """The kernel's summary matrix as stored: one array per column (``fields``, the model's
    summaries), in its dtype (a flag or count of a non-finite sample, NaN in the kernel's float
    matrix, is stored as 0)."""
    columns = []
    for j, field in enumerate(fields):
        column = summary[:, j]
        if field.name in _INTEGER:
            column = np.where(np.isnan(column), 0.0, column)
        columns.append(column.astype(field.dtype))
    return columns


class Store(ABC):
    """Where a run's blocks go. ``block_size`` samples a block; blocks in any order, each whole
    once :meth:`write_summary` records it."""

    config: Config
    block_size: int

    @abstractmethod
    def write_window(self, i: int, k0: int, outputs: Mapping[str, np.ndarray]) -> None:
        """Block ``i``'s trajectories at output times ``k0..`` (``{name: (rows, [inertia,]
        width)}``, every stored one); a block's windows come in order from ``k0 = 0``, each
        starting on a chunk boundary."""

    @abstractmethod
    def write_summary(self, i: int, summary: np.ndarray) -> None:
        """Block ``i``'s summaries (the kernel's ``(rows, n_summaries)`` matrix); records the
        block as written."""

    def write_block(self, i: int, outputs: Mapping[str, np.ndarray], summary: np.ndarray) -> None:
        """Block ``i`` whole: one window over every output time, then its summaries."""
        self.write_window(i, 0, outputs)
        self.write_summary(i, summary)

    @abstractmethod
    def done_blocks(self) -> set[int]:
        """The blocks recorded as written."""

    @abstractmethod
    def finalize(self) -> None:
        """Mark the run complete (every block must be written)."""

    @abstractmethod
    def close(self) -> None:
        """Release what the store holds (a file, a lock); an unfinished run stays resumable."""

    @abstractmethod
    def result(self):  # -> Result (drillmc.store.result), kept out of the signature: no cycle
        """The run's results, to read."""

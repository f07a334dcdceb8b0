"""Writing a block's trajectories a column of chunks at a time, and its CRC32."""

from __future__ import annotations

import zlib
from collections.abc import Iterator

import h5py
import numpy as np


class Chunks:
    """Writes the trajectories of a block a column of chunks at a time, and checksums them.

    Without compression (``direct``) each chunk is written whole with HDF5's direct chunk
    write: its bytes go to its place in the file as they are, in half the time of a hyperslab
    write (which gathers the chunk through HDF5's own buffers), and a chunk allocated at
    creation is overwritten in place, so no metadata changes. The CRC32 covers the chunks as
    laid out in the file, column of chunks by column, the model's trajectories in their order
    (bit speed before torque on bit); the rows and columns of an edge chunk beyond the dataset
    are NaN (never read).
    """

    def __init__(self, chunks: list[tuple[int, ...]], dtype: np.dtype, *, direct: bool) -> None:
        """``chunks``: each dataset's chunk shape, ``(rows, [inertia,] times)``, time last."""
        self.buffers = [np.full(shape, np.nan, dtype) for shape in chunks]
        self.direct = direct

    def write(
        self,
        datasets: list[h5py.Dataset],
        row: int,
        k0: int,
        arrays: tuple[np.ndarray, ...],
        crc: int,
    ) -> int:
        """Write ``arrays`` (``(rows, [inertia,] width)``, one a dataset) at row ``row`` (a
        block's first) and output time ``k0`` (a chunk's first); returns ``crc`` carried over
        their chunks."""
        for t0, j, part, chunk in self._chunks(arrays):
            crc = zlib.crc32(chunk, crc)
            middle = (0,) * (part.ndim - 2)
            if self.direct:
                datasets[j].id.write_direct_chunk((row, *middle, k0 + t0), chunk)
            else:
                rows, cols = part.shape[0], part.shape[-1]
                datasets[j][row : row + rows, ..., k0 + t0 : k0 + t0 + cols] = part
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
        step = self.buffers[0].shape[-1]
        for t0 in range(0, arrays[0].shape[-1], step):
            for j, data in enumerate(arrays):
                buf = self.buffers[j]
                part = data[:, ..., t0 : t0 + step]
                if part.shape == buf.shape and part.dtype == buf.dtype and part.flags.c_contiguous:
                    yield t0, j, part, part
                    continue
                rows, cols = part.shape[0], part.shape[-1]
                buf[:rows, ..., :cols] = part
                buf[rows:] = np.nan
                buf[..., cols:] = np.nan
                yield t0, j, part, buf


def summary_crc32(columns: list[np.ndarray], crc: int) -> int:
    """``crc`` (the block's trajectories', :class:`Chunks`) carried over its summary columns."""
    for a in columns:
        crc = zlib.crc32(np.ascontiguousarray(a), crc)
    return crc

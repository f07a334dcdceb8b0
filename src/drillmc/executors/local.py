"""The blocks on this machine's cores: numba's threads, a block window by window.

A block is integrated window by window of ``config.chunk_times`` output times (one HDF5 chunk
per trajectory), the kernel's state carried across (:func:`drillmc.kernel.advance`): a window's
outputs stay in the cores' caches, where a whole block's (10 MB for the paper's) would not. Two
buffer sets are reused in turn: window ``w + 1`` is computed into one while the drive loop's
writer stores window ``w`` from the other. A block with a sample that left the finite range is
computed again whole, so that sample is NaN at every output time.
"""

from __future__ import annotations

from collections.abc import Iterator
from concurrent.futures import Future

import numpy as np

from ..config import Config
from ..kernel.blocks import advance, allocate, integrate, start, summary_width
from ..schema import SUMMARY_INDEX
from ..store import block_slice
from . import Piece, by_cell, cell_block


class LocalExecutor:
    """Blocks in order, each window by window, on numba's threads."""

    def pieces(
        self, config: Config, P: np.ndarray, todo: list[int], block_size: int
    ) -> Iterator[Piece]:
        n, n_times = config.n_samples, config.n_times
        if by_cell(config):  # summary-only, each cell's rows under its own numerics
            for i in todo:
                rows = block_slice(i, n, block_size)
                yield Piece(i, 0, *cell_block(config, P[rows], rows.start))
            return
        rows_max = min(block_size, n)
        width = min(config.chunk_times, n_times)
        buffers = [allocate(config, rows_max, width) for _ in range(2)]
        writing: list[Future[None] | None] = [None, None]  # the last write of each buffer set
        summary = np.zeros((rows_max, summary_width(config)))
        nonfinite = SUMMARY_INDEX["nonfinite"]

        def keep(b: int):
            def submitted(future: Future[None]) -> None:
                writing[b] = future

            return submitted

        k = 0
        for i in todo:
            rows = block_slice(i, n, block_size)
            block_P = np.ascontiguousarray(P[rows])
            nb = rows.stop - rows.start
            state = start(config, nb)
            for k0 in range(0, n_times, width):
                k1 = min(k0 + width, n_times)
                b = k % 2
                k += 1
                if writing[b] is not None:
                    writing[b].result()
                outputs = buffers[b]
                advance(config, block_P, state, (k0, k1), outputs, summary)
                last = k1 == n_times and not summary[:nb, nonfinite].any()
                window = {name: a[:nb, ..., : k1 - k0] for name, a in outputs.items()}
                yield Piece(i, k0, window, summary[:nb].copy() if last else None, keep(b))
            if summary[:nb, nonfinite].any():
                # a sample went non-finite: blank it in every window, the whole block at once
                whole = integrate(config, block_P)
                yield Piece(i, 0, dict(whole.outputs), whole.summary)

"""Where an ensemble's results go, and how they are read back.

One concept per module:

- :mod:`~drillmc.store.base`: the :class:`Store` interface (blocks, windows, summaries) and the
  block arithmetic;
- :mod:`~drillmc.store.memory`, :mod:`~drillmc.store.hdf5`: the two stores behind it;
- :mod:`~drillmc.store.layout`: the HDF5 layout, made and checked; :mod:`~drillmc.store.chunks`:
  chunk writes and the block CRC32;
- :mod:`~drillmc.store.result`: :class:`Result` and :func:`open_result` (reading never imports
  numba);
- :mod:`~drillmc.store.lifecycle`: :func:`open_run`, the one owner of a run's lifecycle at an
  output path, and :func:`output_state` (what ``drillmc info`` says).
"""

from .base import Store, block_slice, n_blocks, output_times, samples_in, summary_columns
from .chunks import Chunks, summary_crc32
from .hdf5 import HDF5Store
from .layout import (
    PARTIAL,
    check_layout,
    check_same_run,
    estimated_bytes,
    partial_path,
)
from .lifecycle import (
    Opened,
    OutputState,
    check_space,
    check_writable,
    open_run,
    output_state,
    preflight,
)
from .memory import MemoryStore
from .result import Result, open_result

__all__ = [
    "PARTIAL",
    "Chunks",
    "HDF5Store",
    "MemoryStore",
    "Opened",
    "OutputState",
    "Result",
    "Store",
    "block_slice",
    "check_layout",
    "check_same_run",
    "check_space",
    "check_writable",
    "estimated_bytes",
    "n_blocks",
    "open_result",
    "open_run",
    "output_state",
    "output_times",
    "partial_path",
    "preflight",
    "samples_in",
    "summary_columns",
    "summary_crc32",
]

"""A run held in memory: the :class:`~drillmc.store.base.Store` of the Python API."""

from __future__ import annotations

import numpy as np

from ..config import Config
from ..schema import PARAMETER_NAMES, SUMMARY_NAMES
from .base import Store, block_slice, n_blocks, output_times, summary_columns
from .layout import trajectory_names
from .result import Result


class MemoryStore(Store):
    """Holds a run in memory; the interface of :class:`HDF5Store`."""

    def __init__(self, config: Config, parameters: np.ndarray) -> None:
        self.config = config
        self.block_size = config.chunk_samples
        n, n_times = config.n_samples, config.n_times
        self.parameters = parameters
        self.arrays = {
            name: np.full((n, n_times), np.nan, config.dtype) for name in trajectory_names(config)
        }
        self.summary = np.full((n, len(SUMMARY_NAMES)), np.nan)
        self.done = np.zeros(n_blocks(n, self.block_size), bool)
        self.complete = False

    def write_window(
        self, i: int, k0: int, bit_speed: np.ndarray, torque_on_bit: np.ndarray
    ) -> None:
        if not self.arrays:
            return  # a summary-only run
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
            bit_speed=self.arrays.get("bit_speed"),
            torque_on_bit=self.arrays.get("torque_on_bit"),
            parameters={n: self.parameters[:, j].copy() for j, n in enumerate(PARAMETER_NAMES)},
            summary=dict(zip(SUMMARY_NAMES, summary_columns(self.summary), strict=True)),
            complete=self.complete,
        )



"""A run held in memory: the :class:`~drillmc.store.base.Store` of the Python API."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..config import Config
from .base import Store, block_slice, n_blocks, output_times, summary_columns
from .layout import trajectory_fields, trajectory_shape
from .result import Result


class MemoryStore(Store):
    """Holds a run in memory; the interface of :class:`HDF5Store`."""

    def __init__(self, config: Config, parameters: np.ndarray) -> None:
        self.config = config
        self.block_size = config.chunk_samples
        n = config.n_samples
        self.parameters = parameters
        self.arrays = {
            field.name: np.full(trajectory_shape(config, field), np.nan, config.dtype)
            for field in trajectory_fields(config)
        }
        self.summary = np.full((n, len(config.summaries)), np.nan)
        self.done = np.zeros(n_blocks(n, self.block_size), bool)
        self.complete = False

    def write_window(self, i: int, k0: int, outputs: Mapping[str, np.ndarray]) -> None:
        rows = block_slice(i, self.config.n_samples, self.block_size)
        for name, array in self.arrays.items():  # none for a summary-only run
            data = outputs[name]
            array[rows, ..., k0 : k0 + data.shape[-1]] = data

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
            trajectories=dict(self.arrays),
            parameters={n: self.parameters[:, j].copy() for j, n in enumerate(c.matrix_names)},
            summary=dict(
                zip(
                    (f.name for f in c.summaries),
                    summary_columns(self.summary, c.summaries),
                    strict=True,
                )
            ),
            complete=self.complete,
        )

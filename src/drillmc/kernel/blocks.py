"""A block of samples through its model's kernel: the one interface the executors use, whatever
the model (the paper's 1-DOF driver, :mod:`~drillmc.kernel.driver`, or the chain driver,
:mod:`~drillmc.kernel.chain`).

Outputs travel as a mapping of named arrays, ``{name: (rows, [inertia,] width)}``, one per
trajectory the configuration stores (:func:`output_fields`), so a model with more outputs needs no
new signature anywhere above the kernel.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..config import Config
from ..schema import Field
from . import driver


def output_fields(config: Config) -> tuple[Field, ...]:
    """The trajectories a run of ``config`` stores (none for a summary-only run)."""
    if not config.trajectories:
        return ()
    return config.model.outputs(config.speeds == "all")


def summary_width(config: Config) -> int:
    """Columns of the kernel's summary matrix: the model's summaries."""
    return len(config.model.summaries)


def allocate(config: Config, rows: int, width: int, *, fill: float | None = 0.0,
             dtype: str | None = None) -> dict[str, np.ndarray]:  # fmt: skip
    """Output buffers of ``rows`` samples and ``width`` output times, by name (every output
    the kernel computes, whether stored or not: a summary-only run discards them)."""
    out = {}
    for field in config.model.outputs(config.speeds == "all"):
        shape = (rows, config.model.n_inertias, width) if field.dims else (rows, width)
        out[field.name] = np.full(shape, np.nan if fill is None else fill, dtype or config.dtype)
    return out


def start(config: Config, n: int) -> np.ndarray:
    """The kernel's state of ``n`` samples at ``t = 0`` (the configuration's initial state)."""
    if config.model.paper:
        return driver.initial_state(config, n)
    from .chain import start_chain  # noqa: PLC0415

    m = config.model
    if config.initial_state:  # a chain's whole state (a calibration's break-away)
        return start_chain(n, m.n, m.n_state, m.law.sticks, np.array(config.initial_state))
    y0 = np.zeros(m.n_state)
    y0[m.n : 2 * m.n] = config.initial_bit_speed  # every inertia turning with the bit
    y0[m.n - 1] = config.initial_twist
    if m.top.inertia:
        y0[2 * m.n] = config.initial_bit_speed
    return start_chain(n, m.n, m.n_state, m.law.sticks, y0)


def advance(config: Config, P: np.ndarray, state: np.ndarray, window: tuple[int, int],
            outputs: Mapping[str, np.ndarray], summary: np.ndarray, *,
            vector: bool = True) -> None:  # fmt: skip
    """Integrate the samples ``P`` over the output times of ``window`` into ``outputs`` (column
    ``k - k0`` gets output time ``k``) and, in the run's last window, ``summary``; ``state``
    (:func:`start`) is carried from window to window."""
    if config.model.paper:
        driver.advance(config, P, state, window, outputs["bit_speed"], outputs["torque_on_bit"],
                       summary, vector=vector)  # fmt: skip
        return
    from .chain import advance_chain  # noqa: PLC0415

    advance_chain(config, P, state, window, outputs, summary)


def integrate(config: Config, P: np.ndarray, dtype: str | None = None, *, vector: bool = True
              ) -> tuple[dict[str, np.ndarray], np.ndarray]:  # fmt: skip
    """Every sample of ``P`` over the whole output grid, in one window.

    Returns
    -------
    outputs, summary
        ``{name: (n, [n_inertias,] n_times)}`` and ``(n, summary_width(config))``.
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    outputs = allocate(config, P.shape[0], config.n_times, fill=None, dtype=dtype)
    summary = np.empty((P.shape[0], summary_width(config)))
    advance(config, P, start(config, P.shape[0]), (0, config.n_times), outputs, summary,
            vector=vector)  # fmt: skip
    return outputs, summary


def summarize(config: Config, P: np.ndarray, *, vector: bool = True) -> np.ndarray:
    """The summaries of the samples ``P``, the trajectories discarded window by window
    (``config.chunk_times`` output times each), so memory stays a window's."""
    if config.model.paper:
        return driver.summarize(config, P, vector=vector)
    P = np.ascontiguousarray(P, dtype=np.float64)
    n, n_times = P.shape[0], config.n_times
    width = min(config.chunk_times, n_times)
    outputs = allocate(config, n, width)
    summary = np.empty((n, summary_width(config)))
    state = start(config, n)
    for k0 in range(0, n_times, width):
        advance(config, P, state, (k0, min(k0 + width, n_times)), outputs, summary)
    return summary

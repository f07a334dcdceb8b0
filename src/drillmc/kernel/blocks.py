"""A block of samples through its model's kernel: the one interface the executors use, whatever
the model (the paper's 1-DOF driver, :mod:`~drillmc.kernel.driver`, or the chain driver,
:mod:`~drillmc.kernel.chain`).

Outputs travel as a mapping of named arrays, ``{name: (rows, [inertia,] width)}``, one per
trajectory the configuration stores (:func:`output_fields`), so a model with more outputs needs no
new signature anywhere above the kernel.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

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
    from .chain_run import start_chain  # noqa: PLC0415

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
    from .chain_run import advance_chain  # noqa: PLC0415

    advance_chain(config, P, state, window, outputs, summary, vector=vector)


@dataclass(frozen=True)
class Integration:
    """Every sample of a call to :func:`integrate` over the whole output grid.

    It unpacks (and indexes) as ``bit_speed, torque_on_bit, summary``, what every model has::

        w, T, S = drillmc.integrate(config, P)

    Attributes
    ----------
    outputs
        Every trajectory the model computes, by name (:meth:`drillmc.models.chain.Chain.outputs`):
        ``bit_speed`` [rad/s] and ``torque_on_bit`` [N m] ``(n, n_times)``, and a chain's
        ``motor_torque``, ``string_torque`` [N m] and, with ``output.speeds = "all"``,
        ``speed`` ``(n, n_inertias, n_times)`` [rad/s].
    summary
        ``(n, summary_width(config))`` float64, the model's summaries in
        :attr:`drillmc.models.chain.Chain.summaries` order.
    """

    outputs: Mapping[str, np.ndarray]
    summary: np.ndarray

    @property
    def bit_speed(self) -> np.ndarray:
        """``(n, n_times)`` [rad/s]."""
        return self.outputs["bit_speed"]

    @property
    def torque_on_bit(self) -> np.ndarray:
        """``(n, n_times)`` [N m]."""
        return self.outputs["torque_on_bit"]

    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.bit_speed, self.torque_on_bit, self.summary

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter(self._arrays())

    def __getitem__(self, index: int) -> np.ndarray:
        return self._arrays()[index]

    def __len__(self) -> int:
        return 3


def integrate(
    config: Config,
    P: np.ndarray,
    dtype: str | None = None,
    *,
    vector: bool = True,
    out: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Integration:
    """Every sample of ``P`` (the model's parameter rows, :func:`drillmc.parameter_matrix`)
    over the whole output grid, in one window, whatever the model.

    Parameters
    ----------
    config
        The model, its transition and numerics.
    P
        ``(n, len(config.model.names))`` parameter rows.
    dtype
        Of the trajectories; ``config.dtype`` by default.
    vector
        The paper model's vectorised fast path (``False``: every step through the exact path;
        slower, bit-for-bit the same result); a chain has one path.
    out
        The paper model's ``bit_speed``, ``torque_on_bit`` and ``summary`` arrays to fill
        instead of new ones (at least ``n`` rows each); ``None`` for any other model.

    Returns
    -------
    Integration
        The trajectories by name and the summaries; unpacks as ``bit_speed, torque_on_bit,
        summary``.
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    n = P.shape[0]
    if out is not None:
        if not config.model.paper:
            raise ValueError(
                "out= fills the paper model's three arrays; a chain's outputs are allocated "
                "by integrate (Integration.outputs)"
            )
        w, T, summary = (a[:n] for a in out)
        outputs = {"bit_speed": w, "torque_on_bit": T}
    else:
        outputs = allocate(config, n, config.n_times, fill=None, dtype=dtype)
        summary = np.empty((n, summary_width(config)))
    advance(config, P, start(config, n), (0, config.n_times), outputs, summary, vector=vector)
    return Integration(outputs, summary)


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

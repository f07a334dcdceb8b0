"""What a sensor is to drillmc (docs/spec.md section 9): what a record's channel reports as a
function of the model's state, then the instrument's dynamics.

A sensor has two parts, each one module of :mod:`drillmc.sensors` that builds one object:

- a :class:`Reading`: which of the model's quantities the torque channel reports (the torque in
  the shaft just above the bit, or the torque on the bit, the friction's reaction);
- an :class:`Instrument`: the dynamics through which both channels, the torque and the bit
  speed, report it (none, a first-order lag, a second-order low-pass), declared by its
  parameters once; each channel has its own values, named ``<parameter>_<channel>``
  (``tau_torque``, ``tau_speed``).

A sensor acts on the model's signals on the record's time grid, after the kernel (numpy and
scipy only): it changes no run, only what a calibration compares with the record.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ..signal_kernels import lfilter
from ..spec import ParameterSpec

#: The channels an instrument reports, each through its own parameters' values.
CHANNELS = ("torque", "speed")


@dataclass(frozen=True)
class Reading:
    """What the torque channel reports of the model.

    Attributes
    ----------
    name
        ``[sensors] torque = "<name>"``.
    title
        One line: what the channel is.
    equation
        The reported quantity as a formula, for the documentation and the fit file.
    signal
        The model's signal it is (:class:`drillmc.calibration.Signals`' field):
        ``"string_torque"`` or ``"friction_torque"``.
    """

    name: str
    title: str
    equation: str
    signal: str


#: ``respond(x, dt, values) -> y``: the instrument's output ``y`` of inputs ``x`` (rows of
#: samples every ``dt`` seconds from the run's start), each row through its own parameter
#: values (``values[name]``, one a row, by the instrument's own parameter names), started with
#: the output equal to the input.
Respond = Callable[[np.ndarray, float, Mapping[str, np.ndarray]], np.ndarray]


@dataclass(frozen=True)
class Instrument:
    """The dynamics through which a channel reports its quantity.

    Attributes
    ----------
    name
        ``[sensors] instrument = "<name>"``.
    title
        One line.
    equation
        Its equation, for the documentation.
    parameters
        Its parameters, per channel (``tau`` [s]: the channels' ``tau_torque``, ``tau_speed``).
        A parameter's ``default`` is the identity where one exists (a lag of 0 s).
    bounds
        Each parameter's default search bounds for a calibration, in its units.
    log_scale
        The parameters searched in log space.
    respond
        :data:`Respond`.
    """

    name: str
    title: str
    equation: str
    parameters: tuple[ParameterSpec, ...]
    bounds: Mapping[str, tuple[float, float]]
    log_scale: tuple[str, ...]
    respond: Respond

    def channel_parameters(self) -> tuple[ParameterSpec, ...]:
        """Every channel's parameters, named ``<parameter>_<channel>`` (``tau_torque``)."""
        return tuple(
            ParameterSpec(
                f"{p.name}_{channel}",
                p.units,
                f"{p.long_name} of the {channel} channel",
                p.default,
                p.low,
                p.strict,
            )
            for channel in CHANNELS
            for p in self.parameters
        )


def linear_filter(
    x: np.ndarray, coefficients: Callable[[int], tuple[np.ndarray, np.ndarray]]
) -> np.ndarray:
    """Rows of ``x`` through the discrete linear filters ``coefficients(row) -> (b, a)``, each
    started in its steady state at the row's first value (the output equal to the input):
    scipy's ``lfilter``, bit for bit. The rows whose filters have as many taps are filtered
    together (:func:`drillmc.signal_kernels.lfilter`); a filter without poles (one ``a``),
    which scipy runs as a convolution, by scipy's ``lfilter`` itself."""
    from scipy.signal import lfilter as scipy_lfilter  # noqa: PLC0415

    x = np.atleast_2d(np.asarray(x, float))
    y = np.empty_like(x)
    filters = [coefficients(r) for r in range(len(x))]
    groups: dict[tuple[int, int], list[int]] = {}  # (taps of b, of a): its rows
    for r, (b, a) in enumerate(filters):
        groups.setdefault((len(b), len(a)), []).append(r)
    for (nb, na), rows in groups.items():
        if na == 1:
            states = steady_states([filters[r] for r in rows])
            for r, zi in zip(rows, states, strict=True):
                y[r], _ = scipy_lfilter(*filters[r], x[r], zi=zi * x[r, 0])
            continue
        n = max(nb, na)  # scipy pads the shorter with zeros
        b, a = np.zeros((len(rows), n)), np.zeros((len(rows), n))
        for i, r in enumerate(rows):
            b[i, :nb], a[i, :na] = filters[r]
        zi = np.array(steady_states([filters[r] for r in rows]))
        at = slice(None) if len(rows) == len(x) else rows  # all alike: no copy of x
        y[at] = lfilter(b, a, x[at], zi * x[at, :1])
    return y


def steady_states(filters: list[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
    """Each filter's ``(b, a)`` state for a unit step's steady state: what
    ``scipy.signal.lfilter_zi`` gives, by its own arithmetic (``a`` normalised, the companion
    matrix's ``I - A`` solved against ``b[1:] - a[1:] b[0]``), in one stacked solve for the
    filters of each shape (a fit's candidates each have a lag of their own: one
    ``lfilter_zi`` a row was a twentieth of a fit's time). Each filter's ``a[0]`` is nonzero."""
    out: list[np.ndarray] = [np.zeros(0)] * len(filters)
    shapes: dict[tuple[int, int], list[int]] = {}
    for i, (b, a) in enumerate(filters):
        shapes.setdefault((len(b), len(a)), []).append(i)
    for (nb, na), members in shapes.items():
        n = max(nb, na)
        if n == 1:
            continue
        b, a = np.zeros((len(members), n)), np.zeros((len(members), n))
        b[:, :nb] = [filters[i][0] for i in members]
        a[:, :na] = [filters[i][1] for i in members]
        a0 = a[:, :1].copy()
        scaled = a0[:, 0] != 1.0
        b[scaled], a[scaled] = b[scaled] / a0[scaled], a[scaled] / a0[scaled]
        companion_T = np.zeros((len(members), n - 1, n - 1))  # scipy.linalg.companion(a).T
        companion_T[:, :, 0] = -a[:, 1:] / (1.0 * a[:, :1])
        companion_T[:, np.arange(n - 2), np.arange(1, n - 1)] = 1.0
        rhs = (b[:, 1:] - a[:, 1:] * b[:, :1])[..., None]
        zi = np.linalg.solve(np.eye(n - 1) - companion_T, rhs)[..., 0]
        for row, i in enumerate(members):
            out[i] = zi[row]
    return out

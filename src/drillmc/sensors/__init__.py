"""Sensors, one module each (docs/spec.md section 9), their registries, and a model's
``[sensors]`` table.

What a rig's channels report of the model: the torque channel's :class:`~.base.Reading`
(:mod:`.string`, :mod:`.bit`) and the :class:`~.base.Instrument` both channels report through
(:mod:`.none`, :mod:`.lag`, :mod:`.second_order`)::

    [sensors]
    torque = "bit"          # the torque on the bit, T_fb (default "string": the shaft's)
    instrument = "lag"      # default "none"
    tau_torque = 0.02       # s
    tau_speed = 0.0         # s

A sensor's parameters are fixed here or fitted by ``drillmc calibrate --fit tau_torque``, like
a model's. To add a reading or an instrument, write a module like :mod:`.lag` and name it in
:data:`READINGS` or :data:`INSTRUMENTS`; or, from another package, declare the module as an
entry point of the ``drillmc.sensors`` group (:mod:`drillmc.plugins`): drillmc takes its
``SENSOR``, a :class:`~.base.Reading` (into :data:`READINGS`) or an :class:`~.base.Instrument`
(into :data:`INSTRUMENTS`). The configuration, the calibration, the fit file and the
documentation find it there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..plugins import Group, Registry
from ..spec import ParameterSpec
from . import bit, lag, none, second_order, string
from .base import CHANNELS, Instrument, Reading

#: The entry points of other packages' sensors: a module whose ``SENSOR`` is a :class:`Reading`
#: or an :class:`Instrument`, which goes into :data:`READINGS` or :data:`INSTRUMENTS`.
GROUP = Group(
    name="drillmc.sensors",
    attribute="SENSOR",
    kinds=(Reading, Instrument),
    key="name",
    what="sensor",
    example="as drillmc/sensors/lag.py defines INSTRUMENT",
)

#: Every reading of the torque channel by its ``[sensors] torque`` name: drillmc's own, then
#: the plugins' (read on first use).
READINGS: Registry[Reading] = Registry(GROUP, Reading, (string.READING, bit.READING))
#: Every instrument by its ``[sensors] instrument`` name: drillmc's own, then the plugins'.
INSTRUMENTS: Registry[Instrument] = Registry(
    GROUP, Instrument, (none.INSTRUMENT, lag.INSTRUMENT, second_order.INSTRUMENT)
)
#: The ``[sensors]`` table's keys that choose the parts.
KEYS = {"torque": "the torque channel's reading", "instrument": "the channels' instrument"}


@dataclass(frozen=True)
class Sensors:
    """A model's sensors: the torque channel's reading and the instrument of both channels, with
    its parameters' values (by channel name: ``tau_torque``)."""

    torque: Reading = string.READING
    instrument: Instrument = none.INSTRUMENT
    values: Mapping[str, float] = field(default_factory=dict)

    @property
    def parameters(self) -> tuple[ParameterSpec, ...]:
        """The instrument's parameters, per channel (``tau_torque``, ``tau_speed``)."""
        return self.instrument.channel_parameters()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def is_default(self) -> bool:
        """drillmc 0.9.0's reading: the shaft's torque, an ideal instrument."""
        return self.torque is string.READING and self.instrument is none.INSTRUMENT

    def bounds(self, name: str) -> tuple[float, float]:
        """A channel parameter's default search bounds."""
        return self.instrument.bounds[_base(name)]

    def log_scale(self, name: str) -> bool:
        return _base(name) in self.instrument.log_scale

    def report(
        self,
        channel: str,
        x: np.ndarray,
        dt: float,
        values: Mapping[str, np.ndarray] | None = None,
    ) -> np.ndarray:
        """What ``channel`` (``"torque"``, ``"speed"``) reports of its quantity ``x`` (rows
        sampled every ``dt`` seconds from the run's start): through the instrument, each row
        at ``values`` (by channel name, one a row) where given, else at the fixed values."""
        given = dict(values or {})
        mine = {
            p.name: np.asarray(
                given.get(f"{p.name}_{channel}", self.values[f"{p.name}_{channel}"]), float
            )
            for p in self.instrument.parameters
        }
        return self.instrument.respond(x, dt, mine)

    def to_table(self) -> dict[str, Any]:
        """The ``[sensors]`` table (``{}``: the default)."""
        if self.is_default:
            return {}
        return {
            "torque": self.torque.name,
            "instrument": self.instrument.name,
            **{n: float(self.values[n]) for n in self.names},
        }

    def describe(self, values: Mapping[str, float] | None = None) -> str:
        """One line: the reading and the instrument's parameters (a fit file's ``sensors``
        attribute, ``info``'s line), at ``values`` where given."""
        shown = dict(self.values) | dict(values or {})
        parts = [
            f"torque: {self.torque.name} ({self.torque.equation})",
            f"instrument: {self.instrument.name} ({self.instrument.equation})",
        ]
        parts += [f"{p.name} = {shown[p.name]:.6g} {p.units}" for p in self.parameters]
        return "; ".join(parts)


def _base(name: str) -> str:
    """``tau`` of ``tau_torque``."""
    for channel in CHANNELS:
        if name.endswith(f"_{channel}"):
            return name[: -len(channel) - 1]
    return name


def every_parameter() -> dict[str, tuple[Instrument, ParameterSpec]]:
    """Every instrument's channel parameters by name, with their instrument: the first in
    :data:`INSTRUMENTS` that has the name (drillmc's own before a plugin's, so that a plugin's
    instrument with a parameter of the same name changes nothing of theirs)."""
    found: dict[str, tuple[Instrument, ParameterSpec]] = {}
    for i in INSTRUMENTS.values():
        for p in i.channel_parameters():
            found.setdefault(p.name, (i, p))
    return found


def is_log_scale(name: str) -> bool:
    """Whether a channel parameter (of any instrument) is searched in log space."""
    found = every_parameter().get(name)
    return found is not None and _base(name) in found[0].log_scale


def from_table(table: Any) -> Sensors:
    """The :class:`Sensors` of a ``[sensors]`` table (``None``: the default).

    Raises
    ------
    ConfigError
        Keyed ``sensors.<key>``: not a table, an unknown reading, instrument or key, a
        parameter of another instrument, a value that is no finite number within its sign.
    """
    if table is None:
        return Sensors()
    if not isinstance(table, dict):
        raise ConfigError("sensors", "expected a table")
    reading = _choice("sensors.torque", table.get("torque", string.READING.name), READINGS)
    instrument = _choice(
        "sensors.instrument", table.get("instrument", none.INSTRUMENT.name), INSTRUMENTS
    )
    own = {p.name: p for p in instrument.channel_parameters()}
    others = every_parameter()
    for key in table:
        if key in KEYS or key in own:
            continue
        if key in others:
            raise ConfigError(
                f"sensors.{key}",
                f"is a parameter of the "
                f"{others[key][0].name!r} instrument, not of {instrument.name!r}; "
                f'set sensors.instrument = "{others[key][0].name}"',
            )
        raise ConfigError(
            f"sensors.{_short(key)}", f"unknown key; allowed: {', '.join((*KEYS, *own))}"
        )
    values = {}
    for name, spec in own.items():
        value = table.get(name, spec.default)
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise ConfigError(
                f"sensors.{name}", f"{value!r} is not a finite number [{spec.units}]"
            )
        problem = spec.check(float(value))
        if problem is not None:
            raise ConfigError(f"sensors.{name}", problem)
        values[name] = float(value)
    return Sensors(reading, instrument, values)


def _choice(key: str, value: Any, allowed: Mapping[str, Any]) -> Any:
    if not isinstance(value, str) or value not in allowed:
        raise ConfigError(key, f"{value!r} is not one of {', '.join(map(repr, allowed))}")
    return allowed[value]


def _short(key: Any) -> str:
    text = str(key)
    return text if len(text) <= 40 else text[:37] + "..."


__all__ = [
    "CHANNELS",
    "INSTRUMENTS",
    "READINGS",
    "Instrument",
    "Reading",
    "Sensors",
    "from_table",
    "every_parameter",
    "is_log_scale",
]

"""A measured top drive: the ``[drive]`` table's record of ``Omega(t)`` (:class:`Drive`), its
knots read from the record once, or given back (a result's ``/drive``), and checked to cover the
run on its step grid."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..measurement import SPEED_UNITS, read_signals
from .values import _boolean, _changed, _choice, _digest, _number, _short


@dataclass(frozen=True, eq=False)
class Drive:
    """A measured top-drive speed ``Omega(t)``, the same for every sample, interpolated
    linearly between its knots (``[drive] top_speed``).

    ``time`` and ``top_speed`` are read from the file once, when the configuration is first
    loaded: the knots that cover the run, on the run's clock (the record's time less
    ``start``); a result file stores them (``/drive/time``, ``/drive/top_speed``) and is read
    back with them (:func:`config_from_dict`'s ``drive_values``), so ``file`` is only the
    record's provenance, with ``digest``.
    """

    time: np.ndarray
    """Knot times on the run's clock [s], increasing, the first <= 0, the last >= t_end."""
    top_speed: np.ndarray
    """The top speed at the knots [rad/s]."""
    file: str
    """The record it was read from (CSV with ``time`` and ``top_speed``, or ``.mat``), its
    resolved absolute path."""
    start: float
    """The record's time at the run's ``t = 0`` [s]."""
    columns: tuple[tuple[str, str], ...] = ()
    """The record's names of ``time`` and ``top_speed``, where they differ."""
    speed_unit: str = "rad/s"
    """The record's unit of speed (``rad/s`` or ``rpm``)."""
    digest: str = ""
    """The SHA-256 of the record's bytes as read (``drive.sha256``; "": not known)."""
    wob: np.ndarray | None = None
    """The record's weight on bit at the knots [N] (``drive.wob``; ``None``: not read), the
    field law's WOB, piecewise linear between them (``/drive/wob`` of a result)."""

    def mean(self, t_end: float) -> float:
        """The mean top speed over ``[0, t_end]`` [rad/s] (the trapezoidal rule on the knots,
        exact for the interpolant)."""
        grid = np.union1d(self.time[(self.time > 0) & (self.time < t_end)], [0.0, t_end])
        speed = np.interp(grid, self.time, self.top_speed)
        return float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(grid)) / t_end)

    def to_toml_value(self) -> dict[str, Any]:
        return {
            "top_speed": self.file,
            "sha256": self.digest,
            "start": self.start,
            "columns": dict(self.columns),
            "speed_unit": self.speed_unit,
            "wob": self.wob is not None,
        }

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Drive)
            and self.to_toml_value() == other.to_toml_value()
            and np.array_equal(self.time, other.time)
            and np.array_equal(self.top_speed, other.top_speed)
            and (self.wob is None) == (other.wob is None)
            and (self.wob is None or np.array_equal(self.wob, other.wob))
        )

    @property
    def knots(self) -> tuple[np.ndarray, ...]:
        """``(time, top_speed)``, and ``wob`` if read: what :func:`config_from_dict`'s
        ``drive_values`` takes back."""
        return (
            (self.time, self.top_speed)
            if self.wob is None
            else (self.time, self.top_speed, self.wob)
        )


def _drive(
    table: dict[str, Any],
    t_end: float,
    dt: float,
    values: tuple[np.ndarray, ...] | None,
) -> Drive | None:
    """The ``[drive]`` table's measured drive (``None`` if ``top_speed`` is ``""``), its knots
    from ``values`` if given, else read from the file (its path absolute), and kept where they
    cover the run.

    A knot within ``1e-9 dt`` of a step boundary ``i*dt`` is put on it (a record at 1 kHz less
    ``start`` misses the grid by rounding, 1e-15 s): a step then holds no knot and takes the
    kernel's fast path. Knots read from a file pass the check that knots given back
    (``values``, a result's ``/drive``) must pass, :func:`_check_knots`, before they are kept:
    two that would fall on one step boundary are refused, naming them."""
    file = table["top_speed"]
    if not isinstance(file, str):
        raise ConfigError("drive.top_speed", "expected the path of a CSV or .mat record")
    digest = _digest("drive.sha256", table["sha256"])
    start = _number("drive.start", table["start"])
    unit = _choice("drive.speed_unit", table["speed_unit"], tuple(SPEED_UNITS))
    columns = table["columns"]
    wob = _boolean("drive.wob", table["wob"])
    if not isinstance(columns, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in columns.items()
    ):
        raise ConfigError(
            "drive.columns",
            'expected a table of names, e.g. {time = "t", top_speed = "Top_Speed"}',
        )
    if not file:
        if digest:
            raise ConfigError("drive.sha256", "is given, but drive.top_speed names no record")
        if wob:
            raise ConfigError("drive.wob", "is true, but drive.top_speed names no record")
        return None
    if values is None:
        time, speed, weight, file, digest = _read_drive(
            file, columns, unit, wob, start, t_end, dt, digest
        )
    else:
        if len(values) != 2 + wob:
            raise ConfigError(
                "drive.wob",
                "the stored drive's knots "
                + (
                    "lack the weight on bit (/drive/wob)"
                    if wob
                    else "hold a weight on bit that drive.wob does not name"
                ),
            )
        time, speed = (_owned(v) for v in values[:2])
        weight = _owned(values[2]) if wob else None
        if time.ndim == 1:
            snapped = _on_grid(time, dt)
            time = time if np.array_equal(snapped, time) else snapped
    _check_knots(time, speed, t_end)
    if weight is not None:
        _check_knots(time, weight, t_end)
        if not (weight >= 0.0).all():
            raise ConfigError(
                "drive.wob",
                f"the weight on bit of {_short(file)} falls to "
                f"{float(weight.min()):g} N; it must be >= 0",
            )
    for array in (time, speed) if weight is None else (time, speed, weight):
        array.setflags(write=False)  # shared, not copied, by the configurations made from it
    return Drive(
        time=time,
        top_speed=speed,
        file=file,
        start=start,
        columns=tuple(sorted(columns.items())),
        speed_unit=unit,
        digest=digest,
        wob=weight,
    )


def _read_drive(
    file: str,
    columns: dict[str, str],
    unit: str,
    wob: bool,
    start: float,
    t_end: float,
    dt: float,
    digest: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, str, str]:
    """The knots of a measured drive read from its record ``file``: time on the run's clock and
    on the step grid, top speed, and the weight on bit if ``wob``, over the run; with the
    record's resolved path and SHA-256 (checked against ``digest`` if given)."""
    weight = None
    signals = ("time", "top_speed", "wob") if wob else ("time", "top_speed")
    record = read_signals(
        file, signals, columns=columns, speed_unit=unit, key="drive.top_speed", least=2
    )
    if digest and digest != record.digest:
        raise _changed("drive.sha256", file, record.digest, digest)
    time, speed = record.data["time"], record.data["top_speed"]
    time -= start  # in place: the record's own array, on the run's clock
    if not (time[0] <= 0.0 and time[-1] >= t_end):
        raise ConfigError(
            "drive.top_speed",
            f"{_short(file)} covers {time[0] + start:g} .. {time[-1] + start:g} s; the run "
            f"needs drive.start .. drive.start + simulation.t_end = {start:g} .. "
            f"{start + t_end:g} s",
        )
    first = int(np.searchsorted(time, 0.0, side="right")) - 1
    last = int(np.searchsorted(time, t_end, side="left"))
    kept = time[first : last + 1]
    time, speed = _on_grid(kept, dt), speed[first : last + 1].copy()
    if wob:
        weight = record.data["wob"][first : last + 1].copy()
    merged = np.flatnonzero(np.diff(time) <= 0)
    if merged.size:
        i = int(merged[0])
        a, b = float(kept[i] + start), float(kept[i + 1] + start)
        raise ConfigError(
            "drive.top_speed",
            f"the sample at {record.where(first + i)} and the next, at {a!r} and {b!r} s, "
            "would fall on one step boundary, as each knot within 1e-9 * simulation.dt = "
            f"{1e-9 * dt:g} s of one is put on it; remove one of them",
        )
    file, digest = record.path, record.digest
    return time, speed, weight, file, digest


def _owned(values: Any) -> np.ndarray:
    """Knots given back as a float64 array: one already frozen (a configuration's) shared, any
    other copied (the configuration owns its values)."""
    if (
        isinstance(values, np.ndarray)
        and values.dtype == np.float64
        and not (values.flags.writeable)
    ):
        return values
    return np.array(values, dtype=np.float64)


def _check_knots(time: np.ndarray, speed: np.ndarray, t_end: float) -> None:
    """Refuse knots that are not increasing or do not cover ``[0, t_end]``: the check of a
    drive given back (a result's ``/drive``), which a drive read from a file passes too."""
    if not (
        time.ndim == speed.ndim == 1
        and time.shape == speed.shape
        and time.size >= 2
        and np.isfinite(time).all()
        and np.isfinite(speed).all()
        and (np.diff(time) > 0).all()
        and time[0] <= 0.0
        and time[-1] >= t_end
    ):
        raise ConfigError(
            "drive.top_speed", "the stored drive is not increasing knots that cover the run"
        )


def _on_grid(time: np.ndarray, dt: float) -> np.ndarray:
    """``time`` with each value within ``1e-9 dt`` of a multiple of ``dt`` put on it."""
    grid = np.round(time / dt) * dt
    return np.where(np.abs(grid - time) <= 1e-9 * dt, grid, time)

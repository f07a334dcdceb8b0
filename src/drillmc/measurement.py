"""Measured records of a real drill string (a test rig): reading them in SI units, and the
statistics a calibration compares, computed by one rule for measured and simulated signals.

A record is the top-drive speed, the bit speed and the torque on bit against time. It is read
from a CSV file (header ``time, top_speed, bit_speed, torque_on_bit``, SI units) or a MATLAB
``.mat`` file (:func:`scipy.io.loadmat`) whose variable names are mapped to those four
(``columns``), with speeds in rad/s or RPM (``speed_unit``), so a rig's file is read as it is:
for the rig of Real, Lobo, Ritto and Pinto (2018) in ``tests/data/`` (its README cites it)::

    read_measurement("175_completo_1.mat", columns=RIG_COLUMNS, speed_unit="rpm")

The statistics (:func:`statistics`) follow the calibration literature on that rig (Lobo et al.
2020): the bit speed low-passed at 10 Hz (4th-order Butterworth, forward and backward, so
without phase lag), "stuck" below 0.3 rad/s; the stick-slip period is the mean time between the
starts of consecutive stuck spells; the peak speed the low-passed signal's maximum.

A record is read once (:mod:`drillmc.datafile`): a regular file only, its memory counted first
(:func:`drillmc.resources.check_data`), its SHA-256 taken of the bytes read. A CSV's first bad
line is named (a UTF-8 byte-order mark is stripped); of a ``.mat`` file the variables are listed
first and only those asked for are loaded. Every value must be finite and of magnitude at most
:data:`LARGEST`; what is wrong with the file is keyed by the argument or setting that named it,
a name that ``columns`` gave and the file lacks by ``columns``.
"""

from __future__ import annotations

import functools
import io
import math
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import datafile, resources
from .errors import ConfigError
from .signal_kernels import sosfiltfilt

#: The four signals of a record, in SI units.
SIGNALS = ("time", "top_speed", "bit_speed", "torque_on_bit")
#: A record's optional signal: the weight on bit [N], read where ``columns`` names it or a CSV
#: has a ``wob`` column (the field law's layer quantity, :mod:`drillmc.laws.field`).
OPTIONAL = ("wob",)
#: The variable names of the rig record ``175_completo_1.mat``, its weight on bit among them
#: (``WOB_Sample_175_complete``, in N: 340-743 N over the record, as the data's README says).
RIG_COLUMNS = {
    "time": "Time_Sample_175_complete",
    "top_speed": "Top_Speed_Sample_175_complete",
    "bit_speed": "Bit_Speed_Sample_175_complete",
    "torque_on_bit": "Bit_Torque_Sample_175_complete",
    "wob": "WOB_Sample_175_complete",
}
SPEED_UNITS = {"rad/s": 1.0, "rpm": 2.0 * math.pi / 60.0}
#: The low-pass filter's cut-off [Hz] and order, and the speed below which the bit is stuck.
CUTOFF = 10.0
ORDER = 4
STUCK_BELOW = 0.3  # rad/s
#: The largest magnitude a record's value may have, in SI units (a time of 30,000 years, a
#: speed of 10^12 rad/s): anything above is no measurement, and would overflow the arithmetic
#: that reads and compares records.
LARGEST = 1e12


@dataclass(frozen=True)
class Measurement:
    """A measured record: ``time`` [s], ``top_speed`` and ``bit_speed`` [rad/s],
    ``torque_on_bit`` [N m], each 1-D of the same length, ``time`` increasing and uniform."""

    time: np.ndarray
    top_speed: np.ndarray
    bit_speed: np.ndarray
    torque_on_bit: np.ndarray
    source: str
    """The record's file name."""
    path: str = ""
    """The record's absolute path, links resolved ("": not read from a file)."""
    digest: str = ""
    """The SHA-256 of the record's bytes as read ("": not read from a file)."""
    wob: np.ndarray | None = None
    """The weight on bit [N], if the record has it (:data:`OPTIONAL`)."""

    @property
    def dt(self) -> float:
        """The sampling interval [s], to 12 significant digits (a recorded clock's steps
        differ in the last bits)."""
        return float(f"{(self.time[-1] - self.time[0]) / (len(self.time) - 1):.12g}")

    def window(self, t0: float, t1: float) -> Measurement:
        """The samples with ``t0 <= time <= t1`` [s].

        Raises
        ------
        ConfigError
            Keyed ``window``: a time is not a number or infinite, the window is empty or not
            inside the record.
        """
        lo, hi = float(self.time[0]), float(self.time[-1])
        for name, t in (("T0", t0), ("T1", t1)):  # a NaN compares false: it is no "empty" window
            if not math.isfinite(t):
                what = "not a number" if math.isnan(t) else "not a finite time"
                raise ConfigError(
                    "window",
                    f"{name} = {t} is {what}; give T0 < T1 in seconds "
                    f"inside the record's [{lo:g}, {hi:g}] s",
                )
        if not t0 < t1:
            raise ConfigError("window", f"[{t0}, {t1}] is empty; need T0 < T1")
        if t0 < lo or t1 > hi:
            raise ConfigError(
                "window", f"[{t0}, {t1}] s is not inside the record's [{lo:g}, {hi:g}] s"
            )
        return self.select((self.time >= t0) & (self.time <= t1))

    def select(self, keep: np.ndarray) -> Measurement:
        """The samples where ``keep`` (boolean, one per sample) is true."""
        return Measurement(
            *(getattr(self, s)[keep] for s in SIGNALS),
            source=self.source,
            path=self.path,
            digest=self.digest,
            wob=None if self.wob is None else self.wob[keep],
        )


def read_measurement(
    path: str | Path, *, columns: dict[str, str] | None = None, speed_unit: str = "rad/s"
) -> Measurement:
    """Read a measured record (CSV or ``.mat``; see the module), once.

    Parameters
    ----------
    path
        The record (relative: to the working directory).
    columns
        The file's name of each of :data:`SIGNALS` (``None``: the names themselves), and of
        the weight on bit (``wob``, in N) if it is to be read; a CSV's ``wob`` column is read
        without it.
    speed_unit
        ``"rad/s"`` or ``"rpm"``: the unit of both speeds in the file.

    Raises
    ------
    ConfigError
        Keyed ``DATA`` (``columns`` for a name ``columns`` gave, ``speed_unit`` for the
        unit), in one line: the file cannot be read, a signal is missing, a value is not a
        number or too large, the signals are of different lengths, time is not increasing and
        uniform; a CSV's first bad line is named.
    """
    wanted = SIGNALS + (OPTIONAL if "wob" in (columns or {}) else ())
    signals = read_signals(path, wanted, columns=columns, speed_unit=speed_unit, optional=OPTIONAL)
    time = signals.data["time"]
    step = np.diff(time)
    if np.ptp(step) > 1e-6 * step.mean():
        off = np.abs(step - np.median(step))
        row = int(np.argmax(off > 0.5e-6 * step.mean())) + 1
        raise ConfigError(
            "DATA",
            f"time in {signals.where(row)} is not increasing at a uniform "
            f"rate: it steps by {step[row - 1]:.6g} s there, by "
            f"{np.median(step):.6g} s mostly",
        )
    return Measurement(
        *(signals.data[s] for s in SIGNALS),
        source=Path(path).name,
        path=signals.path,
        digest=signals.digest,
        wob=signals.data.get("wob"),
    )


@dataclass(frozen=True)
class Signals:
    """Some of a record's :data:`SIGNALS` as :func:`read_signals` read them."""

    data: dict[str, np.ndarray]
    """Each signal in SI units, float64, ``time`` [s] strictly increasing."""
    path: str
    """The record's absolute path, links resolved."""
    digest: str
    """The SHA-256 of the record's bytes as read."""
    where: Callable[[int], str]
    """Where a sample (0-based) is in the file, for a message (a CSV's line)."""


def read_signals(
    path: str | Path,
    signals: tuple[str, ...],
    *,
    columns: dict[str, str] | None = None,
    speed_unit: str = "rad/s",
    key: str = "DATA",
    least: int = 3,
    optional: tuple[str, ...] = (),
) -> Signals:
    """Some of a record's :data:`SIGNALS` (``time`` among them), read once
    (:func:`drillmc.datafile.read`: its memory counted first, its SHA-256 of the bytes read).

    ``columns`` and ``speed_unit`` as for :func:`read_measurement`; ``key`` names the setting
    or argument that gave ``path`` in the errors (:class:`ConfigError`): what is wrong with the
    file is keyed ``key``, a name that ``columns`` gave and the file lacks ``columns`` (or
    the setting's ``columns``: ``drive.columns`` for ``drive.top_speed``), the unit
    ``speed_unit`` (or the setting's); ``least``: the fewest samples allowed; ``optional``:
    signals (of :data:`OPTIONAL`) a CSV's column of that name gives when ``signals`` lacks
    them.
    """
    unit_key = "speed_unit" if key == "DATA" else f"{key.rpartition('.')[0]}.speed_unit"
    columns_key = "columns" if key == "DATA" else f"{key.rpartition('.')[0]}.columns"
    if speed_unit not in SPEED_UNITS:
        raise ConfigError(unit_key, f"{speed_unit!r}; choose one of {', '.join(SPEED_UNITS)}")
    given = dict(columns or {})
    unknown = set(given) - set(SIGNALS) - set(OPTIONAL)
    if unknown:
        raise ConfigError(
            columns_key,
            f"{', '.join(sorted(unknown))} is not a signal; the "
            f"signals are {', '.join(SIGNALS + OPTIONAL)}",
        )
    names = {s: given.get(s, s) for s in signals}
    twice = [name for name in set(names.values()) if list(names.values()).count(name) > 1]
    if twice:
        raise ConfigError(columns_key, f"{twice[0]!r} is named for more than one signal")
    file = datafile.read(path, key, "a CSV or .mat record")
    if Path(path).suffix.lower() == ".mat":
        raw = _read_mat(file, key, names, given, columns_key)

        def where(row: int) -> str:
            return f"{file.shown} sample {row + 1}"
    else:
        table = datafile.read_csv(file, key, f"column names ({', '.join(SIGNALS)})")
        for signal in optional:
            if signal not in names and signal in table.names:
                names[signal] = signal
                signals = (*signals, signal)
        for signal, name in names.items():
            if name not in table.names:
                raise _missing(
                    file, signal, name, table.names, key if signal not in given else columns_key
                )
        raw = {name: table.column(name) for name in names.values()}
        where = table.where
    data = {}
    for signal in signals:
        name = names[signal]
        try:
            if np.asarray(raw[name]).dtype.kind not in "biuf":  # e.g. a cell, a struct, complex
                raise TypeError
            values = np.asarray(raw[name], dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise ConfigError(
                key, f"{name!r} in {file.shown} is not an array of real numbers"
            ) from None
        label = f"{signal}" + (f" ({name!r})" if name != signal else "")
        datafile.check_values(values, key, where=where, label=label, largest=LARGEST)
        if signal in ("top_speed", "bit_speed") and SPEED_UNITS[speed_unit] != 1.0:
            values *= SPEED_UNITS[speed_unit]  # in place: each column is read for one signal
        data[signal] = values
    lengths = {signal: len(v) for signal, v in data.items()}
    if len(set(lengths.values())) != 1:
        shown = ", ".join(f"{signal} {n:,}" for signal, n in lengths.items())
        raise ConfigError(
            key, f"the signals of {file.shown} are not of one length ({shown} samples)"
        )
    if lengths["time"] < least:
        raise ConfigError(
            key, f"{file.shown} has {lengths['time']} samples; at least {least} are needed"
        )
    step = np.diff(data["time"])
    if not (step > 0).all():
        row = int(np.argmax(~(step > 0))) + 1
        now, before = float(data["time"][row]), float(data["time"][row - 1])
        raise ConfigError(
            key,
            f"time in {where(row)} is {now!r} s, not after the {before!r} s "
            "before it: time must increase",
        )
    return Signals(data, file.path, file.digest, where)


def _missing(
    file: datafile.DataFile, signal: str, name: str, has: Iterable[str], key: str
) -> ConfigError:
    listed = sorted(has)
    shown = ", ".join(listed[:12]) + (", ..." if len(listed) > 12 else "")
    return ConfigError(key, f"{file.shown} has no variable {name!r} for {signal}; it has {shown}")


def _read_mat(
    file: datafile.DataFile,
    key: str,
    names: dict[str, str],
    given: dict[str, str],
    columns_key: str,
) -> dict[str, np.ndarray]:
    """The variables ``names`` of a MATLAB file's bytes, their memory counted first (from the
    file's own list of variables) and nothing else read."""
    from scipy.io import loadmat, whosmat  # noqa: PLC0415

    def refused(exc: BaseException) -> ConfigError:
        words = " ".join(str(exc).split()) or type(exc).__name__
        return ConfigError(key, f"{file.shown} is not a readable MATLAB file ({words[:200]})")

    if not file.data:
        raise ConfigError(key, f"{file.shown} is empty")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a file scipy warns about is not read on
            listed = {name: shape for name, shape, _ in whosmat(io.BytesIO(file.data))}
    except Exception as exc:  # noqa: BLE001  (scipy's parser of a user's bytes: any failure)
        raise refused(exc) from None
    for signal, name in names.items():
        if name not in listed:
            raise _missing(file, signal, name, listed, key if signal not in given else columns_key)
    wanted = sorted(set(names.values()))
    values = sum(math.prod(listed[name]) for name in wanted)
    # a variable is decompressed, then converted to float64: count it twice over
    resources.check_data(f"reading {file.shown}", len(file.data), 2 * values, key=key)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            loaded = loadmat(io.BytesIO(file.data), variable_names=wanted)
    except Exception as exc:  # noqa: BLE001  (as above)
        raise refused(exc) from None
    missing = [name for name in wanted if name not in loaded]
    if missing:
        raise refused(KeyError(f"variable {missing[0]!r} cannot be read"))
    return {name: loaded[name] for name in wanted}


#: The fewest samples :func:`low_pass` filters: more than ``sosfiltfilt``'s default padding,
#: three times the taps of its second-order sections (15 for the 4th order).
FILTER_SAMPLES = 3 * (2 * ((ORDER + 1) // 2) + 1) + 1


def check_filter(record: Measurement, key: str = "DATA") -> None:
    """Refuse a record the cost's :func:`low_pass` at :data:`CUTOFF` cannot filter: sampled at
    or below twice the cut-off (the cut-off at or above the Nyquist frequency), or shorter
    than :data:`FILTER_SAMPLES`.

    Raises
    ------
    ConfigError
        Keyed ``key``, in one line: the record's rate, the cut-off and the rate it needs.
    """
    rate = 1.0 / record.dt
    if not rate > 2.0 * CUTOFF:
        raise ConfigError(
            key,
            f"{record.source} is sampled at {rate:.4g} Hz (every "
            f"{record.dt:.4g} s); the cost low-passes the bit speed and the torque "
            f"at {CUTOFF:g} Hz, which needs a sampling rate above {2 * CUTOFF:g} Hz "
            "(twice the cut-off): give a record sampled faster",
        )
    if len(record.time) < FILTER_SAMPLES:
        raise ConfigError(
            key,
            f"{record.source} has {len(record.time)} samples; the cost's "
            f"{CUTOFF:g} Hz filter needs at least {FILTER_SAMPLES}",
        )


def low_pass(x: np.ndarray, dt: float, cutoff: float = CUTOFF, order: int = ORDER) -> np.ndarray:
    """``x`` sampled every ``dt`` seconds, low-passed at ``cutoff`` Hz: a Butterworth filter of
    ``order``, run forward and backward (no phase lag), along the last axis: scipy's
    ``sosfiltfilt``, bit for bit (:mod:`drillmc.signal_kernels`: many rows compiled)."""
    return sosfiltfilt(_butterworth(order, float(cutoff), float(dt)), x)


@functools.lru_cache(maxsize=32)
def _butterworth(order: int, cutoff: float, dt: float) -> np.ndarray:
    """The second-order sections of :func:`low_pass`'s filter, designed once (a calibration
    filters every candidate's signals with the same few), read-only."""
    from scipy.signal import butter  # noqa: PLC0415

    sos = butter(order, cutoff, fs=1.0 / dt, output="sos")
    sos.flags.writeable = False
    return sos


@dataclass(frozen=True)
class Statistics:
    """What a calibration compares of a bit-speed signal (one rule for data and model)."""

    stuck_fraction: float
    """Fraction of the time the low-passed bit speed is below :data:`STUCK_BELOW`."""
    stick_slip_period: float
    """Mean time between the starts of consecutive stuck spells [s]; NaN with fewer than two."""
    peak_speed: float
    """Largest low-passed bit speed [rad/s]."""
    n_stick: int
    """Stuck spells that start inside the signal."""


def statistics(bit_speed: np.ndarray, dt: float, *, filtered: bool = False) -> Statistics:
    """The :class:`Statistics` of a bit-speed signal sampled every ``dt`` seconds
    (``filtered``: it is low-passed already)."""
    w = np.asarray(bit_speed, float) if filtered else low_pass(bit_speed, dt)
    stuck = w < STUCK_BELOW
    starts = np.flatnonzero(stuck[1:] & ~stuck[:-1]) + 1
    period = float(np.diff(starts).mean() * dt) if len(starts) >= 2 else math.nan
    return Statistics(float(stuck.mean()), period, float(w.max()), len(starts))

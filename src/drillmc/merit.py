"""The figures of merit a drilling engineer reads off a rig's record, by one rule for the record
and for a model's output.

Each figure is computed from a window's bit speed and the torque above the bit, sampled every
``dt`` seconds, both low-passed at 10 Hz first (:func:`drillmc.measurement.low_pass`, the
calibration's filter). The bit is **stuck** where the low-passed bit speed is below
:data:`~drillmc.measurement.STUCK_BELOW` (0.3 rad/s): the rule by which
:func:`drillmc.measurement.statistics` counts stuck spells and by which a calibration window is
checked for a whole stick-slip cycle.

- ``stuck_fraction``: the fraction of the window's samples that are stuck;
- ``stick_slip_period`` [s]: the mean time between the starts of consecutive stuck spells
  (NaN with fewer than two starts);
- ``peak_speed`` [rad/s]: the largest low-passed bit speed;
- ``torque_swing`` [N m]: the low-passed torque's range, largest minus smallest;
- ``cycle_width`` [N m]: the hysteresis cycle's width, the mean over the bit speeds
  :data:`WIDTH_SPEEDS` (5-15 rad/s, in :data:`WIDTH_BINS` bins; the binning of
  :func:`hysteresis`) of the accelerating branch's mean torque minus the
  decelerating branch's (positive: the accelerating branch lies above); NaN where no bin holds
  both branches;
- ``stuck_torque_change`` [N m]: the mean over the stuck spells wholly inside the window (a
  spell cut by the window's start or end is left out) of the low-passed torque at the spell's
  last stuck sample minus at its first (negative: the torque falls while the bit is stuck, as
  on the rig; a one-inertia string's can only rise); NaN with no whole spell.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .measurement import STUCK_BELOW, low_pass, statistics
from .signal_kernels import cell_sums

#: The bit speeds over which the cycle's width is averaged [rad/s], and the bins there.
WIDTH_SPEEDS = (5.0, 15.0)
WIDTH_BINS = 10
#: Each figure's units and a short description (the order of tables).
FIGURES = {
    "stuck_fraction": (
        "1",
        f"fraction of the time stuck (10 Hz low-passed bit speed below {STUCK_BELOW} rad/s)",
    ),
    "stick_slip_period": ("s", "mean time between the starts of consecutive stuck spells"),
    "peak_speed": ("rad/s", "largest low-passed bit speed"),
    "torque_swing": ("N m", "low-passed torque above the bit, largest minus smallest"),
    "cycle_width": (
        "N m",
        "mean over 5-15 rad/s of the accelerating minus the decelerating branch's torque",
    ),
    "stuck_torque_change": (
        "N m",
        "mean over whole stuck spells of the torque at the spell's end minus at its start",
    ),
}


@dataclass(frozen=True)
class Merit:
    """The figures of merit of one window's signals (see the module)."""

    stuck_fraction: float
    stick_slip_period: float
    peak_speed: float
    torque_swing: float
    cycle_width: float
    stuck_torque_change: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def figures(
    bit_speed: np.ndarray, torque: np.ndarray, dt: float, *, filtered: bool = False
) -> Merit:
    """The :class:`Merit` of a window's bit speed [rad/s] and torque above the bit [N m],
    sampled every ``dt`` seconds (``filtered``: both are low-passed already)."""
    w = np.asarray(bit_speed, float)
    T = np.asarray(torque, float)
    if not filtered:
        w, T = low_pass(w, dt), low_pass(T, dt)
    basic = statistics(w, dt, filtered=True)
    return Merit(
        stuck_fraction=basic.stuck_fraction,
        stick_slip_period=basic.stick_slip_period,
        peak_speed=basic.peak_speed,
        torque_swing=float(np.ptp(T)),
        cycle_width=cycle_width(w, T, dt),
        stuck_torque_change=stuck_torque_change(w, T),
    )


def hysteresis(speed: np.ndarray, torque: np.ndarray, edges: np.ndarray, dt: float) -> np.ndarray:
    """The hysteresis cycles of rows of low-passed signals: mean torque per (branch, bin),
    ``(n, 2 * (len(edges) - 1))``, branch 0 decelerating, 1 accelerating; NaN where a row has
    no sample in a bin (speeds outside ``edges`` are left out)."""
    sums, counts = cell_sums(speed, torque, edges, dt)
    with np.errstate(invalid="ignore", divide="ignore"):
        return sums / counts


def cycle_width(speed: np.ndarray, torque: np.ndarray, dt: float) -> float:
    """The hysteresis cycle's width of low-passed signals [N m] (see the module)."""

    edges = np.linspace(*WIDTH_SPEEDS, WIDTH_BINS + 1)
    cycle = hysteresis(np.asarray(speed, float)[None], np.asarray(torque, float)[None], edges, dt)[
        0
    ]
    falling, rising = cycle[:WIDTH_BINS], cycle[WIDTH_BINS:]
    both = np.isfinite(falling) & np.isfinite(rising)
    return float(np.mean(rising[both] - falling[both])) if both.any() else math.nan


def stuck_spells(speed: np.ndarray) -> list[tuple[int, int]]:
    """The stuck spells of a low-passed bit speed wholly inside it: ``(first, last)`` stuck
    sample of each (a spell at the signal's start or end is left out)."""
    stuck = np.asarray(speed, float) < STUCK_BELOW
    starts = np.flatnonzero(stuck[1:] & ~stuck[:-1]) + 1
    ends = np.flatnonzero(stuck[:-1] & ~stuck[1:])
    return [(int(s), int(ends[ends >= s][0])) for s in starts if (ends >= s).any()]


def stuck_torque_change(speed: np.ndarray, torque: np.ndarray) -> float:
    """The mean torque change over the whole stuck spells of low-passed signals [N m]."""
    spells = stuck_spells(speed)
    if not spells:
        return math.nan
    T = np.asarray(torque, float)
    return float(np.mean([T[last] - T[first] for first, last in spells]))

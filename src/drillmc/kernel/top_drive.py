"""The top drive: the constant speed ``Omega`` or a measured table ``Omega(t)`` (docs/spec.md
section 1, "a measured drive").

A table is piecewise linear between its knots (time [s], top speed [rad/s]), the same for every
sample. Its knots end steps as the rock profile's breakpoints do, so on every interval the drive
is linear, ``Omega(t + tau) = Omega + dOmega * tau``, and carried in the interval's
:class:`drillmc.kernel.profile.Profile`. In stick the twist then grows by the drive's exact
integral, :func:`turned`; with a constant drive (``dOmega = 0``) every expression reduces to the
constant drive's bit for bit.

A constant drive passes ``drive = None``: numba then compiles every function here with its
table branch pruned (``if drive is None`` on an argument typed ``none`` is decided at compile
time), so a run at constant speed runs the code it ran before the drive existed, and compiles
no more of it; a measured drive compiles its own specialisation.

A table may carry a third row, the weight on bit [N] at the same knots (``[drive] wob``): on
each interval the field law's WOB is then linear too (:func:`wob_piece`), and replaces the
rock profile's.

A piece is named by the index ``i`` of its first knot. The driver finds it once a step
(:func:`knot_index`, a short forward scan from the last step's), and a lane that reaches the
piece's end moves on to ``i + 1``: intervals end at knots, so no lane searches the table.
"""

from __future__ import annotations

import math

from numba import types
from numba.extending import overload

from ._jit import CALLEE_OPTIONS, kernel_function


def slope_field(drive, dOmega):
    """What a :class:`drillmc.kernel.profile.Profile` holds as its drive's slope: ``dOmega``
    for a measured drive, ``None`` for a constant one (``drive`` None), decided when numba
    types the call, so that a constant drive's stages compile without the slope."""
    return None if drive is None else dOmega


@overload(slope_field, jit_options=CALLEE_OPTIONS)
def _slope_field(drive, dOmega):
    if isinstance(drive, types.NoneType):
        return lambda drive, dOmega: None
    return lambda drive, dOmega: dOmega


@kernel_function
def knot_index(drive, t: float, i: int) -> int:
    """The piece of the table ``drive`` (rows: knot times [s], speeds [rad/s]) that holds ``t``:
    the last knot at or before ``t`` (the first and the last piece extend beyond the table; a
    run's table covers it), scanned from the hint ``i``. ``0`` for a constant drive (``None``)."""
    if drive is None:
        return 0
    times = drive[0]
    last = times.shape[0] - 2
    i = min(max(i, 0), last)
    while i < last and times[i + 1] <= t:
        i += 1
    while i > 0 and times[i] > t:
        i -= 1
    return i


@kernel_function
def drive_piece(drive, Omega: float, i: int, t: float) -> tuple[float, float, float]:
    """The drive on piece ``i`` from ``t``: ``(Omega, dOmega, t_knot)``, the speed at ``t``
    [rad/s], its slope [rad/s^2] and the piece's end, the next knot [s]; for a constant drive
    (``None``) the constant ``Omega``, which never ends: ``(Omega, 0, inf)``."""
    if drive is None:
        return Omega, 0.0, math.inf
    times = drive[0]
    speeds = drive[1]
    slope = (speeds[i + 1] - speeds[i]) / (times[i + 1] - times[i])
    return speeds[i] + slope * (t - times[i]), slope, times[i + 1]


@kernel_function
def lane_speed(drive, table_speed: float, Omega: float) -> float:
    """A lane's top speed [rad/s]: the table's, the same for every lane (``table_speed``, from
    :func:`drive_piece`), or the lane's constant ``Omega`` (``drive`` None)."""
    if drive is None:
        return Omega
    return table_speed


@kernel_function
def next_piece(drive, i: int, t: float) -> int:
    """Piece ``i``, or the next one once ``t`` has reached its end (a lane's interval ends at
    the knot, never beyond it)."""
    if drive is None:
        return i
    if i < drive.shape[1] - 2 and t >= drive[0, i + 1]:
        return i + 1
    return i


@kernel_function
def stick_twist(drive, phi, phi_stick, t_stick, t, t_new, prof):
    """The twist at ``t_new`` of a lane stuck since ``t_stick`` (twist ``phi_stick``) and at
    ``t`` (twist ``phi``), ``prof`` the interval's from ``t`` [rad]: the constant drive's
    ``phi_stick + Omega*(t_new - t_stick)``, or ``phi`` plus the measured drive's turn."""
    if drive is None:
        return phi_stick + prof.Omega * (t_new - t_stick)
    return phi + turned(prof.Omega, prof.dOmega, t_new - t)


@kernel_function
def drive_at(Omega: float, dOmega: float | None, tau: float) -> float:
    """The top speed ``tau`` seconds into a piece that starts at ``Omega`` with slope
    ``dOmega`` [rad/s] (``None``: a constant drive's piece, ``Omega`` itself)."""
    if dOmega is None:
        return Omega
    return Omega + dOmega * tau


@kernel_function
def drive_rate(dOmega: float | None) -> float:
    """The top speed's slope on a piece [rad/s^2]: ``dOmega``, 0 on a constant drive's
    (``None``)."""
    if dOmega is None:
        return 0.0
    return dOmega


@kernel_function
def turned(Omega: float, dOmega: float | None, tau: float) -> float:
    """How far the top drive turns in the first ``tau`` seconds of such a piece [rad]: the
    exact integral of :func:`drive_at`."""
    if dOmega is None:
        return Omega * tau
    return Omega * tau + 0.5 * dOmega * (tau * tau)


@kernel_function
def wob_piece(drive, i: int, t: float, value: float, slope: float) -> tuple[float, float]:
    """The measured weight on bit on piece ``i`` from ``t``, ``(WOB at t [N], its slope
    [N/s])``, where the table has its third row; else ``(value, slope)``, the rock profile's
    (a constant drive, ``None``, or a table of two rows)."""
    if drive is None:
        return value, slope
    if drive.shape[0] < 3:
        return value, slope
    times = drive[0]
    wob = drive[2]
    rate = (wob[i + 1] - wob[i]) / (times[i + 1] - times[i])
    return wob[i] + rate * (t - times[i]), rate

"""The rock transition: how ``T_cb(t)`` and ``T_sb(t)`` pass from layer 1 to layer 2.

docs/spec.md section 3. ``linear``: constant before ``t1``, a straight ramp to ``t2``, constant
after. ``step``: one jump at ``t_s`` (``(t1 + t2)/2``, ``t1`` or ``t2``). The profile is
right-continuous: at the jump instant itself it has the lower layer's value.

The integrator never steps across a kink or a jump: :func:`breakpoints` gives the instants that
end a step, and :func:`piece` gives the profile on a breakpoint-free interval as a value and a
slope, chosen from the interval's midpoint so that a jump is always seen from the correct side;
the kernel passes both torques' pieces on as a :class:`Profile`.
"""

from __future__ import annotations

from typing import NamedTuple

from ._jit import kernel_function


class Profile(NamedTuple):
    """Both friction torques and the top drive on one interval free of breakpoints and drive
    knots, linear in the time ``tau`` since its start: ``T_cb + dT_cb * tau``,
    ``T_sb + dT_sb * tau`` and ``Omega + dOmega * tau`` (a numba named tuple)."""

    T_cb: float
    """Coulomb friction torque at the interval's start [N m]."""
    dT_cb: float
    """Its slope [N m/s]."""
    T_sb: float
    """Static friction torque at the interval's start [N m]."""
    dT_sb: float
    """Its slope [N m/s]."""
    Omega: float
    """Top-drive speed at the interval's start [rad/s] (:mod:`drillmc.kernel.top_drive`)."""
    dOmega: float | None
    """Its slope [rad/s^2]; ``None`` for a constant drive (numba then compiles the stages
    without it: :mod:`drillmc.kernel.top_drive`)."""


#: Codes of ``transition.shape``, as the kernel takes them.
LINEAR = 0
STEP = 1
SHAPE_CODES = {"linear": LINEAR, "step": STEP}

#: Codes of ``transition.step_at``.
AT_MIDPOINT = 0
AT_T1 = 1
AT_T2 = 2
STEP_AT_CODES = {"midpoint": AT_MIDPOINT, "t1": AT_T1, "t2": AT_T2}


@kernel_function
def jump_time(step_at: int, t1: float, t2: float) -> float:
    """Instant ``t_s`` of a step transition [s]."""
    if step_at == AT_T1:
        return t1
    if step_at == AT_T2:
        return t2
    return 0.5 * (t1 + t2)


@kernel_function
def breakpoints(shape: int, t1: float, t2: float, t_s: float) -> tuple[float, float]:
    """The profile's kinks (``linear``) or its jump, twice (``step``) [s]."""
    if shape == LINEAR:
        return t1, t2
    return t_s, t_s


@kernel_function
def ramp_slope(v1: float, v2: float, t1: float, t2: float) -> float:
    """Slope of the linear ramp from ``v1`` at ``t1`` to ``v2`` at ``t2`` [units/s]."""
    return (v2 - v1) / (t2 - t1)


@kernel_function
def piece(
    ta: float,
    tb: float,
    v1: float,
    v2: float,
    slope: float,
    shape: int,
    t1: float,
    t2: float,
    t_s: float,
) -> tuple[float, float]:
    """The profile on ``[ta, tb]``, an interval with no breakpoint inside.

    ``slope`` is :func:`ramp_slope` (unused for a step).

    Returns
    -------
    (value at ta, slope)
        In the torque's units and units per second.
    """
    tm = 0.5 * (ta + tb)
    if shape == LINEAR:
        if tm <= t1:
            return v1, 0.0
        if tm >= t2:
            return v2, 0.0
        return v1 + slope * (ta - t1), slope
    if tm < t_s:
        return v1, 0.0
    return v2, 0.0


@kernel_function
def value_at(
    t: float, v1: float, v2: float, slope: float, shape: int, t1: float, t2: float, t_s: float
) -> float:
    """The right-continuous profile at one instant ``t`` [s]."""
    if shape == LINEAR:
        if t <= t1:
            return v1
        if t >= t2:
            return v2
        return v1 + slope * (t - t1)
    if t < t_s:
        return v1
    return v2

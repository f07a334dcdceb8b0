"""``pi``: a top drive of inertia ``J_0`` and local damping ``c_r`` whose motor torque is a PI
speed controller (docs/spec.md section 7):

    J_0 dw_0/dt = T_m - c_r w_0 - S_1
    T_m = clip(k_p (Omega - w_0) + k_i I, -T_max, T_max),   dI/dt = Omega - w_0

``Omega`` is the set speed (``[top] speed``, or a measured record). Its state is ``w_0`` and
``I`` [rad], from rest and zero. A stiff controller reflects the string's torsional waves back
down and sustains stick-slip; a soft one absorbs them.

With a finite torque limit ``L = T_max`` the controller has three modes
(:data:`drillmc.tops.clip.MODES`), a discrete state of the sample whose switches the chain
kernel locates inside the step, as in the event-driven reference (``kernels/chain.py``); the
demand is ``u = k_p (Omega - w_0) + k_i I``:

- free (mode ``0``): ``T_m = u``, ``dI/dt = Omega - w_0``, while ``|u| < L``;
- clipped at ``sigma L`` (mode ``sigma``, ``sigma = +-1``): ``T_m = sigma L`` and the integral
  held, ``dI/dt = 0`` (anti-windup), while ``sigma u > L``;
- held at ``sigma L`` (mode ``2 sigma``): where neither is consistent at the limit (clipped,
  ``sigma u`` would fall back inside; free, it would cross outwards), ``T_m = sigma L`` and the
  integral moves just so that ``u`` stays ``sigma L``: ``k_i dI/dt = -k_p d(Omega - w_0)/dt``
  (the Filippov solution, the limit of any smoothed clip).

At the limit ``sigma u = L`` the rate of ``sigma u`` is ``a = sigma k_p (dOmega/dt - dw_0/dt)``
clipped and ``b = a + sigma k_i (Omega - w_0)`` free (``dw_0/dt`` under ``T_m = sigma L``); the
mode there is held if ``a <= 0 <= b``, else clipped (arriving free) or free (arriving clipped);
a held mode ends where ``a`` rises through 0 (clipped) or ``b`` falls through 0 (free).
Without a limit (``T_max`` infinite in every sample) none of this is compiled.
"""

from __future__ import annotations

import math

import numpy as np

from ..spec import ParameterSpec, columns, non_negative
from .base import Linear, Modes, Top, first_state, set_speed
from .clip import (
    CLIPPED,
    FREE,
    HELD,
    HELPERS,
    decided,
    entered,
    left_held,
    side,
    switch_side,
)
from .torque import DAMPING, INERTIA

PROPORTIONAL = non_negative("k_p", "N m s/rad", "proportional gain", 20000.0)
INTEGRAL = non_negative("k_i", "N m/rad", "integral gain", 5000.0)
SET_SPEED = ParameterSpec("Omega", "rad/s", "set speed of the controller", 5.0, key="speed")
PARAMETERS = (
    INERTIA,
    DAMPING,
    SET_SPEED,
    PROPORTIONAL,
    INTEGRAL,
    ParameterSpec(
        "T_max", "N m", "motor torque limit (inf: none)", math.inf, 0.0, strict=True, key="limit"
    ),
)
PIColumns = columns("PIColumns", PARAMETERS, __name__)
#: :data:`PIColumns`' fields under another class, for a run where some sample's torque limit is
#: finite: the kernel compiles the controller's modes for it.
LimitedPIColumns = columns("LimitedPIColumns", PARAMETERS, __name__)


def rates(top: PIColumns, p, x, ref: float, S_1: float) -> tuple[float, float]:
    # The plain top, compiled where every limit is infinite (the clip is then the identity); a
    # finite limit compiles the modes (mode_rates) instead.
    w_0 = x[0]
    demand = _demand(top, p, x, ref)  # before the limit [N m]
    limit = p[top.T_max]
    T_m = min(max(demand, -limit), limit)
    return (T_m - p[top.c_r] * w_0 - S_1) / p[top.J_0], (0.0 if abs(demand) > limit else ref - w_0)


def motor_torque(top: PIColumns, p, x, ref: float, S_1: float) -> float:
    limit = p[top.T_max]
    return min(max(_demand(top, p, x, ref), -limit), limit)


def engaged(top: PIColumns, P) -> bool:
    return bool(np.isfinite(P[:, top.T_max]).any())


def _demand(top, p, x, ref: float) -> float:
    """The controller's demand ``u = k_p (Omega - w_0) + k_i I`` [N m], before the limit."""
    return p[top.k_p] * (ref - x[0]) + p[top.k_i] * x[1]


def _at_limit(
    top, p, w_0: float, ref: float, dref: float, S_1: float, sigma: float
) -> tuple[float, float]:
    """The rates ``(a, b)`` of ``sigma u`` at the limit, clipped and free [N m/s]."""
    dw_0 = (sigma * p[top.T_max] - p[top.c_r] * w_0 - S_1) / p[top.J_0]
    a = sigma * p[top.k_p] * (dref - dw_0)
    return a, a + sigma * p[top.k_i] * (ref - w_0)


def mode_start(top, p, x, ref: float, dref: float, S_1: float) -> float:
    u = _demand(top, p, x, ref)
    limit = p[top.T_max]
    if abs(u) > limit:
        return side(u) * CLIPPED
    if abs(u) == limit:
        return _decide(top, p, x[0], ref, dref, S_1, FREE, side(u))
    return FREE


def mode_rates(top, p, x, ref: float, dref: float, S_1: float, mode: float) -> tuple[float, float]:
    w_0 = x[0]
    if mode == FREE:  # the plain controller's arithmetic, bit for bit
        T_m = _demand(top, p, x, ref)
        return (T_m - p[top.c_r] * w_0 - S_1) / p[top.J_0], ref - w_0
    dw_0 = (side(mode) * p[top.T_max] - p[top.c_r] * w_0 - S_1) / p[top.J_0]
    if abs(mode) == CLIPPED or p[top.k_i] == 0.0:
        # clipped: the integral held; held without an integral gain: nothing to move (held
        # only where a = b = 0)
        return dw_0, 0.0
    return dw_0, -p[top.k_p] * (dref - dw_0) / p[top.k_i]  # held: u stays at the limit


def mode_motor_torque(top, p, x, ref: float, S_1: float, mode: float) -> float:
    if mode == FREE:
        return _demand(top, p, x, ref)
    return side(mode) * p[top.T_max]


def mode_residual(
    top, p, x, ref: float, dref: float, S_1: float, mode: float, which: int
) -> float:
    if mode == FREE:  # the demand reaches +L (which 0) or -L (which 1)
        u = _demand(top, p, x, ref)
        return (u if which == 0 else -u) - p[top.T_max]
    sigma = side(mode)
    if abs(mode) == CLIPPED:  # the demand falls back inside the limit
        if which == 0:
            return p[top.T_max] - sigma * _demand(top, p, x, ref)
        return -1.0
    a, b = _at_limit(top, p, x[0], ref, dref, S_1, sigma)
    return a if which == 0 else -b  # held: the clipped motion stays out, the free stays in


def mode_switch(top, p, x, ref: float, dref: float, S_1: float, mode: float, which: int) -> float:
    if abs(mode) == HELD:
        return left_held(mode, which)
    sigma = switch_side(mode, which)
    a, b = _at_limit(top, p, x[0], ref, dref, S_1, sigma)
    return entered(a, b, mode, sigma)


def mode_settle(top, p, x, ref: float, dref: float, S_1: float, mode: float) -> float:
    if abs(mode) != HELD:
        return mode
    return _decide(top, p, x[0], ref, dref, S_1, mode, side(mode))


def _decide(
    top, p, w_0: float, ref: float, dref: float, S_1: float, mode: float, sigma: float
) -> float:
    """The mode at the limit ``sigma u = L`` (:func:`drillmc.tops.clip.decided`)."""
    a, b = _at_limit(top, p, w_0, ref, dref, S_1, sigma)
    return decided(a, b, mode, sigma)


TOP = Top(
    kind="pi",
    title="top drive with inertia and local damping under a PI speed controller",
    equation="J_0 dw_0/dt = T_m - c_r w_0 - S_1, "
    "T_m = k_p (Omega - w_0) + k_i int (Omega - w_0) dt",
    parameters=PARAMETERS,
    states=("top_speed", "integral"),
    inertia=True,
    referenced=True,
    columns=PIColumns,
    speed=first_state,
    rates=rates,
    motor_torque=motor_torque,
    reference=set_speed,
    helpers=(_demand,),
    modes=Modes(
        columns=LimitedPIColumns,
        engaged=engaged,
        start=mode_start,
        rates=mode_rates,
        motor_torque=mode_motor_torque,
        residual=mode_residual,
        switch=mode_switch,
        settle=mode_settle,
        helpers=(_at_limit, _decide, *HELPERS),
    ),
    linear=Linear(INERTIA.name, DAMPING.name, gain=PROPORTIONAL.name, integral=INTEGRAL.name),
)

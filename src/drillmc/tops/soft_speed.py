"""``soft_speed``: a top drive under a PI speed controller with inertia compensation, as in
NORCE's Simulator4nDOF (``TopdriveController.cs``; Kyllingstad and Nessjoen, SPE 119660;
docs/spec.md section 10):

    J_0 dw_0/dt = T_m - c_r w_0 - S_1
    T_m = k_p e + k_i I + J_c dw_0/dt,   e = Omega - w_0,   dI/dt = e

``Omega`` is the set speed (``[top] speed``, or a measured record). The compensation ``J_c <
J_0`` [kg m2] (default 0: the stiff ``pi``) cancels part of the top's inertia, so that the top
moves as an inertia ``J_0 - J_c``:

    (J_0 - J_c) dw_0/dt = k_p e + k_i I - c_r w_0 - S_1

Tuned to the string (``[top] tune = "impedance"``), ``k_p`` matches the pipe's characteristic
impedance and ``k_i`` puts the top's resonance on the string's lowest mode, so that the top
absorbs the torsional waves the bit sends up instead of reflecting them. Its state is ``w_0``
and ``I`` [rad], from rest and zero.

A torque limit ``L = T_max`` (``[top] limit``, default ``inf``: none) clips the whole command,
as Simulator4nDOF does. With ``u = k_p e + k_i I`` the demand before the limit is ``v = u + J_c
dw_0/dt`` of the free motion,

    v = (J_0 u - J_c (c_r w_0 + S_1)) / (J_0 - J_c)

(the loop ``T_m = clip(u + J_c (T_m - c_r w_0 - S_1) / J_0)`` has this one solution while ``|v|
< L``, and ``T_m = sigma L`` while ``sigma v > L``, as ``J_c < J_0``). Free, clipped at ``sigma
L`` (``J_0 dw_0/dt = sigma L - c_r w_0 - S_1``, the integral held) and held at ``sigma L`` (the
integral moves so that ``v`` stays at the limit) are ``pi``'s modes (:mod:`drillmc.tops.pi`) on
``v``. As ``v`` holds ``S_1``, the rate of ``sigma v`` along the clipped motion at the limit,

    a = sigma (J_0 k_p (dOmega/dt - dw_0/dt) - J_c (c_r dw_0/dt + dS_1/dt)) / (J_0 - J_c),

holds the string's ``dS_1/dt = dS + c_1 dw_0/dt`` (``dS = k_1 (w_0 - w_1) - c_1 dw_1/dt``, which
the kernel gives: :attr:`drillmc.tops.base.Modes.string_rate`); the free motion's is ``b = a +
sigma J_0 k_i e / (J_0 - J_c)`` (the two agree at the limit but for the integral). Held, ``k_i
J_0 dI/dt = -sigma (J_0 - J_c) a`` (``a = 0``). The mode at the limit is held if ``a <= 0 <=
b``, else clipped (arriving free) or free (arriving clipped); a held mode ends where ``a`` rises
through 0 or ``b`` falls through 0, a clipped one where ``sigma v`` falls to ``L`` (less
``z_torque``'s release margin). Without a limit (``T_max`` infinite in every sample) none of
this is compiled.
"""

from __future__ import annotations

from ..spec import ParameterSpec, columns
from .base import Linear, Modes, Top, first_state, set_speed
from .clip import CLIPPED, FREE, HELD, HELPERS, decided, entered, left_held, side, switch_side
from .pi import INTEGRAL, PROPORTIONAL, SET_SPEED, engaged
from .torque import DAMPING, INERTIA
from .z_torque import LIMIT, RELEASE

COMPENSATION = ParameterSpec(
    "J_c", "kg m2", "inertia compensation of the controller (below J)", 0.0, 0.0
)
PARAMETERS = (INERTIA, DAMPING, SET_SPEED, PROPORTIONAL, INTEGRAL, COMPENSATION, LIMIT)
SoftSpeedColumns = columns("SoftSpeedColumns", PARAMETERS, __name__)
#: :data:`SoftSpeedColumns`' fields under another class, for a run where some sample's torque
#: limit is finite: the kernel compiles the controller's modes for it.
LimitedSoftSpeedColumns = columns("LimitedSoftSpeedColumns", PARAMETERS, __name__)


def rates(top: SoftSpeedColumns, p, x, ref: float, S_1: float) -> tuple[float, float]:
    w_0 = x[0]
    u = p[top.k_p] * (ref - w_0) + p[top.k_i] * x[1]  # the PI's part of T_m [N m]
    return (u - p[top.c_r] * w_0 - S_1) / (p[top.J_0] - p[top.J_c]), ref - w_0


def motor_torque(top: SoftSpeedColumns, p, x, ref: float, S_1: float) -> float:
    w_0 = x[0]
    u = p[top.k_p] * (ref - w_0) + p[top.k_i] * x[1]
    dw_0 = (u - p[top.c_r] * w_0 - S_1) / (p[top.J_0] - p[top.J_c])
    return u + p[top.J_c] * dw_0


def _demand(top, p, x, ref: float, S_1: float) -> float:
    """The command before the limit, ``v = (J_0 u - J_c (c_r w_0 + S_1)) / (J_0 - J_c)`` [N m]."""
    w_0 = x[0]
    u = p[top.k_p] * (ref - w_0) + p[top.k_i] * x[1]
    J_0, J_c = p[top.J_0], p[top.J_c]
    return (J_0 * u - J_c * (p[top.c_r] * w_0 + S_1)) / (J_0 - J_c)


def _at_limit(top, p, x, ref: float, dref: float, S, sigma: float) -> tuple[float, float, float]:
    """At the limit ``sigma v = L``: the top's acceleration there [rad/s^2] and the rates ``(a,
    b)`` of ``sigma v``, clipped and free [N m/s]; ``S = (S_1, dS, c_1)``."""
    S_1, dS, c_1 = S
    w_0 = x[0]
    J_0, J_c = p[top.J_0], p[top.J_c]
    dw_0 = (sigma * p[top.T_max] - p[top.c_r] * w_0 - S_1) / J_0
    a = (
        sigma
        * (J_0 * p[top.k_p] * (dref - dw_0) - J_c * ((p[top.c_r] + c_1) * dw_0 + dS))
        / (J_0 - J_c)
    )
    return dw_0, a, a + sigma * J_0 * p[top.k_i] * (ref - w_0) / (J_0 - J_c)


def mode_start(top, p, x, ref: float, dref: float, S) -> float:
    v = _demand(top, p, x, ref, S[0])
    limit = p[top.T_max]
    if abs(v) > limit:
        return side(v) * CLIPPED
    if abs(v) == limit:
        return _decide(top, p, x, ref, dref, S, FREE, side(v))
    return FREE


def mode_rates(top, p, x, ref: float, dref: float, S, mode: float) -> tuple[float, float]:
    if mode == FREE:  # the plain controller's arithmetic, bit for bit
        return rates(top, p, x, ref, S[0])
    sigma = side(mode)
    dw_0, a, _ = _at_limit(top, p, x, ref, dref, S, sigma)
    if abs(mode) == CLIPPED or p[top.k_i] == 0.0:
        return dw_0, 0.0  # clipped: the integral held (held without k_i: nothing to move)
    # held: the integral moves so that v stays at the limit, da = 0
    return dw_0, -sigma * (p[top.J_0] - p[top.J_c]) * a / (p[top.J_0] * p[top.k_i])


def mode_motor_torque(top, p, x, ref: float, S_1: float, mode: float) -> float:
    if mode == FREE:
        return motor_torque(top, p, x, ref, S_1)
    return side(mode) * p[top.T_max]


def mode_residual(top, p, x, ref: float, dref: float, S, mode: float, which: int) -> float:
    if mode == FREE:  # the command reaches +L (which 0) or -L (which 1)
        v = _demand(top, p, x, ref, S[0])
        return (v if which == 0 else -v) - p[top.T_max]
    sigma = side(mode)
    if abs(mode) == CLIPPED:  # the command falls back inside the limit (less the margin)
        if which == 0:
            return p[top.T_max] * (1.0 - RELEASE) - sigma * _demand(top, p, x, ref, S[0])
        return -1.0
    _, a, b = _at_limit(top, p, x, ref, dref, S, sigma)
    return a if which == 0 else -b  # held: the clipped motion stays out, the free stays in


def mode_switch(top, p, x, ref: float, dref: float, S, mode: float, which: int) -> float:
    if abs(mode) == HELD:
        return left_held(mode, which)
    sigma = switch_side(mode, which)
    _, a, b = _at_limit(top, p, x, ref, dref, S, sigma)
    return entered(a, b, mode, sigma)


def mode_settle(top, p, x, ref: float, dref: float, S, mode: float) -> float:
    if abs(mode) != HELD:
        return mode
    return _decide(top, p, x, ref, dref, S, mode, side(mode))


def _decide(top, p, x, ref: float, dref: float, S, mode: float, sigma: float) -> float:
    """The mode at the limit ``sigma v = L`` (:func:`drillmc.tops.clip.decided`)."""
    _, a, b = _at_limit(top, p, x, ref, dref, S, sigma)
    return decided(a, b, mode, sigma)


TOP = Top(
    kind="soft_speed",
    title="top drive under a PI speed controller with inertia compensation (soft speed)",
    equation="J_0 dw_0/dt = T_m - c_r w_0 - S_1, "
    "T_m = k_p (Omega - w_0) + k_i int (Omega - w_0) dt + J_c dw_0/dt",
    parameters=PARAMETERS,
    states=("top_speed", "integral"),
    inertia=True,
    referenced=True,
    columns=SoftSpeedColumns,
    speed=first_state,
    rates=rates,
    motor_torque=motor_torque,
    reference=set_speed,
    linear=Linear(
        INERTIA.name,
        DAMPING.name,
        gain=PROPORTIONAL.name,
        integral=INTEGRAL.name,
        compensation=COMPENSATION.name,
    ),
    below=((COMPENSATION.name, INERTIA.name),),
    modes=Modes(
        columns=LimitedSoftSpeedColumns,
        engaged=engaged,  # pi's: some sample's T_max is finite
        start=mode_start,
        rates=mode_rates,
        motor_torque=mode_motor_torque,
        residual=mode_residual,
        switch=mode_switch,
        settle=mode_settle,
        helpers=(_demand, _at_limit, _decide, *HELPERS),
        string_rate=True,
    ),
)

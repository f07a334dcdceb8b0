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

No torque limit yet (``pi`` and ``z_torque`` have one). Simulator4nDOF clips the whole command,
and so would the limit here: with ``u = k_p e + k_i I`` the demand before the limit is ``v = u
+ J_c dw_0/dt`` of the free motion,

    v = (J_0 u - J_c (c_r w_0 + S_1)) / (J_0 - J_c)

(the loop ``T_m = clip(u + J_c (T_m - c_r w_0 - S_1) / J_0)`` has this one solution while ``|v|
< L``, and ``T_m = sigma L`` while ``sigma v > L``, as ``J_c < J_0``); free, clipped at ``sigma
L`` (``J_0 dw_0/dt = sigma L - c_r w_0 - S_1``, the integral held) and held at ``sigma L`` are
``pi``'s modes on ``v``. But ``v`` holds ``S_1``, so the rate of ``sigma v`` along the clipped
motion at the limit,

    a = sigma (J_0 k_p (dOmega/dt - dw_0/dt) - J_c (c_r dw_0/dt + dS_1/dt)) / (J_0 - J_c),

holds ``dS_1/dt = c_1 (dw_0/dt - dw_1/dt) + k_1 (w_0 - w_1)``, the string's (the free motion's is
``b = a + sigma J_0 k_i e / (J_0 - J_c)``: the two agree at the limit but for the integral). The
held mode's integral, ``k_i J_0 dI/dt = -sigma (J_0 - J_c) a``, and the choice of mode at the
limit (held if ``a <= 0 <= b``) need it, and a top's functions are given ``S_1`` alone
(:class:`drillmc.tops.base.Modes`). The event-driven reference (``kernels/chain.py``) integrates
this limit from its own right-hand side.
"""

from __future__ import annotations

from ..spec import ParameterSpec, columns
from .base import Linear, Top, first_state, set_speed
from .pi import INTEGRAL, PROPORTIONAL, SET_SPEED
from .torque import DAMPING, INERTIA

COMPENSATION = ParameterSpec(
    "J_c", "kg m2", "inertia compensation of the controller (below J)", 0.0, 0.0
)
PARAMETERS = (INERTIA, DAMPING, SET_SPEED, PROPORTIONAL, INTEGRAL, COMPENSATION)
SoftSpeedColumns = columns("SoftSpeedColumns", PARAMETERS, __name__)


def rates(top: SoftSpeedColumns, p, x, ref: float, S_1: float) -> tuple[float, float]:
    w_0 = x[0]
    u = p[top.k_p] * (ref - w_0) + p[top.k_i] * x[1]  # the PI's part of T_m [N m]
    return (u - p[top.c_r] * w_0 - S_1) / (p[top.J_0] - p[top.J_c]), ref - w_0


def motor_torque(top: SoftSpeedColumns, p, x, ref: float, S_1: float) -> float:
    w_0 = x[0]
    u = p[top.k_p] * (ref - w_0) + p[top.k_i] * x[1]
    dw_0 = (u - p[top.c_r] * w_0 - S_1) / (p[top.J_0] - p[top.J_c])
    return u + p[top.J_c] * dw_0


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
)

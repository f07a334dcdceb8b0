"""``z_torque``: a top drive whose PI speed controller corrects its speed error by the measured
torque, as Z-Torque does (Dwars, SPE 173037; NORCE's Simulator4nDOF, ``TopdriveController.cs``;
docs/spec.md section 10):

    J_0 dw_0/dt = T_m - c_r w_0 - S_1,   T_m = k_p e + k_i I,   dI/dt = e
    e = Omega - LP(w_0) - g LP(HP(tau)) / zeta,   tau = LP(T_m) - J_0 dw_0/dt

``tau`` is the string's torque as the top drive estimates it (its motor torque less what
accelerates its inertia); a torsional wave arriving from below raises it, and the controller
gives way by ``g / zeta`` of it: a top that yields to the wave as the pipe's characteristic
impedance ``zeta`` [N m s/rad] (``[top] tune`` sets it from the string) would absorb it. Each
filter is a first-order state, ``lp`` (default 0.8 ms) the low-passes' time constant and
``hp`` (default 3.2 s) the high-pass's, Simulator4nDOF's 5 ms and 20 s periods; the high-pass
keeps the steady torque out of the speed error. The state, from rest and zero: ``w_0``, ``I``
[rad], ``LP(w_0)`` [rad/s], ``LP(T_m)`` [N m], the high-pass's own low-pass of ``tau`` and
``LP(HP(tau))`` [N m]. The low-pass is fast: the step check refuses a step it cannot follow and
names the largest allowed. No torque limit (``pi`` has one).
"""

from __future__ import annotations

from ..spec import ParameterSpec, columns, positive
from .base import Linear, Top, first_state, set_speed
from .pi import INTEGRAL, PROPORTIONAL, SET_SPEED
from .torque import DAMPING, INERTIA

GAIN = ParameterSpec("g", "1", "share of the torque fed back into the speed error", 0.25, 0.0)
IMPEDANCE = positive(
    "zeta", "N m s/rad", "characteristic impedance of the pipe below the top", 296.5
)
HIGH_PASS = positive("tau_hp", "s", "time constant of the torque's high-pass", 3.2, key="hp")
LOW_PASS = positive("tau_lp", "s", "time constant of the low-passes", 8e-4, key="lp")
PARAMETERS = (
    INERTIA,
    DAMPING,
    SET_SPEED,
    PROPORTIONAL,
    INTEGRAL,
    GAIN,
    IMPEDANCE,
    HIGH_PASS,
    LOW_PASS,
)
ZTorqueColumns = columns("ZTorqueColumns", PARAMETERS, __name__)
#: The state's rows: the top's speed, the integral, then the filters' outputs.
W_0, INTEGRAL_ROW, LP_SPEED, LP_TORQUE, HP_LOW, LP_HP = range(6)


def _motor(top, p, x, ref: float) -> float:
    """``T_m = k_p e + k_i I`` [N m], ``e`` the corrected speed error."""
    e = ref - x[LP_SPEED] - p[top.g] * x[LP_HP] / p[top.zeta]
    return p[top.k_p] * e + p[top.k_i] * x[INTEGRAL_ROW]


def rates(top: ZTorqueColumns, p, x, ref: float, S_1: float) -> tuple[float, ...]:
    T_m = _motor(top, p, x, ref)
    dw_0 = (T_m - p[top.c_r] * x[W_0] - S_1) / p[top.J_0]
    tau = x[LP_TORQUE] - p[top.J_0] * dw_0  # the string's torque, estimated at the top
    lp, hp = p[top.tau_lp], p[top.tau_hp]
    return (  # in the order of the state's rows
        dw_0,
        ref - x[LP_SPEED] - p[top.g] * x[LP_HP] / p[top.zeta],
        (x[W_0] - x[LP_SPEED]) / lp,
        (T_m - x[LP_TORQUE]) / lp,
        (tau - x[HP_LOW]) / hp,
        (tau - x[HP_LOW] - x[LP_HP]) / lp,  # HP(tau) = tau - its low-pass
    )


def motor_torque(top: ZTorqueColumns, p, x, ref: float, S_1: float) -> float:
    return _motor(top, p, x, ref)


TOP = Top(
    kind="z_torque",
    title="top drive under a PI speed controller corrected by the measured torque (Z-Torque)",
    equation="J_0 dw_0/dt = T_m - c_r w_0 - S_1, T_m = k_p e + k_i int e dt, "
    "e = Omega - LP(w_0) - g LP(HP(LP(T_m) - J_0 dw_0/dt)) / zeta",
    parameters=PARAMETERS,
    states=("top_speed", "integral", "lp_speed", "lp_torque", "hp_low", "lp_hp"),
    inertia=True,
    referenced=True,
    columns=ZTorqueColumns,
    speed=first_state,
    rates=rates,
    motor_torque=motor_torque,
    reference=set_speed,
    helpers=(_motor,),
    # what the step check and the modes take of it: the PI as on w_0 (its low-pass is fast),
    # and each filter's own rate
    linear=Linear(
        INERTIA.name,
        DAMPING.name,
        gain=PROPORTIONAL.name,
        integral=INTEGRAL.name,
        lags=(
            (LP_SPEED, LOW_PASS.name),
            (LP_TORQUE, LOW_PASS.name),
            (HP_LOW, HIGH_PASS.name),
            (LP_HP, LOW_PASS.name),
        ),
    ),
)

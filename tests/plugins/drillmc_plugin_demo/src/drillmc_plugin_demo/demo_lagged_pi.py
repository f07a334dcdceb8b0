"""``demo_lagged_pi``, a top of three states that no in-tree top has: a PI speed controller that
sees the top's speed through a first-order lag of time constant ``tau`` (a tachometer's filter),

    J_0 dw_0/dt = T_m - c_r w_0 - S_1,   T_m = k_p (Omega - w_m) + k_i I,
    dI/dt = Omega - w_m,                 tau dw_m/dt = w_0 - w_m,

its state ``(w_0, I, w_m)`` from rest. A kernel that carried two top states would give the third,
``w_m``, no rate (tests/test_plugins.py). Its linear part declares the inertia and its damping
only: the gains act on ``w_m``, which :class:`~drillmc.tops.base.Linear` cannot say.
"""

from __future__ import annotations

from drillmc.spec import ParameterSpec, columns, non_negative, positive
from drillmc.tops.base import Linear, Top
from drillmc.tops.torque import DAMPING, INERTIA

PARAMETERS = (
    INERTIA,
    DAMPING,
    ParameterSpec("Omega", "rad/s", "set speed of the controller", 5.0, key="speed"),
    non_negative("k_p", "N m s/rad", "proportional gain", 0.05),
    non_negative("k_i", "N m/rad", "integral gain", 0.5),
    positive("tau", "s", "time constant of the speed measurement's lag", 0.05),
)
DemoLaggedPIColumns = columns("DemoLaggedPIColumns", PARAMETERS, __name__)


def speed(top: DemoLaggedPIColumns, p, x, ref: float) -> float:
    return x[0]


def rates(top: DemoLaggedPIColumns, p, x, ref: float, S_1: float) -> tuple[float, float, float]:
    w_0, integral, w_m = x[0], x[1], x[2]
    T_m = p[top.k_p] * (ref - w_m) + p[top.k_i] * integral
    return (T_m - p[top.c_r] * w_0 - S_1) / p[top.J_0], ref - w_m, (w_0 - w_m) / p[top.tau]


def motor_torque(top: DemoLaggedPIColumns, p, x, ref: float, S_1: float) -> float:
    return p[top.k_p] * (ref - x[2]) + p[top.k_i] * x[1]


def reference(top: DemoLaggedPIColumns, p) -> float:
    return p[top.Omega]


TOP = Top(
    kind="demo_lagged_pi",
    title="top drive under a PI speed controller that sees its speed through a lag",
    equation="J_0 dw_0/dt = T_m - c_r w_0 - S_1, T_m = k_p (Omega - w_m) + k_i I, "
    "tau dw_m/dt = w_0 - w_m",
    parameters=PARAMETERS,
    states=("top_speed", "integral", "measured_speed"),
    inertia=True,
    referenced=True,
    columns=DemoLaggedPIColumns,
    speed=speed,
    rates=rates,
    motor_torque=motor_torque,
    reference=reference,
    linear=Linear(INERTIA.name, DAMPING.name),
)

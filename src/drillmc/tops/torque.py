"""``torque``: a top drive or rotary table of inertia ``J_0`` and local damping ``c_r``, driven by
a constant motor torque ``T_m`` (docs/spec.md section 7):

    J_0 dw_0/dt = T_m - c_r w_0 - S_1

Its state is its speed ``w_0``, from rest. It follows no reference speed: its steady speed is
where ``T_m`` balances the damping and the bit's torque.
"""

from __future__ import annotations

from ..spec import columns, non_negative, positive
from .base import Linear, Top, first_state

INERTIA = positive("J_0", "kg m2", "top drive (rotary table) inertia", 930.0, key="J")
DAMPING = non_negative("c_r", "N m s/rad", "top drive (rotary table) local damping", 425.0)
PARAMETERS = (INERTIA, DAMPING, non_negative("T_m", "N m", "motor torque", 11500.0, key="torque"))
TorqueColumns = columns("TorqueColumns", PARAMETERS, __name__)


def rates(top: TorqueColumns, p, x, ref: float, S_1: float) -> tuple[float]:
    return ((p[top.T_m] - p[top.c_r] * x[0] - S_1) / p[top.J_0],)


def motor_torque(top: TorqueColumns, p, x, ref: float, S_1: float) -> float:
    return p[top.T_m]


def reference(top: TorqueColumns, p) -> float:
    return 0.0


TOP = Top(
    kind="torque",
    title="top drive with inertia and local damping under a constant motor torque",
    equation="J_0 dw_0/dt = T_m - c_r w_0 - S_1",
    parameters=PARAMETERS,
    states=("top_speed",),
    inertia=True,
    referenced=False,
    columns=TorqueColumns,
    speed=first_state,
    rates=rates,
    motor_torque=motor_torque,
    reference=reference,
    linear=Linear(INERTIA.name, DAMPING.name),
)

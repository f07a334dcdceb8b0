"""``demo_speed``, a plugin's copy of drillmc's ``speed`` (``drillmc/tops/speed.py`` under
another name, its imports made absolute): the top turns at a prescribed speed (the paper's top
drive, docs/spec.md sections 1 and 7): ``w_0 = Omega``, constant, or a measured record
(``[drive] top_speed``). It adds no state; the torque it supplies is what the string takes,
``S_1``.
"""

from __future__ import annotations

from drillmc.spec import ParameterSpec, columns
from drillmc.tops.base import Top

PARAMETERS = (ParameterSpec("Omega", "rad/s", "top-drive speed", 20.0, key="speed"),)
DemoSpeedColumns = columns("DemoSpeedColumns", PARAMETERS, __name__)


def speed(top: DemoSpeedColumns, p, x, ref: float) -> float:
    return ref


def rates(top: DemoSpeedColumns, p, x, ref: float, S_1: float) -> tuple[()]:
    return ()  # no state


def motor_torque(top: DemoSpeedColumns, p, x, ref: float, S_1: float) -> float:
    return S_1


def reference(top: DemoSpeedColumns, p) -> float:
    return p[top.Omega]


TOP = Top(
    kind="demo_speed",
    title="prescribed top speed (constant, or a measured record)",
    equation="w_0 = Omega(t)",
    parameters=PARAMETERS,
    states=(),
    inertia=False,
    referenced=True,
    columns=DemoSpeedColumns,
    speed=speed,
    rates=rates,
    motor_torque=motor_torque,
    reference=reference,
)

"""``speed``: the top turns at a prescribed speed (the paper's top drive, docs/spec.md sections 1
and 7): ``w_0 = Omega``, constant, or a measured record (``[drive] top_speed``). It adds no
state; the torque it supplies is what the string takes, ``S_1``.
"""

from __future__ import annotations

from ..spec import ParameterSpec, columns
from .base import Top, set_speed

PARAMETERS = (ParameterSpec("Omega", "rad/s", "top-drive speed", 20.0, key="speed"),)
SpeedColumns = columns("SpeedColumns", PARAMETERS, __name__)


def speed(top: SpeedColumns, p, x, ref: float) -> float:
    return ref


def rates(top: SpeedColumns, p, x, ref: float, S_1: float) -> tuple[()]:
    return ()  # no state


def motor_torque(top: SpeedColumns, p, x, ref: float, S_1: float) -> float:
    return S_1


TOP = Top(
    kind="speed",
    title="prescribed top speed (constant, or a measured record)",
    equation="w_0 = Omega(t)",
    parameters=PARAMETERS,
    states=(),
    inertia=False,
    referenced=True,
    columns=SpeedColumns,
    speed=speed,
    rates=rates,
    motor_torque=motor_torque,
    reference=set_speed,
)

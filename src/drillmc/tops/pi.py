"""``pi``: a top drive of inertia ``J_0`` and local damping ``c_r`` whose motor torque is a PI
speed controller (MODEL.md section 7):

    J_0 dw_0/dt = T_m - c_r w_0 - S_1
    T_m = clip(k_p (Omega - w_0) + k_i I, -T_max, T_max),   dI/dt = Omega - w_0

``Omega`` is the set speed (``[top] speed``, or a measured record); the integral ``I`` [rad] is
held while the limit clips (anti-windup: ``dI/dt = 0`` while ``|k_p (Omega - w_0) + k_i I| >
T_max``). Its state is ``w_0`` and ``I``, from rest and zero. A stiff controller reflects the
string's torsional waves back down and sustains stick-slip; a soft one absorbs them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..spec import ParameterSpec, non_negative
from .base import Top
from .torque import DAMPING, INERTIA


class PIColumns(NamedTuple):
    J_0: int
    c_r: int
    Omega: int
    k_p: int
    k_i: int
    T_max: int


def speed(top: PIColumns, p, w_0: float, integral: float, ref: float) -> float:
    return w_0


def rates(top: PIColumns, p, w_0: float, integral: float, ref: float, S_1: float
          ) -> tuple[float, float]:  # fmt: skip
    demand = p[top.k_p] * (ref - w_0) + p[top.k_i] * integral  # before the limit [N m]
    limit = p[top.T_max]
    T_m = min(max(demand, -limit), limit)
    return (T_m - p[top.c_r] * w_0 - S_1) / p[top.J_0], (0.0 if abs(demand) > limit
                                                          else ref - w_0)  # fmt: skip


def motor_torque(top: PIColumns, p, w_0: float, integral: float, ref: float, S_1: float
                 ) -> float:  # fmt: skip
    demand = p[top.k_p] * (ref - w_0) + p[top.k_i] * integral
    limit = p[top.T_max]
    return min(max(demand, -limit), limit)


def reference(top: PIColumns, p) -> float:
    return p[top.Omega]


TOP = Top(
    kind="pi",
    title="top drive with inertia and local damping under a PI speed controller",
    equation="J_0 dw_0/dt = T_m - c_r w_0 - S_1, "
             "T_m = k_p (Omega - w_0) + k_i int (Omega - w_0) dt",
    parameters=(
        INERTIA,
        DAMPING,
        ParameterSpec("Omega", "rad/s", "set speed of the controller", 5.0, key="speed"),
        non_negative("k_p", "N m s/rad", "proportional gain", 20000.0),
        non_negative("k_i", "N m/rad", "integral gain", 5000.0),
        ParameterSpec("T_max", "N m", "motor torque limit (inf: none)", math.inf, 0.0,
                      strict=True, key="limit"),  # fmt: skip
    ),
    states=("top_speed", "integral"),
    inertia=True,
    referenced=True,
    columns=PIColumns,
    speed=speed,
    rates=rates,
    motor_torque=motor_torque,
    reference=reference,
)

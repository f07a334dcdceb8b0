"""``field``: the regularised bit-rock law of Ritto's group (docs/spec.md section 8; ``fun_Tbit.m``
of ``LoboDM/Lateral-Torsional-drill-strin-dunamics``), smooth, without a static torque:

    T_b = WOB * a_0 * (tanh(a_1 w) + a_2 w / (1 + a_3 w^2))

odd in ``w``, so the bit never sticks: the torque passes through zero with the speed and the
run has no events. ``a = (0.024, 1.91, 8.5, 5.47)`` is that code's field bit; ``a_0`` scales with
the bit (the rig's ~550 N needs about 0.003: fit it). The rock transition moves the weight on
bit, ``WOB1`` to ``WOB2`` [N]; a measured WOB record replaces both.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..spec import columns, non_negative, positive
from .base import Law

PARAMETERS = (
    non_negative("a_0", "m", "torque per weight on bit", 0.024),
    positive("a_1", "s/rad", "speed scale of the tanh term", 1.91),
    non_negative("a_2", "s/rad", "weight of the velocity-weakening term", 8.5),
    positive("a_3", "s2/rad2", "speed scale of the velocity-weakening term", 5.47),
)
FieldColumns = columns("FieldColumns", PARAMETERS, __name__)


def slip_torque(law: FieldColumns, p, x: float, WOB: float, _: float) -> float:
    """``WOB a_0 (tanh(a_1 x) + a_2 x / (1 + a_3 x^2))`` [N m], odd in ``x``."""
    return (
        WOB
        * p[law.a_0]
        * (math.tanh(p[law.a_1] * x) + p[law.a_2] * x / (1.0 + p[law.a_3] * (x * x)))
    )


def steepest_fall(values: Mapping[str, float], WOB: float, _: float) -> float:
    """The largest ``-dT_b/dw`` over ``w >= 0``, on a fine grid of speeds (the law's slope
    has no closed-form extremum), at once in numpy (a calibration asks it of every
    candidate)."""
    a0, a1, a2, a3 = (values[f"a_{i}"] for i in range(4))
    w = np.arange(1, 4001) * (0.005 / max(math.sqrt(a3), 1e-3))  # to 20/sqrt(a_3): past the hump
    with np.errstate(over="ignore"):  # cosh overflows to inf far out: a slope of 0 there
        slope = a1 / np.cosh(a1 * w) ** 2 + a2 * (1.0 - a3 * w * w) / (1.0 + a3 * w * w) ** 2
    return max(0.0, float(np.max(-WOB * a0 * slope)))


def zero_slope(values: Mapping[str, float], WOB: float, _: float) -> float:
    """``WOB a_0 (a_1 + a_2)``, the slope at ``w = 0`` [N m s/rad]."""
    return WOB * values["a_0"] * (values["a_1"] + values["a_2"])


LAW = Law(
    name="field",
    title="regularised field law (Ritto's group), smooth, no stick phase",
    equation="T_b = WOB a_0 (tanh(a_1 w) + a_2 w / (1 + a_3 w^2))",
    parameters=PARAMETERS,
    layer=("WOB",),
    sticks=False,
    columns=FieldColumns,
    slip_torque=slip_torque,
    steepest_fall=steepest_fall,
    zero_slope=zero_slope,
    zero_slope_term=("a_0", "WOB a_0 (a_1 + a_2)"),
    constant=(("a_2", 0.0),),
    idle=("a_2", "a_3"),
)

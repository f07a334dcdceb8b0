"""``karnopp_exp``: the paper's law (docs/spec.md section 2), Karnopp's stick/slip switch with a
slip torque that decays exponentially from the static torque to the Coulomb torque:

    T_b = T_cb + (T_sb - T_cb) * exp(-gamma_b * |w|)

Near zero speed the decay is a negative damping ``gamma_b (T_sb - T_cb)`` [N m s/rad]; it is
steepest at ``w = 0``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ..spec import columns, non_negative
from .base import Law

PARAMETERS = (
    non_negative("gamma_b", "s/rad", "decay rate of the slip torque with bit speed", 0.9),
)
KarnoppExpColumns = columns("KarnoppExpColumns", PARAMETERS, __name__)


def slip_torque(law: KarnoppExpColumns, p, x: float, T_cb: float, T_sb: float) -> float:
    """``T_cb + (T_sb - T_cb) exp(-gamma_b x)`` [N m]; analytic through ``x = 0``."""
    return T_cb + (T_sb - T_cb) * math.exp(-p[law.gamma_b] * x)


def steepest_fall(values: Mapping[str, float], T_cb: float, T_sb: float) -> float:
    return max(values["gamma_b"] * (T_sb - T_cb), 0.0)


LAW = Law(
    name="karnopp_exp",
    title="Karnopp's switch, slip torque decaying exponentially with speed (the paper's law)",
    equation="T_b = T_cb + (T_sb - T_cb) exp(-gamma_b |w|)",
    parameters=PARAMETERS,
    layer=("T_cb", "T_sb"),
    sticks=True,
    columns=KarnoppExpColumns,
    slip_torque=slip_torque,
    steepest_fall=steepest_fall,
    idle=("gamma_b",),
)

"""``coulomb``: Karnopp's stick/slip switch with a constant slip torque (dry friction):

    T_b = T_cb        (stick holds up to T_sb >= T_cb)

The simplest law with stick-slip: a static torque above the Coulomb torque is what sustains it
(docs/spec.md section 8). It has no parameter of its own; it is the example of how a law is added
(docs/design.md, *Adding a bit-rock law*).
"""

from __future__ import annotations

from collections.abc import Mapping

from ..spec import columns
from .base import Law

PARAMETERS = ()
CoulombColumns = columns("CoulombColumns", PARAMETERS, __name__)


def slip_torque(law: CoulombColumns, p, x: float, T_cb: float, T_sb: float) -> float:
    """``T_cb`` [N m], whatever the speed."""
    return T_cb


def steepest_fall(values: Mapping[str, float], T_cb: float, T_sb: float) -> float:
    return 0.0


LAW = Law(
    name="coulomb",
    title="Karnopp's switch, constant slip torque (Coulomb friction)",
    equation="T_b = T_cb",
    parameters=PARAMETERS,
    layer=("T_cb", "T_sb"),
    sticks=True,
    columns=CoulombColumns,
    slip_torque=slip_torque,
    steepest_fall=steepest_fall,
)

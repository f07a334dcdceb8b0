"""``demo_coulomb``, a plugin's copy of drillmc's ``coulomb`` (``drillmc/laws/coulomb.py`` under
another name, its imports made absolute): Karnopp's stick/slip switch with a constant slip
torque (dry friction):

    T_b = T_cb        (stick holds up to T_sb >= T_cb)

The simplest law with stick-slip: a static torque above the Coulomb torque is what sustains it
(docs/spec.md section 8). It has no parameter of its own; it is the example of how a law is added
as a plugin (docs/design.md, *Adding a bit-rock law*).
"""

from __future__ import annotations

from collections.abc import Mapping

from drillmc.laws.base import Law
from drillmc.spec import columns

PARAMETERS = ()
DemoCoulombColumns = columns("DemoCoulombColumns", PARAMETERS, __name__)


def slip_torque(law: DemoCoulombColumns, p, x: float, T_cb: float, T_sb: float) -> float:
    """``T_cb`` [N m], whatever the speed."""
    return T_cb


def steepest_fall(values: Mapping[str, float], T_cb: float, T_sb: float) -> float:
    return 0.0


LAW = Law(
    name="demo_coulomb",
    title="Karnopp's switch, constant slip torque (Coulomb friction)",
    equation="T_b = T_cb",
    parameters=PARAMETERS,
    layer=("T_cb", "T_sb"),
    sticks=True,
    columns=DemoCoulombColumns,
    slip_torque=slip_torque,
    steepest_fall=steepest_fall,
)

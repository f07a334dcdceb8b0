"""``demo_bit``, a plugin's copy of drillmc's ``bit`` reading (``drillmc/sensors/bit.py`` under
another name, its imports made absolute, its reading the module's ``SENSOR``): the torque channel
reports the torque on the bit, the friction's reaction,

    T_fb = T_s - c_b w - J_b dw/dt

the kernel's ``torque_on_bit``: equal to ``T_s`` in stick, so it drops by about ``J_b |dw/dt|``
where the bit stops (docs/spec.md section 9). What a torque cell below the bit's inertia
measures.
"""

from __future__ import annotations

from drillmc.sensors.base import Reading

SENSOR = Reading(
    name="demo_bit",
    title="the torque on the bit (the friction's reaction)",
    equation="T_fb = T_s - c_b w - J_b dw/dt",
    signal="friction_torque",
)

"""``string``: the torque channel reports the torque in the shaft just above the bit,

    T_s = k_N phi_N + c_N (w_(N-1) - w)        (N = 1: k phi + c (Omega - w))

continuous where the bit stops (docs/spec.md section 9). drillmc 0.9.0's reading of the rig, and
the default.
"""

from __future__ import annotations

from .base import Reading

READING = Reading(
    name="string",
    title="the torque in the shaft just above the bit",
    equation="T_s = k_N phi_N + c_N (w_(N-1) - w)",
    signal="string_torque",
)

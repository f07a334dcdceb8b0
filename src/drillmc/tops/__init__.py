"""Top boundaries, one module each (docs/spec.md sections 7 and 10), and their registry: a
prescribed speed, or a top drive with inertia driven by a constant torque or a speed controller
(a stiff PI, a soft-speed PI with inertia compensation, a Z-Torque PI corrected by the measured
torque).

To add one, write a module like :mod:`drillmc.tops.torque` and name it in :data:`TOPS`; or, from
another package, declare the module as an entry point of the ``drillmc.tops`` group
(:mod:`drillmc.plugins`), and drillmc takes its ``TOP``.
"""

from __future__ import annotations

from ..plugins import Group, Registry
from . import pi, soft_speed, speed, torque, z_torque
from .base import Top


def _classes(top: Top) -> tuple[type, ...]:
    """A top's columns classes: its own, and its modes' if it has modes."""
    return (top.columns,) if top.modes is None else (top.columns, top.modes.columns)


#: The entry points of other packages' tops: a module whose ``TOP`` is a :class:`Top`.
GROUP = Group(
    name="drillmc.tops",
    attribute="TOP",
    kinds=(Top,),
    key="kind",
    what="top",
    example="as drillmc/tops/speed.py does",
    classes=_classes,
)

#: Every top by its ``[top] kind``: drillmc's own, then the plugins' (read on first use).
TOPS: Registry[Top] = Registry(
    GROUP, Top, (speed.TOP, torque.TOP, pi.TOP, soft_speed.TOP, z_torque.TOP)
)

#: The prescribed top speed: ``[top] kind``'s default (the paper's), and the top a calibration
#: runs a driven top's string under (:func:`drillmc.calibration.prescribed_top`).
PRESCRIBED: Top = speed.TOP

__all__ = ["PRESCRIBED", "TOPS", "Top"]

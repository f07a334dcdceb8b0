"""Top boundaries, one module each (docs/spec.md section 7), and their registry: a prescribed
speed, or a top drive with inertia driven by a constant torque or a PI speed controller.

To add one, write a module like :mod:`drillmc.tops.torque` and name it in :data:`TOPS`.
"""

from __future__ import annotations

from . import pi, speed, torque
from .base import Top

#: Every top by its ``[top] kind``.
TOPS: dict[str, Top] = {top.kind: top for top in (speed.TOP, torque.TOP, pi.TOP)}

#: The prescribed top speed: ``[top] kind``'s default (the paper's), and the top a calibration
#: runs a driven top's string under (:func:`drillmc.calibration.prescribed_top`).
PRESCRIBED: Top = speed.TOP

__all__ = ["PRESCRIBED", "TOPS", "Top"]

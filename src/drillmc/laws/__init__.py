"""Bit-rock laws, one module each (docs/spec.md section 8), and their registry.

A law is a :class:`~drillmc.laws.base.Law`: its parameters, its slip torque as a plain function
of floats, whether it sticks. To add one, write a module like :mod:`drillmc.laws.coulomb` and
name it in :data:`LAWS`; the configuration, the kernel, the store and the documentation find it
there.
"""

from __future__ import annotations

from . import coulomb, field, karnopp_exp, stribeck
from .base import Law

#: Every law by its ``[bit] law`` name.
LAWS: dict[str, Law] = {law.name: law for law in (karnopp_exp.LAW, coulomb.LAW, stribeck.LAW,
                                                  field.LAW)}  # fmt: skip

#: The paper's law (docs/spec.md section 2): ``[bit] law``'s default.
PAPER_LAW: Law = karnopp_exp.LAW

__all__ = ["LAWS", "PAPER_LAW", "Law"]

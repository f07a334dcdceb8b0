"""Bit-rock laws, one module each (docs/spec.md section 8), and their registry.

A law is a :class:`~drillmc.laws.base.Law`: its parameters, its slip torque as a plain function
of floats, whether it sticks. To add one, write a module like :mod:`drillmc.laws.coulomb` and
name it in :data:`LAWS`; or, from another package, declare the module as an entry point of the
``drillmc.laws`` group (:mod:`drillmc.plugins`), and drillmc takes its ``LAW``. The
configuration, the kernel, the store and the documentation find it in :data:`LAWS`.
"""

from __future__ import annotations

from ..plugins import Group, Registry
from . import coulomb, field, karnopp_exp, stribeck
from .base import Law

#: The entry points of other packages' laws: a module whose ``LAW`` is a :class:`Law`.
GROUP = Group(
    name="drillmc.laws",
    attribute="LAW",
    kinds=(Law,),
    key="name",
    what="law",
    example="as drillmc/laws/coulomb.py does",
    classes=lambda law: (law.columns,),
)

#: Every law by its ``[bit] law`` name: drillmc's own, then the plugins' (read on first use).
LAWS: Registry[Law] = Registry(GROUP, Law, (karnopp_exp.LAW, coulomb.LAW, stribeck.LAW, field.LAW))

#: The paper's law (docs/spec.md section 2): ``[bit] law``'s default.
PAPER_LAW: Law = karnopp_exp.LAW

__all__ = ["LAWS", "PAPER_LAW", "Law"]

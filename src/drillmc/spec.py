"""What a model declares about each of its parameters: name, units, meaning, default and sign.

Numba-free and import-free (the standard library only), like :mod:`drillmc.schema`: a bit-rock
law (:mod:`drillmc.laws`), a top boundary (:mod:`drillmc.tops`) and the string
(:mod:`drillmc.models`) each list their parameters as :class:`ParameterSpec` s, and the
configuration, the sampler, the store and the documentation read them from there, never from a
list of names of their own.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class ParameterSpec:
    """One model parameter as its model declares it.

    Attributes
    ----------
    name
        The parameter's name in ``[parameters]``, the parameter matrix and ``/parameters``
        (the papers' names where they have one: ``J_b``, ``k_p``, ``gamma_b``).
    units
        UDUNITS units (``"N m s/rad"``).
    long_name
        What it is, in a few words.
    default
        Its value when a configuration does not give one: a number, or a distribution table.
    low
        The smallest value it may take (``-inf``: any).
    strict
        ``value > low`` rather than ``value >= low``.
    key
        Where a configuration sets it in its model's section, when that is not its name
        (``[top] speed`` is the parameter ``Omega``).
    """

    name: str
    units: str
    long_name: str
    default: Any
    low: float = -math.inf
    strict: bool = False
    key: str | None = None

    @property
    def setting(self) -> str:
        """The key of its section that sets it."""
        return self.key or self.name

    def check(self, lowest: float) -> str | None:
        """What is wrong with a parameter whose values reach down to ``lowest`` (``None``: all
        is well)."""
        if lowest > self.low or (not self.strict and lowest == self.low):
            return None
        need = f"> {self.low:g}" if self.strict else f">= {self.low:g}"
        return f"can take the value {lowest}; {self.name} [{self.units}] must be {need}"


def positive(
    name: str, units: str, long_name: str, default: Any, key: str | None = None
) -> ParameterSpec:
    """A parameter that must be > 0 (an inertia, a stiffness)."""
    return ParameterSpec(name, units, long_name, default, 0.0, strict=True, key=key)


def non_negative(
    name: str, units: str, long_name: str, default: Any, key: str | None = None
) -> ParameterSpec:
    """A parameter that must be >= 0 (a damping, a friction torque)."""
    return ParameterSpec(name, units, long_name, default, 0.0, key=key)


def columns(name: str, parameters: Sequence[ParameterSpec], module: str) -> type:
    """The columns tuple class of a law or a top, derived from its ``parameters``: a named
    tuple (numba types it as one) with one field per parameter, in their order, each the
    column of the parameter matrix the kernel reads it from. ``name`` is the class's name,
    distinct for each law and top (numba tells them apart by the class: a top's modes need a
    class of their own with the same fields), and ``module`` (``__name__``) the module that
    holds it under that name, where numba's cache finds it again."""
    return collections.namedtuple(name, [p.name for p in parameters], module=module)


class Declared:
    """What a law (:class:`drillmc.laws.base.Law`) and a top (:class:`drillmc.tops.base.Top`)
    share: ``parameters`` (:class:`ParameterSpec` s) and ``columns``, the named tuple of their
    columns in the parameter matrix that the kernel reads them from (:func:`columns`)."""

    parameters: tuple[ParameterSpec, ...]
    columns: type

    def check_columns(self, *classes: type) -> None:
        """That ``columns`` (and each of ``classes``) has the parameters' names as its fields,
        in their order: :meth:`column_tuple` pairs them by position."""
        names = tuple(p.name for p in self.parameters)
        for cls in (self.columns, *classes):
            fields = tuple(getattr(cls, "_fields", ()))
            if fields != names:
                raise ValueError(
                    f"{self!r}: the columns tuple {cls.__name__} has the fields "
                    f"{fields}, not the parameters' names {names} (build it with "
                    f"drillmc.spec.columns)"
                )

    def column_tuple(self, index: Mapping[str, int]) -> Any:
        """The ``columns`` tuple of a parameter matrix whose column of each name is
        ``index[name]``."""
        return self.columns(*(index[p.name] for p in self.parameters))

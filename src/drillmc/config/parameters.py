"""The model's parameters: each one's value before ``[parameters]``, a setting read as its kind
(:mod:`drillmc.config.kinds`; a table's column read once, :mod:`drillmc.config.tables`), and
the values checked against the physics (signs, and layers and times in order in every sample).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import datafile
from ..errors import ConfigError
from ..models.chain import PAPER, Chain
from ..models.sections import read_sections
from ..schema import PARAMETER_NAMES, PARAMETER_UNITS
from .defaults import DEFAULTS, UNBOUNDED
from .kinds import _DISTRIBUTIONS, Fixed, Parameter, Tabulated, TruncNormal, Uniform
from .tables import _read_table, _stored_column, _TableFile
from .values import _changed, _choice, _digest, _is_number, _list, _number, _short

# Parameters that must be > 0, and those that must be >= 0 (physical signs).
_POSITIVE = ("J_b", "k")
_NON_NEGATIVE = ("c", "c_b", "D_v", "gamma_b", "T_cb1", "T_cb2", "T_sb1", "T_sb2")


def parameter_defaults(sections: Any) -> dict[str, Any]:
    """Every parameter of the model of ``sections`` (:func:`drillmc.models.sections.
    read_sections`, or a raw configuration) with its value before ``[parameters]``: the model's
    sections' value, else the law's or the top's declared default, else the paper's
    (docs/spec.md section 4); ``None`` where there is none (a chain's per-inertia values)."""
    if isinstance(sections, dict):
        sections = read_sections(sections)
    out = {}
    for spec in sections.model.parameters:
        default = (
            spec.default if spec.default is not None else DEFAULTS["parameters"].get(spec.name)
        )
        out[spec.name] = sections.values.get(spec.name, default)
    return out


def _parameter(
    key: str,
    value: Any,
    tables: dict[str, _TableFile],
    used: set[str],
    table_values: Mapping[str, np.ndarray] | None = None,
    names: tuple[str, ...] = PARAMETER_NAMES,
    name: str | None = None,
) -> Parameter:
    """The parameter ``name`` (by default the last part of ``key``, the key the user gave it
    under, which the errors name) as its kind."""
    name = key.split(".")[-1] if name is None else name
    if not isinstance(value, dict):
        if value == math.inf and name in UNBOUNDED:
            return Fixed(math.inf)  # a limit that does not limit
        return Fixed(_number(key, value))
    allowed = {label: kind.fields for label, kind in _DISTRIBUTIONS.items()}
    optional = {label: getattr(kind, "optional", ()) for label, kind in _DISTRIBUTIONS.items()}
    kind = value.get("distribution")
    if kind is None:
        raise ConfigError(
            f"{key}.distribution",
            f"missing; a random parameter needs one of {_list(allowed)}",
        )
    kind = _choice(f"{key}.distribution", kind, tuple(allowed))
    for field in value:
        if field not in allowed[kind] + optional[kind]:
            raise ConfigError(
                f"{key}.{field}",
                f"unknown key for a {kind}; allowed: {_list(allowed[kind] + optional[kind])}",
            )
    for field in allowed[kind]:
        if field not in value:
            raise ConfigError(f"{key}.{field}", f"missing; a {kind} needs {_list(allowed[kind])}")
    if kind == Tabulated.distribution:
        return _tabulated(key, value, tables, used, table_values, names, name)
    support = value["support"]
    if (
        not isinstance(support, list)
        or len(support) != 2
        or not all(_is_number(v) for v in support)
    ):
        raise ConfigError(
            f"{key}.support", f"expected [lo, hi], two numbers; got {_short(support)}"
        )
    lo, hi = (_number(f"{key}.support", v) for v in support)
    if not lo < hi:
        raise ConfigError(f"{key}.support", f"[{lo}, {hi}] is empty; need lo < hi")
    if kind == Uniform.distribution:
        return Uniform(lo, hi)
    mean = _number(f"{key}.mean", value["mean"])
    std = _number(f"{key}.std", value["std"])
    if std <= 0:
        raise ConfigError(f"{key}.std", f"{std} is not positive; need std > 0")
    if not lo <= mean <= hi:
        raise ConfigError(
            f"{key}.support",
            f"the mean {mean} lies outside the support [{lo}, {hi}]; "
            "the support must contain the mean",
        )
    return TruncNormal(mean, std, lo, hi)


def _tabulated(
    key: str,
    value: dict[str, Any],
    tables: dict[str, _TableFile],
    used: set[str],
    table_values: Mapping[str, np.ndarray] | None,
    names: tuple[str, ...],
    name: str,
) -> Tabulated:
    """The parameter ``name`` given (under ``key``) as a table's column, ``{distribution =
    "table", file = ...}``: the column of the table read once into ``tables`` (by resolved
    path), or given back in ``table_values`` (the file never opened); ``used`` collects the
    tables the parameters use, which must be one."""
    file = value["file"]
    if not isinstance(file, str) or not file:
        raise ConfigError(f"{key}.file", "expected the path of a CSV parameter table")
    digest = _digest(f"{key}.sha256", value.get("sha256", ""))
    if table_values is not None:  # given back: the file is never opened
        column = _stored_column(key, file, table_values.get(name), name in UNBOUNDED)
        table = tables.setdefault(file, _TableFile(file, digest, {}))
        if table.columns and len(next(iter(table.columns.values()))) != len(column):
            other = next(iter(table.columns))
            raise ConfigError(
                key,
                f"{len(column):,} values were given, but parameters.{other} of the same "
                f"table has {len(next(iter(table.columns.values()))):,}",
            )
        table.columns[name] = column
        where = file
    else:
        where = str(datafile.resolve(file, f"{key}.file"))
        if where not in tables:
            tables[where] = _read_table(where, f"{key}.file", names)
        table = tables[where]
        if digest and digest != table.digest:
            raise _changed(f"{key}.sha256", file, table.digest, digest)
        if name not in table.columns:
            raise ConfigError(f"{key}.file", f"{_short(file)} has no column {name!r}")
        column, digest = table.columns[name], table.digest
    used.add(where)
    if len(used) > 1:
        raise ConfigError(f"{key}.file", "all tabulated parameters must come from one table")
    return Tabulated(values=column, file=where, digest=digest)


def _check_physics(
    parameters: dict[str, Parameter],
    model: Chain = PAPER,
    shape: str = "step",
    keys: Mapping[str, str] | None = None,
) -> None:
    """Refuse values a parameter's sign forbids, and layers or times in the wrong order in some
    sample: ``T_cb <= T_sb`` in each layer (a law that sticks), ``t1 < t2`` (``t1 = t2`` is a
    step at that instant); ``keys``: where the user gave each parameter (default
    ``parameters.<name>``)."""
    keys = {} if keys is None else keys
    if model.paper:
        for name in _POSITIVE + _NON_NEGATIVE:
            lo = parameters[name].bounds[0]
            strict = name in _POSITIVE
            if lo < 0 or (strict and lo == 0):
                need = "> 0" if strict else ">= 0"
                raise ConfigError(
                    f"parameters.{name}",
                    f"can take the value {lo}; {name} [{PARAMETER_UNITS[name]}] must be {need}",
                )
    else:
        for spec in model.parameters:
            problem = spec.check(parameters[spec.name].bounds[0])
            if problem is not None:
                raise ConfigError(keys.get(spec.name, f"parameters.{spec.name}"), problem)
    # (low, high, what is refused, whether low == high is refused too)
    pairs = [("t1", "t2", "t1 >= t2" if shape == "linear" else "t1 > t2", shape == "linear")]
    if model.law.layer == ("T_cb", "T_sb"):
        pairs = [
            ("T_cb1", "T_sb1", "T_cb1 > T_sb1", False),
            ("T_cb2", "T_sb2", "T_cb2 > T_sb2", False),
            *pairs,
        ]
    pairs += [(low, high, f"{low} >= {high}", True) for low, high in model.top.below]
    for low, high, what, strict in pairs:
        a, b = parameters[low], parameters[high]
        values_a, values_b = a.sample_values, b.sample_values
        if values_a is not None and values_b is not None:  # paired sample by sample
            bad = np.flatnonzero(values_a >= values_b if strict else values_a > values_b)
            if bad.size:
                raise ConfigError(
                    keys.get(low, f"parameters.{low}"),
                    f"row {bad[0] + 1} of the parameter table has {what}",
                )
            continue
        hi_a, lo_b = a.bounds[1], b.bounds[0]
        if hi_a > lo_b or (strict and hi_a == lo_b):
            raise ConfigError(
                keys.get(low, f"parameters.{low}"),
                f"the configured values allow {what} in some sample ({low} up to {hi_a}, "
                f"{high} down to {lo_b}); make {low}'s values lie below {high}'s",
            )

"""The model's sections of a configuration: ``[string]``, ``[top]`` and ``[bit]``, read into a
:class:`~drillmc.models.chain.Chain` and the values they give its parameters.

- ``[string]``: per-inertia lists top to bottom, the bit last (``J``, ``k``, ``c``, and ``d``,
  the local damping of the inertias above the bit), or ``sections`` of tube (drill pipe, BHA)
  cut into segments (:mod:`drillmc.models.geometry`), or only ``n`` (every value given in
  ``[parameters]``). Absent: the paper's one inertia (``parameters.J_b``, ``k``, ``c``).
- ``[top]``: ``kind`` (:data:`drillmc.tops.TOPS`) and the top's settings (``speed``, ``J``,
  ``c_r``, ``torque``, ``k_p``, ``k_i``, ``limit``), and in ``[top.kinds.KIND]`` each kind's
  own (:func:`kind_tables`). Absent: the prescribed speed ``parameters.Omega``.
- ``[bit]``: ``law`` (:data:`drillmc.laws.LAWS`) and the law's parameters. Absent: the paper's
  ``karnopp_exp``.

Each list entry or setting is a number (fixed) or a distribution table (random), exactly as in
``[parameters]``, and becomes the parameter of its name (``J_2``, ``k_p``, ``gamma_b``); an
entry of ``[parameters]`` of the same name overrides it, so ``--set parameters.k_2=...`` and a
sweep's ``--grid parameters.k_p=...`` reach any of them. Ordinary Python (no numba).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..laws import LAWS, PAPER_LAW
from ..settings import CATEGORICAL
from ..tops import PRESCRIBED, TOPS
from .chain import Chain
from .geometry import Lumped, Section, lump
from .tuning import tunable

#: Most inertias a string may have (a field string lumped into tens of segments needs far fewer).
MAX_INERTIAS = 1000
#: The keys of a geometry section, and what each is in :class:`~drillmc.models.geometry.Section`.
SECTION_KEYS = {
    "name": "name",
    "length": "L",
    "outer_diameter": "D",
    "inner_diameter": "d",
    "G": "G",
    "rho": "rho",
    "n": "n",
    "damping": "c",
    "local_damping": "local_damping",
}
#: A geometry section's numbers (and ``string.bit_inertia``): units and what each is.
SECTION_FIELDS = {
    "length": ("m", "section length"),
    "outer_diameter": ("m", "section outer diameter"),
    "inner_diameter": ("m", "section inner diameter"),
    "G": ("Pa", "section shear modulus"),
    "rho": ("kg/m3", "section density"),
    "damping": ("N m s/rad", "section damping across each segment"),
    "local_damping": ("N m s/rad", "section local damping of each segment"),
    "bit_inertia": ("kg m2", "inertia added at the bit"),
}
#: The key of a geometry section that gives each field of :class:`~drillmc.models.geometry.
#: Section` (what an error names).
FIELD_KEYS = {field: key for key, field in SECTION_KEYS.items()}
STRING_KEYS = ("n", "J", "k", "c", "d", "sections", "bit_inertia")
#: A list entry of ``[string]`` as a setting: ``string.k[1]``, the second spring from the top.
LIST_ITEM = re.compile(r"string\.(J|k|c|d)\[(\d+)\]")
#: A value of a geometry section as a setting: ``string.sections[0].length``.
SECTION_ITEM = re.compile(r"string\.sections\[(\d+)\]\.(\w+)")
#: The ``[top]`` table of each kind's own settings: ``[top.kinds.z_torque]``.
KINDS = "kinds"
#: The settings of the model's sections that are not numbers, or that change the model's
#: structure (its parameter matrix's columns), and so are no grid axis.
STRUCTURAL = {
    "bit.law": "is the bit-rock law, not a number",
    "string.n": "is the number of inertias: it changes the parameter matrix's columns, so each "
    "value is a sweep of its own",
}


@dataclass(frozen=True)
class ModelSections:
    """What the model's sections give: the model, its parameters' values by name (raw:
    numbers or distribution tables, validated with ``[parameters]``'), and the lumped string
    of a geometry (``None`` for lists)."""

    model: Chain
    values: dict[str, Any]
    lumped: Lumped | None = None
    keys: dict[str, str] = field(default_factory=dict)
    """Where the sections give each parameter of ``values``, by its name: the user's key
    (``"string.J[1]"``, ``"string.sections[0]"``, ``"top.k_p"``), for the errors."""
    kinds: dict[str, dict[str, Any]] = field(default_factory=dict)
    """``[top.kinds.KIND]``: each kind's own settings (:func:`kind_tables`), as given."""


def read_sections(raw: dict[str, Any]) -> ModelSections:
    """The model of a raw configuration's ``[string]``, ``[top]`` and ``[bit]`` tables.

    Raises
    ------
    ConfigError
        Naming the key: an unknown key or kind, lists of the wrong length, a bad section.
    """
    top_table = _table(raw, "top")
    bit_table = _table(raw, "bit")
    kind = top_table.get("kind", PRESCRIBED.kind)
    if not isinstance(kind, str) or kind not in TOPS:
        raise ConfigError("top.kind", f"{_short(kind)} is not a top; allowed: {_names(TOPS)}")
    top = TOPS[kind]
    kinds = kind_tables(top_table)
    top_table = {key: v for key, v in top_table.items() if key != KINDS} | kinds.get(kind, {})
    law_name = bit_table.get("law", PAPER_LAW.name)
    if not isinstance(law_name, str) or law_name not in LAWS:
        raise ConfigError("bit.law", f"{_short(law_name)} is not a law; allowed: {_names(LAWS)}")
    law = LAWS[law_name]
    values: dict[str, Any] = {}
    keys: dict[str, str] = {}
    if "tune" in top_table and not tunable(top):
        raise ConfigError(
            "top.tune",
            f"a {kind!r} top has no gains to tune; a tuning of some kinds only goes in their "
            f"tables, [top.{KINDS}.KIND]",
        )
    _settings("top", top_table, _structural(top), top.parameters, values, keys)
    setting = {spec.setting: spec.name for spec in top.parameters}
    for key in kinds.get(kind, {}):  # where the user gave it: the kind's own table
        if key in setting:
            keys[setting[key]] = f"top.{KINDS}.{kind}.{key}"
    _settings("bit", bit_table, ("law",), law.parameters, values, keys)
    n, string_values, lumped, sources = _string(_table(raw, "string"))
    model = Chain(n=n, law=law, top=top)
    names = model.string_names
    for kind_, entries in string_values.items():
        values.update(zip(names[kind_], entries, strict=True))
        keys.update(zip(names[kind_], sources[kind_], strict=True))
    return ModelSections(model=model, values=values, lumped=lumped, keys=keys, kinds=kinds)


def _structural(top) -> tuple[str, ...]:
    """The keys of ``[top]`` that are no parameter's: its kind, and a PI's ``tune``."""
    return ("kind", "tune") if tunable(top) else ("kind",)


def kind_tables(top_table: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``[top.kinds.KIND]``: each kind of top's own settings, which apply wherever that kind is
    the top (a run of it, ``--set top.kind=KIND``, the cells of ``--grid top.kind=...``) over
    ``[top]``'s; their keys checked against the kind's settings, their values where used.

    Raises
    ------
    ConfigError
        Naming the key: not a table, an unknown kind, or a key the kind does not have.
    """
    tables = top_table.get(KINDS, {})
    if not isinstance(tables, dict):
        raise ConfigError(f"top.{KINDS}", "expected a table of tables, one per kind of top")
    for kind, table in tables.items():
        if kind not in TOPS:
            allowed = _names(TOPS)
            raise ConfigError(
                f"top.{KINDS}.{_key(kind)}", f"{_short(kind)} is not a top; allowed: {allowed}"
            )
        if not isinstance(table, dict):
            raise ConfigError(f"top.{KINDS}.{kind}", "expected a table of the kind's settings")
        allowed = (*_structural(TOPS[kind])[1:], *(spec.setting for spec in TOPS[kind].parameters))
        for key in table:
            if key not in allowed:
                raise ConfigError(
                    f"top.{KINDS}.{kind}.{_key(key)}",
                    f"unknown key for a {kind!r} top; allowed: {', '.join(allowed) or 'none'}",
                )
    return tables


def _string(
    table: dict[str, Any],
) -> tuple[int, dict[str, list[Any]], Lumped | None, dict[str, list[str]]]:
    """``N``, the string's entries by kind (``J``, ``k``, ``c``, ``d``), the lumped geometry
    (``None``: lists) and each entry's key, by kind."""
    for key in table:
        if key not in STRING_KEYS:
            raise ConfigError(
                f"string.{_key(key)}", f"unknown key; allowed: {', '.join(STRING_KEYS)}"
            )
    if not table:
        return 1, {}, None, {}
    listed = [key for key in ("J", "k", "c", "d") if key in table]
    if "sections" in table:
        if listed:
            raise ConfigError(
                f"string.{listed[0]}", "give the string as lists or as sections, not both"
            )
        lumped = _geometry(table)
        n = len(lumped.J)
        if "n" in table and table["n"] != n:
            raise ConfigError("string.n", f"the sections make {n} inertias, not {table['n']}")
        entries = {
            "J": list(lumped.J),
            "k": list(lumped.k),
            "c": list(lumped.c),
            "d": list(lumped.d[:-1]),
        }
        # segment j (the spring k_(j+1) and the inertia below it) is of section of[j]
        of = [i for i, item in enumerate(table["sections"]) for _ in range(item["n"])]
        sources = {
            "J": [f"string.sections[{i}]" for i in of],
            "k": [f"string.sections[{i}]" for i in of],
            "c": [f"string.sections[{i}].damping" for i in of],
            "d": [f"string.sections[{i}].local_damping" for i in of[:-1]],
        }
        return n, entries, lumped, sources
    if "bit_inertia" in table:
        raise ConfigError("string.bit_inertia", "is for a string given as sections")
    if not listed:
        n = _count(table.get("n"))
        return n, {}, None, {}
    n = _count(len(_list(table, listed[0])) + (1 if listed[0] == "d" else 0))
    if "n" in table and _count(table["n"]) != n:
        raise ConfigError("string.n", f"{table['n']} inertias, but string.{listed[0]} lists {n}")
    entries = {}
    for key in listed:
        items = _list(table, key)
        want = n - 1 if key == "d" else n
        if len(items) != want:
            raise ConfigError(
                f"string.{key}",
                f"lists {len(items)} values; a string of {n} "
                f"inertias needs {want}"
                + (
                    " (the inertias above the bit: the bit's local damping is parameters.c_b)"
                    if key == "d"
                    else ""
                ),
            )
        entries[key] = items
    sources = {
        key: [f"string.{key}[{i}]" for i in range(len(items))] for key, items in entries.items()
    }
    return n, entries, None, sources


def _geometry(table: dict[str, Any]) -> Lumped:
    items = table["sections"]
    if not isinstance(items, list) or not items:
        raise ConfigError(
            "string.sections",
            "expected a list of tables, e.g. [[string."
            'sections]] name = "pipe" length = 1000.0 ...',
        )
    sections = []
    for i, item in enumerate(items):
        key = f"string.sections[{i}]"
        if not isinstance(item, dict):
            raise ConfigError(key, "expected a table")
        for name in item:
            if name not in SECTION_KEYS:
                raise ConfigError(
                    f"{key}.{_key(name)}", f"unknown key; allowed: {', '.join(SECTION_KEYS)}"
                )
        missing = [
            name for name in ("length", "outer_diameter", "G", "rho", "n") if name not in item
        ]
        if missing:
            raise ConfigError(
                f"{key}.{missing[0]}",
                "missing; a section needs length, "
                "outer_diameter, G, rho and n (inner_diameter, damping and "
                "local_damping default to 0)",
            )
        fields = {SECTION_KEYS[name]: value for name, value in item.items()}
        fields.setdefault("name", f"section{i + 1}")
        fields.setdefault("d", 0.0)
        sections.append(Section(**fields))
    # Counted before anything is lumped: n = 30000000 would build (and check) that many nodes.
    total = 0
    for i, section in enumerate(sections):
        n = section.n
        if isinstance(n, int) and not isinstance(n, bool) and n >= 1:
            total += n
            if total > MAX_INERTIAS:
                raise ConfigError(
                    f"string.sections[{i}].n",
                    f"{_short(n)} segments make "
                    f"{total:,} or more in all; at most {MAX_INERTIAS} inertias "
                    "are allowed",
                )
    bit = table.get("bit_inertia", 0.0)
    return lump(sections, top_free=False, bit_inertia=bit, key="string.sections", names=FIELD_KEYS)


def _settings(
    section: str,
    table: dict[str, Any],
    structural: tuple[str, ...],
    specs,
    values: dict[str, Any],
    keys: dict[str, str],
) -> None:
    """The settings of ``[top]`` or ``[bit]``: each a parameter's value by its setting key."""
    by_key = {spec.setting: spec for spec in specs}
    for key, value in table.items():
        if key in structural:
            continue
        if key not in by_key:
            allowed = ", ".join((*structural, *by_key))
            raise ConfigError(
                f"{section}.{_key(key)}", f"unknown key for this {section}; allowed: {allowed}"
            )
        values[by_key[key].name] = value
        keys[by_key[key].name] = f"{section}.{key}"


def _table(raw: dict[str, Any], name: str) -> dict[str, Any]:
    table = raw.get(name, {})
    if not isinstance(table, dict):
        raise ConfigError(name, "expected a table")
    return table


def _list(table: dict[str, Any], key: str) -> list[Any]:
    items = table[key]
    if not isinstance(items, list) or not items and key != "d":
        raise ConfigError(
            f"string.{key}", "expected a list of values, top to bottom (the bit last)"
        )
    return items


def _count(value: Any) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, int | np.integer)
        or not (1 <= value <= MAX_INERTIAS)
    ):
        raise ConfigError(
            "string.n", f"{_short(value)} is not a number of inertias from 1 to {MAX_INERTIAS}"
        )
    return int(value)


def _names(registry: dict) -> str:
    return ", ".join(repr(name) for name in registry)


def _key(key: Any) -> str:
    """A key as an error's key names it: as written, abbreviated."""
    text = str(key)
    return text if len(text) <= 40 else text[:37] + "..."


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def default_values(model: Chain) -> dict[str, Any]:
    """The declared defaults of the model's parameters (``None``: none; the paper's come from
    its configuration's defaults)."""
    return {
        spec.name: spec.default
        for spec in model.parameters
        if spec.default is not None
        and not (isinstance(spec.default, float) and math.isnan(spec.default))
    }


def is_geometry_setting(key: str) -> bool:
    """``key`` is a geometry section's number or ``string.bit_inertia``: it sets the string's
    parameters through the lumping (:func:`relumped`), not one parameter."""
    return key == "string.bit_inertia" or SECTION_ITEM.fullmatch(key) is not None


def setting_parameters(key: str, model: Chain) -> tuple[str, ...] | None:
    """The parameters that the model section's setting ``key`` gives their values, for a grid
    axis: ``top.k_p`` -> ``("k_p",)``, ``top.speed`` -> ``("Omega",)``, ``bit.gamma_b`` ->
    ``("gamma_b",)``, ``string.k[1]`` -> ``("k_2",)`` (list entries counted from 0, top
    first); a geometry section's value (``string.sections[0].length``, ``string.bit_inertia``)
    gives every inertia's ``J``, ``k``, ``c`` and ``d`` (:func:`relumped`). ``None``: ``key``
    is not in ``[string]``, ``[top]`` or ``[bit]``.

    Raises
    ------
    ConfigError
        Keyed ``grid``: the setting is not a number, changes the model's structure, or is
        not one of the model's.
    """
    section = key.split(".", 1)[0]
    if section not in ("string", "top", "bit"):
        return None
    if key in CATEGORICAL:  # a choice of the cell's model, no parameter
        return ()
    if key in STRUCTURAL:
        raise ConfigError("grid", f"{key} cannot be swept: it {STRUCTURAL[key]}")
    if section in ("top", "bit"):
        owner = model.top if section == "top" else model.law
        setting = key.split(".", 1)[1]
        by_key = {spec.setting: spec.name for spec in owner.parameters}
        if setting not in by_key:
            what = f"the {owner.kind!r} top" if section == "top" else f"the {owner.name!r} law"
            raise ConfigError(
                "grid",
                f"{key} is not a setting of {what}; its settings: {', '.join(by_key) or 'none'}",
            )
        return (by_key[setting],)
    item = LIST_ITEM.fullmatch(key)
    if item is not None:
        names = model.string_names[item[1]]
        index = int(item[2])
        if index >= len(names):
            raise ConfigError(
                "grid",
                f"{key}: string.{item[1]} has {len(names)} entries "
                f"(indices 0 to {len(names) - 1}, top first)",
            )
        return (names[index],)
    if is_geometry_setting(key):
        names = model.string_names
        return (*names["J"], *names["k"], *names["c"], *names["d"])
    raise ConfigError(
        "grid",
        f"{key} is not a numeric setting of [string]; sweep a list "
        "entry (string.k[1], counted from 0, top first), a geometry section's "
        "value (string.sections[0].length) or string.bit_inertia",
    )


def relumped(
    table: dict[str, Any], key: str, value: float, model: Chain
) -> tuple[dict[str, Any], dict[str, float]]:
    """The geometry ``[string]`` table ``table`` with its setting ``key``
    (``string.sections[0].length``, ``string.bit_inertia``) set to ``value``, and the values it
    gives the string's parameters (:func:`lumped_values`).

    Raises
    ------
    ConfigError
        Keyed ``grid``: the string is not given as sections, the section does not exist, or
        the key is not one of a section's numbers (``n`` and ``name`` are not).
    """
    if "sections" not in table:
        raise ConfigError("grid", f"{key}: the string is not given as geometry sections")
    table = {**table, "sections": [dict(s) for s in table["sections"]]}
    item = SECTION_ITEM.fullmatch(key)
    if item is None:
        table["bit_inertia"] = value
    else:
        index, name = int(item[1]), item[2]
        count = len(table["sections"])
        if index >= count:
            raise ConfigError(
                "grid", f"{key}: the string has {count} sections (indices 0 to {count - 1})"
            )
        if name not in SECTION_KEYS or name in ("name", "n"):
            numeric = [k for k in SECTION_KEYS if k not in ("name", "n")]
            why = (
                "changes the number of inertias, so the parameter matrix's columns"
                if name == "n"
                else "is not a number"
                if name == "name"
                else "is no key"
            )
            raise ConfigError(
                "grid",
                f"{key} cannot be swept: it {why}; a section's numbers: {', '.join(numeric)}",
            )
        table["sections"][index][name] = value
    return table, lumped_values(table, model, key)


def lumped_values(table: dict[str, Any], model: Chain, key: str = "string") -> dict[str, float]:
    """The values that the geometry ``[string]`` table ``table`` gives ``model``'s string
    parameters (``J_1 ..``, ``k_1 ..``, ``c_1 ..``, ``d_1 ..``).

    Raises
    ------
    ConfigError
        The sections are not valid, or make another number of inertias than ``model``'s.
    """
    n, entries, _, _ = _string(table)
    if n != model.n:
        raise ConfigError("grid", f"{key}: the sections make {n} inertias, not {model.n}")
    names = model.string_names
    return {
        nm: float(v)
        for kind, values in entries.items()
        for nm, v in zip(names[kind], values, strict=True)
    }

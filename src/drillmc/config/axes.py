"""A sweep's grid axes against its configuration: where an axis's value lands in a cell's raw
form (a model section's setting sets its parameter; a geometry section's value is lumped again),
and axes that would set one parameter twice."""

from __future__ import annotations

from typing import Any

from ..design import CATEGORICAL, ROCK_SCALE, Grid
from ..errors import ConfigError
from ..models.chain import Chain
from ..models.sections import is_geometry_setting, lumped_values, relumped, setting_parameters
from ..models.tuning import NO_TUNING, TUNINGS
from .overrides import set_key


def _set_kind(raw: dict[str, Any], kind: str, base: Any) -> Chain:
    """Make the raw form (:meth:`Config.to_dict`) of the configuration ``base`` one of the top
    ``kind``, and return its model: the parameters of ``base``'s top that ``kind`` does not
    have leave (they are that top's own), as do the gains ``base``'s tuning set and those of
    ``kind``'s own table (``[top.kinds.KIND]``), which the cell's validation gives again; every
    other value stays, so the rock is the same in every kind's cells."""
    from ..tops import TOPS  # noqa: PLC0415

    top = TOPS[kind]
    own = {spec.name for spec in top.parameters}
    setting = {spec.setting: spec.name for spec in top.parameters}
    drop = {spec.name for spec in base.model.top.parameters} - own
    drop |= {setting[k] for k in base.top_kinds.get(kind, {}) if k in setting}
    if base.tuned_gains and kind != base.model.top.kind:
        drop |= set(base.tuned_gains)
    for name in drop:
        raw["parameters"].pop(name, None)
    raw.setdefault("top", {})["kind"] = kind
    return Chain(n=base.model.n, law=base.model.law, top=top)


def _set_axis(raw: dict[str, Any], key: str, value: float | str, model: Chain) -> None:
    """Set the grid axis ``key`` to ``value`` in the raw form (:meth:`Config.to_dict`) of a
    configuration of ``model``, whose model sections' values are all in ``[parameters]``: a
    model section's setting (``top.k_p``, ``string.k[1]``) sets the parameter it gives its
    value (:func:`~drillmc.models.sections.setting_parameters`); a geometry section's value
    sets the section and every string parameter that the lumping gave its value (those the
    configuration's ``[parameters]`` overrides keep theirs)."""
    if key in CATEGORICAL:  # top.kind: set first (_set_kind); top.tune: [top]'s own
        if key != "top.kind":
            raw.setdefault("top", {})[key.split(".")[1]] = value
        return
    if key == ROCK_SCALE:
        for name in rock_names(model):
            raw["parameters"][name] = _scaled(raw["parameters"][name], value)
        return
    names = setting_parameters(key, model)
    if names is None:
        set_key(raw, key, value)
    elif not is_geometry_setting(key):
        (name,) = names
        raw["parameters"][name] = value
    else:
        table = raw.get("string", {})
        before = lumped_values(table, model)
        table, after = relumped(table, key, value, model)
        raw["string"] = table
        for name, lumped in before.items():
            if raw["parameters"].get(name) == lumped:
                raw["parameters"][name] = after[name]


def _check_axes(grid: Grid, model: Chain) -> None:
    """Refuse, before any cell is built, a grid axis that is no number of ``model``'s
    configuration (a law, a count of inertias), a categorical axis's value that is no choice,
    and two axes that set one parameter (``top.k_p`` and ``parameters.k_p``; ``rock.scale``
    and ``parameters.T_sb1.mean``), under each kind of top of a grid over kinds."""
    from ..tops import TOPS  # noqa: PLC0415

    _check_choices(grid)
    kinds = grid.values[grid.keys.index("top.kind")] if "top.kind" in grid.keys else ()
    models = [Chain(n=model.n, law=model.law, top=TOPS[k]) for k in kinds] or [model]
    for each in models:
        owner: dict[str, str] = {}
        for key in grid.keys:
            try:
                names = _owned(key, each)
            except ConfigError:
                if kinds:  # not a setting of this kind: its cells refuse it, naming the cell
                    continue
                raise
            for name in names:
                if name in owner:
                    raise ConfigError(
                        "grid",
                        f"{owner[name]} and {key} both set the parameter {name}: give one of them",
                    )
                owner[name] = key


def _check_choices(grid: Grid) -> None:
    """Refuse a categorical axis's value that is no choice of its setting."""
    from ..tops import TOPS  # noqa: PLC0415

    choices = {"top.kind": tuple(TOPS), "top.tune": (*TUNINGS, NO_TUNING)}
    for key, values in zip(grid.keys, grid.values, strict=True):
        for value in values if key in CATEGORICAL else ():
            if value not in choices[key]:
                allowed = ", ".join(choices[key])
                raise ConfigError("grid", f"{key}: {value!r} is not allowed; allowed: {allowed}")


def _owned(key: str, model: Chain) -> tuple[str, ...]:
    """The parameters that the grid axis ``key`` sets by itself (none for a geometry
    section's value, which sets the string's through the lumping)."""
    if key == ROCK_SCALE:
        return rock_names(model)
    names = setting_parameters(key, model)
    if names is None:
        parts = key.split(".")
        return (parts[1],) if parts[0] == "parameters" and len(parts) > 1 else ()
    return names if len(names) == 1 else ()


def rock_names(model: Chain) -> tuple[str, ...]:
    """The parameters of the rock's layers that ``rock.scale`` scales: both layers' quantities
    of the model's law (``T_cb1``, ``T_cb2``, ``T_sb1``, ``T_sb2``; a WOB law's ``WOB1``,
    ``WOB2``)."""
    return tuple(f"{q}{layer}" for q in model.law.layer for layer in (1, 2))


def _scaled(value: Any, factor: float) -> Any:
    """A parameter's raw value (a number, or a ``truncnorm`` or ``uniform`` table) for ``factor``
    times the quantity: the distribution of ``factor X``."""
    if not isinstance(value, dict):
        return factor * value
    table = dict(value)
    for name in ("mean", "std"):
        if name in table:
            table[name] = factor * table[name]
    if "support" in table:
        table["support"] = [factor * bound for bound in table["support"]]
    return table


def _check_cell_axes(cell: Any, axes: dict[str, float | str]) -> None:
    """Refuse a cell that does not run its axes' values: a kind or tuning it did not take, or
    a parameter the axis set that something later replaced (a tuning sets the gains it chose
    in place of any given: a grid over ``top.k_p`` under ``tune = "impedance"`` would run the
    tuned gain in every cell)."""
    for key, value in axes.items():
        if key == "top.kind":
            ran = cell.model.top.kind
        elif key == "top.tune":
            ran = cell.tuning or NO_TUNING
            if value == NO_TUNING and ran == NO_TUNING:
                continue
        else:
            names = setting_parameters(key, cell.model)
            if names is None:
                parts = key.split(".")
                names = (parts[1],) if parts[0] == "parameters" and len(parts) == 2 else ()
            if len(names) != 1 or is_geometry_setting(key) or isinstance(value, str):
                continue
            parameter = cell.parameters[names[0]]
            ran = getattr(parameter, "value", None)
            if names[0] in cell.tuned_gains:
                raise ConfigError(
                    "grid",
                    f"{key} cannot be swept: the tuning {cell.tuning!r} sets "
                    f"{names[0]} in its place (give top.tune = {NO_TUNING!r} to sweep it)",
                )
        if ran != value:
            raise ConfigError("grid", f"{key}={value} is not what the cell runs ({key}={ran})")

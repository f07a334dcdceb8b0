"""A sweep's grid axes against its configuration: where an axis's value lands in a cell's raw
form (a model section's setting sets its parameter; a geometry section's value is lumped again),
and axes that would set one parameter twice."""

from __future__ import annotations

from typing import Any

from ..design import Grid
from ..errors import ConfigError
from ..models.chain import Chain
from ..models.sections import is_geometry_setting, lumped_values, relumped, setting_parameters
from .overrides import set_key


def _set_axis(raw: dict[str, Any], key: str, value: float, model: Chain) -> None:
    """Set the grid axis ``key`` to ``value`` in the raw form (:meth:`Config.to_dict`) of a
    configuration of ``model``, whose model sections' values are all in ``[parameters]``: a
    model section's setting (``top.k_p``, ``string.k[1]``) sets the parameter it gives its
    value (:func:`~drillmc.models.sections.setting_parameters`); a geometry section's value
    sets the section and every string parameter that the lumping gave its value (those the
    configuration's ``[parameters]`` overrides keep theirs)."""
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
    configuration (a kind, a law, a count of inertias) and two axes that set one parameter
    (``top.k_p`` and ``parameters.k_p``)."""
    owner: dict[str, str] = {}
    for key in grid.keys:
        names = setting_parameters(key, model)
        if names is None:
            parts = key.split(".")
            names = (parts[1],) if parts[0] == "parameters" and len(parts) > 1 else ()
        for name in names if len(names) == 1 else ():
            if name in owner:
                raise ConfigError(
                    "grid",
                    f"{owner[name]} and {key} both set the parameter {name}: give one of them",
                )
            owner[name] = key

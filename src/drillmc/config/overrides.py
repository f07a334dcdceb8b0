"""Overrides: a ``KEY=VALUE`` of :func:`~drillmc.config.load_config`'s ``overrides`` read
(keyed ``overrides`` in the errors: ``drillmc run --set``), and a dotted key set in a raw
configuration (reaching into a parameter's table)."""

from __future__ import annotations

import copy
import tomllib
from typing import Any

from ..errors import ConfigError
from .defaults import DEFAULTS, OWN_SECTIONS
from .parameters import parameter_defaults
from .values import _list, _section, _short, _short_key


def parse_override(item: str) -> tuple[str, Any]:
    """Split ``"KEY=VALUE"``; the value is read as TOML, falling back to a bare string."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(
            "overrides", f"{_short(item)} is not KEY=VALUE (e.g. parameters.c_b=0.003)"
        )
    text = text.strip()
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    except RecursionError:
        raise ConfigError(
            "overrides", f"{_short(key)}: the value nests tables or arrays too deeply to be read"
        ) from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise ConfigError("overrides", f"{_short(key)}: the value cannot be read: {exc}") from None
    return key, value


def set_key(raw: dict[str, Any], key: str, value: Any) -> None:
    """Set a dotted key in a raw configuration, reaching into parameter tables."""
    parts = key.split(".")
    if parts[0] not in DEFAULTS and parts[0] not in OWN_SECTIONS:
        raise ConfigError(
            _short_key(key),
            f"unknown section {_short(parts[0])}; allowed: {_list((*DEFAULTS, *OWN_SECTIONS))}",
        )
    if len(parts) == 1:
        raise ConfigError(
            _short_key(key), "name a key inside the section, e.g. simulation.dt=0.0025"
        )
    section = _section(raw, parts[0])
    if parts[0] == "parameters" and len(parts) > 2:
        name = parts[1]
        defaults = parameter_defaults(raw)
        if name not in defaults:
            raise ConfigError(
                _short_key(".".join(parts[:2])),
                f"unknown parameter; allowed: {_list(defaults)}",
            )
        current = section.get(name, copy.deepcopy(defaults[name]))
        if not isinstance(current, dict):
            raise ConfigError(
                _short_key(key),
                f"parameters.{name} is the fixed number {_short(current)}, not a table; set it to "
                f'a table first, e.g. parameters.{name}={{distribution="uniform", '
                "support=[lo, hi]}",
            )
        table = current
        for part in parts[2:-1]:
            table = table.setdefault(part, {})
            if not isinstance(table, dict):
                raise ConfigError(_short_key(key), "reaches into a value that is not a table")
        table[parts[-1]] = value
        section[name] = current
        return
    if parts[:2] == ["top", "kinds"] and len(parts) == 4:  # a kind's own: top.kinds.KIND.KEY
        kinds = section.setdefault("kinds", {})
        table = kinds.setdefault(parts[2], {}) if isinstance(kinds, dict) else None
        if not isinstance(table, dict):
            raise ConfigError(_short_key(key), "reaches into a value that is not a table")
        table[parts[3]] = value
        return
    if len(parts) > 2:
        raise ConfigError(_short_key(key), f"section {parts[0]!r} has no nested tables")
    section[parts[1]] = value

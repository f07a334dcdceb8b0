"""A user's values, each checked to be what its setting takes (a number, a positive number, a
whole number, a seed, a boolean, one of some choices, a SHA-256), and shown abbreviated in the
messages that refuse them.

Every check raises :class:`~drillmc.errors.ConfigError` keyed by the setting it is given, in one
line: a value is echoed through :func:`_short`, so that one too long or too deep to print is
abbreviated, and :func:`_check_nesting` refuses a configuration nested deeper than any setting
before anything recurses over it.
"""

from __future__ import annotations

import math
import re
import reprlib
from typing import Any

from ..errors import ConfigError
from .defaults import MAX_NESTING, MAX_SEED


def _section(raw: dict[str, Any], name: str) -> dict[str, Any]:
    section = raw.setdefault(name, {})
    if not isinstance(section, dict):
        raise ConfigError(name, "expected a table")
    return section


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _number(key: str, value: Any) -> float:
    if not _is_number(value):
        raise ConfigError(key, f"expected a number, got {_describe(value)}")
    try:
        value = float(value)
    except OverflowError:
        raise ConfigError(key, f"{_short(value)} is too large for a number") from None
    if not math.isfinite(value):
        raise ConfigError(key, f"{value} is not a finite number")
    return value


def _positive(key: str, value: Any) -> float:
    number = _number(key, value)
    if number <= 0:
        raise ConfigError(key, f"{number} is not positive; need a value > 0")
    return number


def _integer(key: str, value: Any) -> int:
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not isinstance(value, int) or isinstance(value, bool):
        raise ConfigError(key, f"expected a whole number, got {_describe(value)}")
    return value


def check_seed(key: str, value: Any) -> int:
    """A seed, checked: a whole number from 0 to :data:`MAX_SEED` (2**64 - 1), the one range of
    every seeded command (``key`` names the setting or option in the error).

    Raises
    ------
    ConfigError
        Not a whole number, or outside the range.
    """
    seed = _integer(key, value)
    if not 0 <= seed <= MAX_SEED:
        raise ConfigError(
            key,
            f"{_short(seed)} is not allowed; a seed is a whole number from 0 "
            f"to 2**64 - 1 = {MAX_SEED}",
        )
    return seed


def _positive_int(key: str, value: Any, largest: int) -> int:
    number = _integer(key, value)
    if not 1 <= number <= largest:
        raise ConfigError(
            key, f"{_short(number)} is not allowed; need a whole number in [1, {largest:,}]"
        )
    return number


def _boolean(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(key, f"{_short(value)} is not allowed; need true or false")
    return value


def _choice(key: str, value: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ConfigError(key, f"{_short(value)} is not allowed; choose one of {_list(allowed)}")
    return value


def _is_multiple(a: float, b: float) -> bool:
    ratio = a / b
    return round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)


def _describe(value: Any) -> str:
    if isinstance(value, str):
        return f"the string {_short(value)}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return _short(value)


_REPR = reprlib.Repr()
_REPR.maxlevel = 2
_REPR.maxdict = _REPR.maxlist = _REPR.maxtuple = _REPR.maxset = 4
_REPR.maxstring = _REPR.maxother = 60
_REPR.maxlong = 40


def _short(value: Any) -> str:
    """A user's value for a message: its ``repr``, abbreviated (``...``) if long or deep."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        sign = "-" if value < 0 else ""
        return f"{sign}an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits"
    try:
        return _REPR.repr(value)
    except (ValueError, RecursionError):  # e.g. an integer too long to print, inside a list
        return {dict: "a table", list: "an array"}.get(type(value), "a value")


def _short_key(key: Any) -> str:
    """A user's key for a message: as it is if short, abbreviated if not."""
    return key if isinstance(key, str) and len(key) <= 60 else _short(key)


def _check_nesting(raw: dict[str, Any]) -> None:
    """Refuse tables or arrays nested deeper than :data:`MAX_NESTING` below the root, walking
    them without recursion, before anything recurses over them (``copy.deepcopy``)."""
    stack: list[tuple[Any, str, int]] = [(raw, "", 0)]
    while stack:
        item, where, depth = stack.pop()
        if isinstance(item, dict):
            children = [(v, f"{where}.{k}" if where else str(k)) for k, v in item.items()]
        elif isinstance(item, list):
            children = [(v, where) for v in item]
        else:
            continue
        if depth >= MAX_NESTING:
            raise ConfigError(
                _short_key(where or "config"),
                f"tables or arrays nested more than {MAX_NESTING} deep; a configuration nests "
                "three (section, parameter table, array)",
            )
        stack.extend((child, path, depth + 1) for child, path in children)


def _list(items: Any) -> str:
    return ", ".join(str(i) for i in items)


def _digest(key: str, value: Any) -> str:
    """A ``sha256`` setting: ``""`` or 64 hexadecimal digits (returned in lower case)."""
    if not isinstance(value, str) or (value and not re.fullmatch(r"[0-9a-fA-F]{64}", value)):
        raise ConfigError(
            key, f'{_short(value)} is not a SHA-256 (64 hexadecimal digits), nor "" (none)'
        )
    return value.lower()


def _changed(key: str, file: str, found: str, expected: str) -> ConfigError:
    return ConfigError(
        key,
        f"{_short(file)} has the SHA-256 {found[:16]}..., not the "
        f"{expected[:16]}... the configuration names: the file changed since "
        f'(give {key} = "" to take it as it is now)',
    )

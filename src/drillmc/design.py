"""A study's design: how the rows of a sweep's or a sensitivity study's parameter matrix are laid
out, so that the whole study is one ensemble.

A plain run's rows are ``n`` samples of the configured distributions. A study is one ensemble
too (one parameter matrix, one file, one ``--resume``, one ``--scheduler``); its configuration
carries its design in a ``[study]`` table, so that the matrix is rebuilt from the configuration
and the seed alone, as a plain run's is (``drillmc verify`` checks it that way):

- :class:`Grid` (``drillmc sweep``): cell ``c`` of a grid of settings is rows ``c N .. (c + 1)
  N - 1``, the cells in C order over the keys (the last key varies fastest). Every cell is drawn
  from the same seed: **common random numbers**, so cell ``c`` equals ``drillmc run --set
  KEY=V_c --samples N`` sample for sample::

      [study]
      kind = "sweep"
      keys = ["parameters.Omega", "parameters.T_sb1.mean"]
      values = [[5.0, 10.0, 20.0], [5.5, 6.0]]

- :class:`Saltelli` (``drillmc sensitivity``): the ``n (d + 2)`` rows Saltelli's estimator of
  the first-order and total Sobol indices asks for, ``A``, ``B``, then ``AB_1 .. AB_d`` (``A``
  with the column of parameter ``i`` from ``B``), ``n`` rows each, over the ``d`` random
  parameters::

      [study]
      kind = "sensitivity"
      base_samples = 256
      parameters = ["T_cb1", "T_cb2", "T_sb1", "T_sb2", "t1", "t2"]

``simulation.n_samples`` is always the matrix's row count. This module is the designs as data
and the parsing of ``--grid KEY=SPEC``; :mod:`drillmc.config` validates a design against the
configuration, :mod:`drillmc.sampling` builds its rows, :mod:`drillmc.sweep` and
:mod:`drillmc.sensitivity` reduce its summaries.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from .errors import ConfigError
from .settings import CATEGORICAL

#: Settings a grid cannot sweep, and why.
UNSWEEPABLE = {
    "simulation.n_samples": "is the samples per cell ({samples})",
    "simulation.seed": "is the study's seed: every cell uses it (common random numbers)",
    "simulation.sampler": "is not a number",
    "transition.shape": "is not a number",
    "transition.step_at": "is not a number",
}
#: The sections whose settings are parameters' values: a grid axis in one of them is a column
#: of the parameter matrix, and the whole grid one call of the kernel.
PARAMETER_SECTIONS = ("parameters", "string", "top", "bit", "rock")
#: A grid's scale on the rock (``--grid rock.scale=0.8:1.2:9``): both layers' torques of the
#: configuration's distributions (``T_sb``, ``T_cb``; a WOB law's ``WOB``) times each value, as
#: the distribution of ``s X`` (a ``truncnorm``'s mean, std and support scaled; a grid axis
#: only, not a setting of a run).
ROCK_SCALE = "rock.scale"
#: Settings whose value may be ``inf`` (a torque limit's "no limit", config.UNBOUNDED), in a
#: comma list or a stored design.
UNBOUNDED_KEYS = ("parameters.T_max", "top.limit")
#: A kind of top (:data:`drillmc.settings.CATEGORICAL`) changes the model (its parameters and
#: equations), so a grid over it integrates each kind's cells apart, on the same rock samples.
#: Categorical settings that change how a cell is integrated (its model), not only its rows.
MODEL_KEYS = ("top.kind",)
#: Most cells a grid may have: each is a configuration, validated (about 0.1 ms) whenever the
#: map's file is opened, and sampled once (about 0.2 ms): 10^5 cells cost about 30 s of that.
MAX_CELLS = 10**5


@dataclass(frozen=True)
class Grid:
    """A grid of settings (``drillmc sweep``): every combination of ``values`` of ``keys``.

    Attributes
    ----------
    keys
        Dotted settings (``parameters.Omega``, ``parameters.T_sb1.mean``, ``simulation.dt``),
        in the order of the grid's axes.
    values
        Each key's values, in order (numbers; ``int`` where the setting is a whole number;
        names for a :data:`CATEGORICAL` setting).
    """

    keys: tuple[str, ...]
    values: tuple[tuple[float | str, ...], ...]

    kind = "sweep"

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.values)

    @property
    def n_cells(self) -> int:
        return math.prod(self.shape)

    @property
    def dims(self) -> tuple[str, ...]:
        """The axes' names: each key without its section, dots as underscores."""
        return tuple(dim_name(k) for k in self.keys)

    @property
    def numerics_keys(self) -> tuple[str, ...]:
        """The keys outside the sections that give parameters their values (``parameters``
        and the model's ``string``, ``top`` and ``bit``): they change how a cell is integrated,
        not its parameter rows; and a kind of top (:data:`MODEL_KEYS`), which changes its model."""
        return tuple(
            k for k in self.keys if k.split(".")[0] not in PARAMETER_SECTIONS or k in MODEL_KEYS
        )

    def cell(self, c: int) -> tuple[float | str, ...]:
        """The values of the keys in cell ``c`` (C order: the last key varies fastest)."""
        out = []
        for values in reversed(self.values):
            c, i = divmod(c, len(values))
            out.append(values[i])
        return tuple(reversed(out))

    def describe(self, c: int) -> str:
        return ", ".join(f"{k}={v}" for k, v in zip(self.keys, self.cell(c), strict=True))

    def rows(self, samples: int) -> int:
        """The matrix's rows for ``samples`` per cell."""
        return self.n_cells * samples

    def to_table(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "keys": list(self.keys),
            "values": [list(v) for v in self.values],
        }


@dataclass(frozen=True)
class Saltelli:
    """The rows of Saltelli's estimator of Sobol indices (``drillmc sensitivity``).

    Attributes
    ----------
    base_samples
        ``n``, the rows of each of ``A``, ``B`` and every ``AB_i``; a power of 2 (the balance
        of the Sobol points ``A`` and ``B`` are drawn from).
    names
        The ``d`` random parameters, in matrix-column order: ``AB_i`` is for ``names[i]``.
    """

    base_samples: int
    names: tuple[str, ...]

    kind = "sensitivity"

    @property
    def d(self) -> int:
        return len(self.names)

    def rows(self, samples: int | None = None) -> int:
        """The matrix's rows, ``n (d + 2)``."""
        return self.base_samples * (self.d + 2)

    def to_table(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "base_samples": self.base_samples,
            "parameters": list(self.names),
        }


Study = Grid | Saltelli


def dim_name(key: str) -> str:
    """``parameters.T_sb1.mean`` -> ``T_sb1_mean``; ``simulation.dt`` -> ``dt``; ``top.k_p``
    -> ``k_p``; a list entry ``string.k[1]`` -> ``k_2`` (the parameter of a string of several
    inertias); ``string.sections[0].length`` -> ``sections_0_length``."""
    name = key.split(".", 1)[-1]
    item = re.fullmatch(r"(J|k|c|d)\[(\d+)\]", name)
    if key.startswith("string.") and item is not None:
        return f"{item[1]}_{int(item[2]) + 1}"
    return re.sub(r"\[(\d+)\]", r"_\1", name).replace(".", "_")


def parse_grid(item: str) -> tuple[str, tuple[float | str, ...]]:
    """One ``KEY=SPEC`` of a grid (``drillmc sweep --grid``): SPEC is ``START:STOP:N``
    (``numpy.linspace``, both ends included), ``log:START:STOP:N`` (``numpy.geomspace``) or a
    comma list of numbers; for a :data:`CATEGORICAL` key, a comma list of names (each checked
    against the configuration, as any value of a cell is).

    Raises
    ------
    ConfigError
        Keyed ``grid``: the item is malformed, a number is not one, ``N`` is not a whole
        number from 1 to :data:`MAX_CELLS` in ASCII digits, or values repeat.
    """
    return _axis(item).build()


def parse_grids(items: list[str] | tuple[str, ...]) -> Grid:
    """The grid of ``KEY=SPEC`` items (:func:`parse_grid`), in their order: every item parsed
    and its count of values checked, and their product against :data:`MAX_CELLS`, before any
    value is built.

    Raises
    ------
    ConfigError
        As :func:`parse_grid` and :func:`grid`.
    """
    axes = [_axis(item) for item in items]
    _check_cells([axis.count for axis in axes])
    return grid([axis.build() for axis in axes])


@dataclass(frozen=True)
class _Axis:
    """A parsed ``KEY=SPEC`` item whose values are not built yet: its key and how many."""

    key: str
    count: int
    spec: str
    spaced: tuple[float, float, bool] | None  # (START, STOP, log), or None: a comma list

    def build(self) -> tuple[str, tuple[float | str, ...]]:
        if self.key in CATEGORICAL:
            names = self.spec.split(",")
            values: tuple[float | str, ...] = tuple(_name(self.key, v) for v in names)
        elif self.spaced is None:
            unbounded = self.key in UNBOUNDED_KEYS
            values = tuple(
                _number(self.key, v, whole=True, unbounded=unbounded) for v in self.spec.split(",")
            )
        else:
            values = _spaced(*self.spaced[:2], self.count, self.spaced[2])
        _check_distinct(self.key, values)
        return self.key, values


def _axis(item: str) -> _Axis:
    key, sep, spec = item.partition("=")
    key, spec = key.strip(), spec.strip()
    if not sep or not key or not spec:
        raise ConfigError(
            "grid", f"{_shown(item)} is not KEY=SPEC (e.g. parameters.Omega=5:25:11)"
        )
    _check_key(key)
    if key in CATEGORICAL:
        return _Axis(key, spec.count(",") + 1, spec, None)
    parts = spec.split(":")
    log = parts[0].strip() == "log"
    if log:
        parts = parts[1:]
    if len(parts) == 3:
        start, stop = (_number(key, p) for p in parts[:2])
        count = _count(key, parts[2])
        if log and not (start > 0 and stop > 0):
            raise ConfigError("grid", f"{key}: log:START:STOP:N needs START and STOP > 0")
        return _Axis(key, count, spec, (start, stop, log))
    if log or len(parts) != 1:
        raise ConfigError(
            "grid",
            f"{key}: {_shown(spec)} is not START:STOP:N, log:START:STOP:N or a comma list",
        )
    count = spec.count(",") + 1
    if count > MAX_CELLS:
        raise ConfigError(
            "grid",
            f"{key}: {count:,} values are more than the {MAX_CELLS:,} cells a grid may have",
        )
    return _Axis(key, count, spec, None)


def _shown(text: str) -> str:
    """A user's text for a message: its ``repr``, cut short if long."""
    return repr(text if len(text) <= 60 else text[:57] + "...")


def _check_key(key: str) -> None:
    if key in UNSWEEPABLE:
        raise ConfigError(
            "grid", f"{key} cannot be swept: it {UNSWEEPABLE[key]}", refers=("samples",)
        )
    if key.split(".")[0] == "rock" and key != ROCK_SCALE:
        raise ConfigError("grid", f"{key} is no grid axis; the rock's is {ROCK_SCALE}")
    if key.split(".")[0] == "output":
        raise ConfigError("grid", f"{key} cannot be swept: output settings are not the model's")
    if key.split(".")[0] == "sensors":
        raise ConfigError(
            "grid",
            f"{key} cannot be swept: a sensor changes no run, only what "
            "a calibration compares with a record (drillmc calibrate fits it)",
        )


def _name(key: str, text: str) -> str:
    """A name of a :data:`CATEGORICAL` axis's comma list (which names exist, the configuration
    says: a kind of top the registry has)."""
    text = text.strip()
    if not text.isidentifier():
        raise ConfigError("grid", f"{key}: {_shown(text)} is not a name (letters, digits and _)")
    return text


def _check_distinct(key: str, values: tuple[float | str, ...]) -> None:
    if len(set(values)) != len(values):
        raise ConfigError("grid", f"{key}: the values {list(values)} repeat one")


def _spaced(start: float, stop: float, count: int, log: bool) -> tuple[float, ...]:
    import numpy as np  # noqa: PLC0415

    points = np.geomspace(start, stop, count) if log else np.linspace(start, stop, count)
    return tuple(float(v) for v in points)


def _number(key: str, text: str, *, whole: bool = False, unbounded: bool = False) -> float:
    """A number of a ``KEY=SPEC`` item; ``inf`` only if ``unbounded`` (:data:`UNBOUNDED_KEYS`)."""
    text = text.strip()
    try:
        value = int(text) if whole and text.lstrip("+-").isdigit() else float(text)
    except ValueError:
        raise ConfigError("grid", f"{key}: {text!r} is not a number") from None
    if not math.isfinite(value) and not (unbounded and value == math.inf):
        raise ConfigError("grid", f"{key}: {text!r} is not a finite number")
    return value


def _count(key: str, text: str) -> int:
    """``N`` of ``START:STOP:N``: ASCII decimal digits, 1 to :data:`MAX_CELLS` (checked on the
    text, before any value is made: ``1:2:10000000000`` would build 80 GB of them)."""
    text = text.strip()
    if not (text.isascii() and text.isdigit()) or not text.strip("0"):
        raise ConfigError(
            "grid", f"{key}: N = {_shown(text)} is not a whole number >= 1 (decimal digits 0-9)"
        )
    digits = text.lstrip("0")
    if len(digits) > len(str(MAX_CELLS)) or int(digits) > MAX_CELLS:
        shown = f"{int(digits):,}" if len(digits) <= 30 else f"a number of {len(digits)} digits"
        raise ConfigError(
            "grid", f"{key}: N = {shown} is more than the {MAX_CELLS:,} cells a grid may have"
        )
    return int(digits)


def grid(items: list[tuple[str, tuple[float | str, ...]]]) -> Grid:
    """The grid of parsed ``KEY=SPEC`` items, in their order.

    Raises
    ------
    ConfigError
        No item, a key given twice, two keys of one dimension name, or too many cells.
    """
    if not items:
        raise ConfigError("grid", "give at least one KEY=SPEC")
    keys = tuple(k for k, _ in items)
    names = [dim_name(k) for k in keys]
    for i, key in enumerate(keys):
        if keys.index(key) != i:
            raise ConfigError("grid", f"{key} is given twice")
        if names.index(names[i]) != i:
            raise ConfigError(
                "grid",
                f"{key} and {keys[names.index(names[i])]} both name the axis {names[i]!r}",
            )
    _check_cells([len(v) for _, v in items])
    return Grid(keys, tuple(v for _, v in items))


def _check_cells(counts: list[int]) -> None:
    """Refuse a grid of more than :data:`MAX_CELLS` cells, the product of its axes' counts."""
    cells = math.prod(counts)
    if cells > MAX_CELLS:
        shape = " x ".join(f"{n:,}" for n in counts)
        raise ConfigError("grid", f"{shape} = {cells:,} cells; at most {MAX_CELLS:,} are allowed")


def from_table(table: Any) -> Study:
    """A design from a configuration's ``[study]`` table (checked for form; the configuration
    checks it against itself).

    Raises
    ------
    ConfigError
        Keyed by the ``study.*`` setting that is wrong.
    """
    if not isinstance(table, dict):
        raise ConfigError("study", "expected a table")
    kind = table.get("kind")
    allowed = {
        "sweep": ("kind", "keys", "values"),
        "sensitivity": ("kind", "base_samples", "parameters"),
    }
    if kind not in allowed:
        raise ConfigError("study.kind", f"{kind!r} is not allowed; choose sweep or sensitivity")
    for key in table:
        if key not in allowed[kind]:
            raise ConfigError(
                f"study.{key}", f"unknown key for a {kind}; allowed: {', '.join(allowed[kind])}"
            )
    for key in allowed[kind]:
        if key not in table:
            raise ConfigError(f"study.{key}", f"missing; a {kind} needs it")
    if kind == "sensitivity":
        n, names = table["base_samples"], table["parameters"]
        if not isinstance(n, int) or isinstance(n, bool) or n < 2 or n & (n - 1):
            raise ConfigError("study.base_samples", f"{n!r} is not a power of 2 >= 2")
        if not isinstance(names, list) or not all(isinstance(x, str) for x in names):
            raise ConfigError("study.parameters", "expected a list of parameter names")
        return Saltelli(n, tuple(names))
    keys, values = table["keys"], table["values"]
    if not isinstance(keys, list) or not all(isinstance(k, str) for k in keys):
        raise ConfigError("study.keys", "expected a list of dotted settings")
    if (
        not isinstance(values, list)
        or len(values) != len(keys)
        or not all(isinstance(v, list) and v for v in values)
    ):
        raise ConfigError("study.values", "expected one non-empty list of numbers per key")
    items = []
    for key, vals in zip(keys, values, strict=True):
        if key in CATEGORICAL:
            if not all(isinstance(v, str) and v.isidentifier() for v in vals):
                raise ConfigError("study.values", f"{key}: expected names")
        elif not all(
            isinstance(v, int | float)
            and not isinstance(v, bool)
            and (math.isfinite(v) or (key in UNBOUNDED_KEYS and v == math.inf))
            for v in vals
        ):
            raise ConfigError("study.values", f"{key}: expected finite numbers")
        _check_key(key)
        _check_distinct(key, tuple(vals))
        items.append((key, tuple(vals)))
    return grid(items)

"""Configuration: the TOML file, command-line overrides and the parameter table, validated.

A configuration is read into plain nested dictionaries, overridden (``--set``, ``--samples``,
``--seed``, ``--parameters``, ``--deterministic``), and only then validated into a frozen
:class:`Config`. Every key has the paper's value as its default (docs/spec.md section 4), so a
user's file lists only what it changes. Every error names the setting by its dotted key path.

Whatever a user gives is refused in one line rather than a traceback or a hang: a path that is not
a regular file (a FIFO, a device, a directory) is never read, a value nested deeper than any
setting is refused before anything walks it, and values echoed in a message are abbreviated.

Every path a configuration can name (:data:`PATH_KEYS`: the ``file`` of a parameter table in
any section, and ``drive.top_speed``) follows one rule (:mod:`drillmc.datafile`): given on the
command line (``--parameters``, ``--set``) it is relative to the working directory, written in a
file to that file's directory. It is made absolute once, where it enters; the file is read
once, and the configuration keeps its resolved absolute path and the SHA-256 of the bytes
read (``sha256``, checked against the file when a configuration gives it). A configuration built
from files is read back from its stored form, as a result's reader would, before it is returned
(:func:`config_from_dict`), so that no run can write a result its own reader refuses.
"""

from __future__ import annotations

import copy
import json
import math
import re
import reprlib
import sys
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np

from . import datafile, design, settings
from .design import Grid, Saltelli, Study
from .errors import ConfigError
from .measurement import SPEED_UNITS, read_signals
from .models.chain import PAPER, Chain
from .models.sections import (
    is_geometry_setting,
    lumped_values,
    read_sections,
    relumped,
    setting_parameters,
)

# The parameters' names (in the matrix's column order), UDUNITS units and long names live in
# drillmc.schema; they are re-exported here, where most of the package has imported them from.
from .schema import PARAMETER_LONG_NAMES as PARAMETER_LONG_NAMES
from .schema import PARAMETER_NAMES as PARAMETER_NAMES
from .schema import PARAMETER_UNITS as PARAMETER_UNITS
from .sensors import Sensors
from .sensors import from_table as sensors_from_table


def _truncnorm(mean: float, std: float, lo: float, hi: float) -> dict[str, Any]:
    return {"distribution": "truncnorm", "mean": mean, "std": std, "support": [lo, hi]}


#: The paper's configuration (docs/spec.md section 4), T_cb1's support corrected to [2.4, 3.6].
DEFAULTS: dict[str, dict[str, Any]] = {
    "parameters": {
        "J_b": 0.0318,
        "c": 1e-4,
        "c_b": 0.03,
        "k": 0.073,
        "D_v": 1e-6,
        "gamma_b": 0.9,
        "Omega": 20.0,
        "T_cb1": _truncnorm(3.0, 0.15, 2.4, 3.6),
        "T_cb2": _truncnorm(5.0, 0.25, 4.0, 6.0),
        "T_sb1": _truncnorm(6.0, 0.30, 4.8, 7.2),
        "T_sb2": _truncnorm(8.0, 0.40, 6.4, 9.6),
        "t1": _truncnorm(30.0, 1.5, 24.0, 36.0),
        "t2": _truncnorm(70.0, 3.5, 56.0, 84.0),
    },
}
# Every other section's defaults, as drillmc.settings declares them (sha256: the record's digest,
# written by drillmc when it reads the record).
DEFAULTS |= settings.defaults()
#: The model's sections (drillmc.models.sections): the string, the top and the bit.
MODEL_SECTIONS = ("string", "top", "bit")
#: What a record's channels report of the model (drillmc.sensors): read by the calibration only.
SENSORS_SECTION = "sensors"
#: Every section a configuration may have besides the settings' (drillmc.settings).
OWN_SECTIONS = (*MODEL_SECTIONS, SENSORS_SECTION)
#: Parameters that may be fixed at ``inf`` (a torque limit: none).
UNBOUNDED = ("T_max",)

# Bounds that keep every count a machine integer (and a run from being unending by mistake).
MAX_SAMPLES = settings.MAX_SAMPLES
MAX_REFINE = settings.MAX_REFINE
MAX_CHUNK = settings.MAX_CHUNK
MAX_STEPS_PER_OUTPUT = 10**6
MAX_TIMES = 2**31
#: Largest seed of every seeded command (run, sweep, sensitivity, calibrate, reproduce and
#: ``simulation.seed``): seeds are 0 to 2**64 - 1, stored exactly (an HDF5 64-bit integer).
MAX_SEED = settings.MAX_SEED
#: Largest chunk of a trajectory [bytes], ``min(chunk_samples, n_samples) * min(chunk_times,
#: n_times) * itemsize``: a run holds five chunks' worth of buffers (two windows of two
#: trajectories, and the padding buffer), and HDF5 refuses chunks of 4 GiB or more.
MAX_CHUNK_BYTES = 256 * 2**20
#: Deepest nesting of tables and arrays below the root of a configuration; a valid one nests
#: three deep (section, parameter table, support array), so this only refuses nonsense, early.
MAX_NESTING = 8
#: Largest configuration file [bytes]; the paper's is 3 kB.
MAX_CONFIG_BYTES = 2**24
#: The settings that name a file: the ``file`` of each tabulated parameter, wherever it is given
#: (``[parameters]``, a ``[top]`` or ``[bit]`` setting, an entry of a ``[string]`` list), and the
#: measured drive.
PATH_KEYS = ("parameters.<name>.file", "top.<key>.file", "bit.<key>.file",
             "string.<J|k|c|d>[i].file", "drive.top_speed")  # fmt: skip

SHAPES = settings.SECTIONS["transition"]["shape"].choices
SAMPLERS = settings.SECTIONS["simulation"]["sampler"].choices
STEP_AT = settings.SECTIONS["transition"]["step_at"].choices
DTYPES = settings.SECTIONS["output"]["dtype"].choices
COMPRESSIONS = settings.SECTIONS["output"]["compression"].choices
SPEEDS = settings.SECTIONS["output"]["speeds"].choices

# Parameters that must be > 0, and those that must be >= 0 (physical signs).
_POSITIVE = ("J_b", "k")
_NON_NEGATIVE = ("c", "c_b", "D_v", "gamma_b", "T_cb1", "T_cb2", "T_sb1", "T_sb2")


# --------------------------------------------------------------------------------------------
# Parameter kinds
#
# Each kind answers for itself what the sampler and the checks ask of a parameter (its range, its
# centre, its inverse CDF, its TOML value), so that no caller asks which kind it is.


class ParameterKind(Protocol):
    """How one model parameter varies over the samples: what the sampler and the checks ask.

    :func:`~drillmc.sampling.parameter_matrix` builds a parameter's column as ``ppf(u)``, ``u``
    the column's own uniforms; the validation reads :attr:`bounds` and :attr:`sample_values`,
    ``--deterministic`` :meth:`centre`, and :meth:`Config.to_toml` :meth:`to_toml_value`.
    Values are in the parameter's own units (:data:`PARAMETER_UNITS`). :class:`Fixed`,
    :class:`TruncNormal`, :class:`Uniform` and :class:`Tabulated` are the configurable kinds.
    """

    @property
    def bounds(self) -> tuple[float, float]:
        """``(lo, hi)``: the smallest and the largest value a sample can take."""
        ...

    @property
    def is_random(self) -> bool:
        """Whether samples can take different values."""
        ...

    @property
    def sample_values(self) -> np.ndarray | None:
        """Each sample's value, when the configuration itself lists them (a parameter table),
        so that two such parameters are paired sample by sample; ``None`` otherwise."""
        ...

    def centre(self) -> float:
        """The one value ``--deterministic`` gives the parameter.

        Raises
        ------
        ConfigError
            Keyed ``--deterministic``, when the kind has no centre (a table).
        """
        ...

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The inverse CDF: each sample's value from its uniform ``u`` on [0, 1), float64."""
        ...

    def to_toml_value(self) -> Any:
        """The parameter as its value in the TOML file (a number or an inline table)."""
        ...


@dataclass(frozen=True)
class Fixed:
    """A parameter with one value in every sample."""

    value: float

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.value, self.value)

    is_random: ClassVar[bool] = False
    sample_values: ClassVar[None] = None  # drawn, not tabulated

    def centre(self) -> float:
        return self.value

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """``value`` for every sample; ``u`` gives only their number."""
        return np.full(np.shape(u), self.value)

    def to_toml_value(self) -> Any:
        return self.value


@dataclass(frozen=True)
class TruncNormal:
    """A normal distribution (``mean``, ``std``) truncated to ``[lo, hi]``."""

    distribution: ClassVar[str] = "truncnorm"
    fields: ClassVar[tuple[str, ...]] = ("distribution", "mean", "std", "support")

    mean: float
    std: float
    lo: float
    hi: float

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.lo, self.hi)

    is_random: ClassVar[bool] = True
    sample_values: ClassVar[None] = None  # drawn, not tabulated

    def centre(self) -> float:
        """The mean of the untruncated normal (the configured ``mean``)."""
        return self.mean

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The exact inverse CDF of the truncated normal, ``u`` on [0, 1).

        ``mean + std * ndtri(Phi(a) + (Phi(b) - Phi(a)) u)``, ``a, b`` the support in standard
        deviations from the mean, clipped to ``[a, b]`` against rounding; worked in the lower
        tail, where ``ndtr`` keeps its relative precision.
        """
        from scipy.special import ndtr, ndtri  # noqa: PLC0415  (0.14 s; not for `drillmc info`)

        a = (self.lo - self.mean) / self.std
        b = (self.hi - self.mean) / self.std
        # Flip a support that lies above the mean (a validated one contains its mean).
        flip = a > 0
        if flip:
            a, b = -b, -a
        lo_cdf, hi_cdf = ndtr(a), ndtr(b)
        z = ndtri(lo_cdf + (hi_cdf - lo_cdf) * u)
        z = np.clip(z, a, b)
        if flip:
            z = -z
        return self.mean + self.std * z

    def to_toml_value(self) -> Any:
        return _truncnorm(self.mean, self.std, self.lo, self.hi)


@dataclass(frozen=True)
class Uniform:
    """A uniform distribution on ``[lo, hi]``."""

    distribution: ClassVar[str] = "uniform"
    fields: ClassVar[tuple[str, ...]] = ("distribution", "support")

    lo: float
    hi: float

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.lo, self.hi)

    is_random: ClassVar[bool] = True
    sample_values: ClassVar[None] = None  # drawn, not tabulated

    def centre(self) -> float:
        """The midpoint of the support."""
        return 0.5 * (self.lo + self.hi)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """``lo + (hi - lo) u``."""
        return self.lo + (self.hi - self.lo) * u

    def to_toml_value(self) -> Any:
        return {"distribution": self.distribution, "support": [self.lo, self.hi]}


@dataclass(frozen=True, eq=False)
class Tabulated:
    """One value per sample, from a column of a CSV parameter table.

    ``values`` are read from the table once, when the configuration is first loaded; a result
    file stores them (``/parameters/<name>``) and is read back with them
    (:func:`config_from_dict`'s ``table_values``), so ``file`` (the table's resolved absolute
    path) and ``digest`` (the SHA-256 of its bytes as read, ``sha256`` in TOML) are only the
    table's provenance.
    """

    distribution: ClassVar[str] = "table"
    fields: ClassVar[tuple[str, ...]] = ("distribution", "file")
    #: Keys a table may give beside :attr:`fields`.
    optional: ClassVar[tuple[str, ...]] = ("sha256",)

    values: np.ndarray
    file: str
    digest: str = ""

    @property
    def bounds(self) -> tuple[float, float]:
        return (float(self.values.min()), float(self.values.max()))

    @property
    def is_random(self) -> bool:
        return True

    @property
    def sample_values(self) -> np.ndarray | None:
        return self.values

    def centre(self) -> float:
        raise ConfigError(
            "--deterministic", "cannot be combined with a parameter table (--parameters)"
        )

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The table's values in sample order (row ``i`` is sample ``i``), not drawn through
        ``u``, which gives only the number of samples: the table's rows."""
        if np.shape(u) != self.values.shape:
            raise ValueError(
                f"{np.shape(u)} uniforms asked of a table of {len(self.values)} rows; a "
                "tabulated run has one sample per row"
            )
        return self.values.copy()

    def to_toml_value(self) -> Any:
        return {"distribution": self.distribution, "file": self.file} | (
            {"sha256": self.digest} if self.digest else {}
        )

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Tabulated)
            and self.file == other.file
            and self.digest == other.digest
            and np.array_equal(self.values, other.values)
        )


@dataclass(frozen=True, eq=False)
class Drive:
    """A measured top-drive speed ``Omega(t)``, the same for every sample, interpolated
    linearly between its knots (``[drive] top_speed``).

    ``time`` and ``top_speed`` are read from the file once, when the configuration is first
    loaded: the knots that cover the run, on the run's clock (the record's time less
    ``start``); a result file stores them (``/drive/time``, ``/drive/top_speed``) and is read
    back with them (:func:`config_from_dict`'s ``drive_values``), so ``file`` is only the
    record's provenance, with ``digest``.
    """

    time: np.ndarray
    """Knot times on the run's clock [s], increasing, the first <= 0, the last >= t_end."""
    top_speed: np.ndarray
    """The top speed at the knots [rad/s]."""
    file: str
    """The record it was read from (CSV with ``time`` and ``top_speed``, or ``.mat``), its
    resolved absolute path."""
    start: float
    """The record's time at the run's ``t = 0`` [s]."""
    columns: tuple[tuple[str, str], ...] = ()
    """The record's names of ``time`` and ``top_speed``, where they differ."""
    speed_unit: str = "rad/s"
    """The record's unit of speed (``rad/s`` or ``rpm``)."""
    digest: str = ""
    """The SHA-256 of the record's bytes as read (``drive.sha256``; "": not known)."""
    wob: np.ndarray | None = None
    """The record's weight on bit at the knots [N] (``drive.wob``; ``None``: not read), the
    field law's WOB, piecewise linear between them (``/drive/wob`` of a result)."""

    def mean(self, t_end: float) -> float:
        """The mean top speed over ``[0, t_end]`` [rad/s] (the trapezoidal rule on the knots,
        exact for the interpolant)."""
        grid = np.union1d(self.time[(self.time > 0) & (self.time < t_end)], [0.0, t_end])
        speed = np.interp(grid, self.time, self.top_speed)
        return float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(grid)) / t_end)

    def to_toml_value(self) -> dict[str, Any]:
        return {"top_speed": self.file, "sha256": self.digest, "start": self.start,
                "columns": dict(self.columns), "speed_unit": self.speed_unit,
                "wob": self.wob is not None}  # fmt: skip

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Drive)
            and self.to_toml_value() == other.to_toml_value()
            and np.array_equal(self.time, other.time)
            and np.array_equal(self.top_speed, other.top_speed)
            and (self.wob is None) == (other.wob is None)
            and (self.wob is None or np.array_equal(self.wob, other.wob))
        )

    @property
    def knots(self) -> tuple[np.ndarray, ...]:
        """``(time, top_speed)``, and ``wob`` if read: what :func:`config_from_dict`'s
        ``drive_values`` takes back."""
        return (self.time, self.top_speed) if self.wob is None else (self.time, self.top_speed,
                                                                      self.wob)  # fmt: skip


#: The kinds a configuration can give a parameter; a number is :class:`Fixed`, a table names
#: one of the others by its ``distribution``.
Parameter = Fixed | TruncNormal | Uniform | Tabulated

#: The random kinds by their ``distribution`` key.
_DISTRIBUTIONS: dict[str, type[TruncNormal] | type[Uniform] | type[Tabulated]] = {
    kind.distribution: kind for kind in (TruncNormal, Uniform, Tabulated)
}


# --------------------------------------------------------------------------------------------
# The validated configuration


@dataclass(frozen=True)
class Config:
    """A validated configuration.

    Attributes
    ----------
    parameters
        Every model parameter by its paper name (:data:`PARAMETER_NAMES`), as its kind
        (:class:`Fixed`, :class:`TruncNormal`, :class:`Uniform` or :class:`Tabulated`; the
        sampler asks of it only :class:`ParameterKind`).
    shape, step_at
        The rock transition: ``"step"`` or ``"linear"``; where a step jumps.
    t_end, dt, output_dt
        Simulated time, integration step and output spacing [s].
    n_samples, seed
        Monte Carlo sample count and the seed of the parameter matrix.
    refine, refine_speed
        The integration step is cut in ``refine`` while ``|w| < refine_speed`` [rad/s].
    sampler
        ``"random"`` (pseudo-random, a stream per parameter) or ``"sobol"`` (scrambled Sobol
        points, one dimension per random parameter; quasi-Monte Carlo).
    dtype, compression, chunk_samples, chunk_times
        How trajectories are stored; ``chunk_samples`` is also the kernel's block size.
    fsync
        ``fsync`` each block before recording it, and the file and its directory at the rename,
        so that a power loss cannot leave a block recorded (or the output's name) before its
        data reached the disk; it forces every byte to the disk as it is written (about
        3 s for the paper's 800 MB here, as much as the run), so it is off by default. It is
        not part of a run's identity: ``--resume`` accepts either.
    trajectories
        Store the bit speed and torque on bit at every output time; ``False`` stores only the
        parameters and the per-sample summaries (a summary-only run, about 250 bytes a sample).
    study
        The design of a study's rows (:mod:`drillmc.design`): a sweep's grid or a sensitivity
        study's Saltelli matrices; ``None`` for a plain run. ``n_samples`` counts all its rows.
    drive
        A measured top-drive speed (:class:`Drive`) that replaces ``parameters.Omega``, which
        is then ignored; ``None``: the constant ``parameters.Omega``.
    initial_bit_speed, initial_twist
        The state at ``t = 0`` [rad/s], [rad], for a run that starts inside a record: by
        default at rest and untwisted (the start-up stick).
    initial_state
        ``drive.initial_state``: a chain's whole state vector at ``t = 0`` (twists, speeds, the
        top's rows), replacing the two above; ``()``: none.
    model
        The model (:class:`drillmc.models.chain.Chain`): the string, its top and its bit-rock
        law, from ``[string]``, ``[top]`` and ``[bit]``; by default the paper's. It names the
        parameters, in the parameter matrix's column order.
    speeds
        ``output.speeds``: ``"bit"``, or ``"all"`` (a chain stores every inertia's speed).
    geometry
        A string given as geometry sections: its ``[string]`` table as written (``sections``,
        ``bit_inertia``), kept so that a sweep can vary a section's value; ``None``: lists.
    sensors
        ``[sensors]``: what a record's channels report of the model (:mod:`drillmc.sensors`),
        read by a calibration; a run does not use them.
    """

    parameters: dict[str, Parameter]
    shape: str
    step_at: str
    t_end: float
    dt: float
    output_dt: float
    n_samples: int
    seed: int
    refine: int
    refine_speed: float
    dtype: str
    compression: str
    chunk_samples: int
    chunk_times: int
    fsync: bool = False
    trajectories: bool = True
    sampler: str = "random"
    study: Study | None = None
    drive: Drive | None = None
    initial_bit_speed: float = 0.0
    initial_twist: float = 0.0
    model: Chain = PAPER
    initial_state: tuple[float, ...] = ()
    speeds: str = "bit"
    geometry: dict[str, Any] | None = None
    sensors: Sensors = Sensors()

    @property
    def n_times(self) -> int:
        """Number of output times, 0 and ``t_end`` included."""
        return round(self.t_end / self.output_dt) + 1

    @property
    def steps_per_output(self) -> int:
        return round(self.output_dt / self.dt)

    @property
    def random_names(self) -> tuple[str, ...]:
        """The parameters whose samples can differ (drawn or tabulated)."""
        return tuple(n for n, p in self.parameters.items() if p.is_random)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The configuration as the nested dictionary its TOML text holds."""
        return {
            "parameters": {n: p.to_toml_value() for n, p in self.parameters.items()},
            "transition": {"shape": self.shape, "step_at": self.step_at},
            "simulation": {
                "t_end": self.t_end,
                "dt": self.dt,
                "output_dt": self.output_dt,
                "n_samples": self.n_samples,
                "seed": self.seed,
                "refine": self.refine,
                "refine_speed": self.refine_speed,
                "sampler": self.sampler,
            },
            "output": {
                "dtype": self.dtype,
                "compression": self.compression,
                "chunk_samples": self.chunk_samples,
                "chunk_times": self.chunk_times,
                "fsync": self.fsync,
                "trajectories": self.trajectories,
            } | ({"speeds": self.speeds} if self.speeds != DEFAULTS["output"]["speeds"] else {}),
        } | ({"drive": drive} if (drive := self._drive_table()) else {}) \
          | self._model_tables() \
          | ({SENSORS_SECTION: table} if (table := self.sensors.to_table()) else {}) \
          | ({"study": self.study.to_table()} if self.study is not None else {})

    def _model_tables(self) -> dict[str, Any]:
        """The model's sections, its structure only (its values are all in ``[parameters]``);
        none for the paper's model."""
        if self.model.paper:
            return {}
        string = {"n": self.model.n} | copy.deepcopy(self.geometry or {})
        return {"string": string, "top": {"kind": self.model.top.kind},
                "bit": {"law": self.model.law.name}}  # fmt: skip

    def _drive_table(self) -> dict[str, Any]:
        """The ``[drive]`` table, its default values left out (none at all: no table)."""
        table = self.drive.to_toml_value() if self.drive is not None else {}
        table |= {"initial_bit_speed": self.initial_bit_speed,
                  "initial_twist": self.initial_twist,
                  "initial_state": list(self.initial_state)}  # fmt: skip
        return {key: value for key, value in table.items() if value != DEFAULTS["drive"][key]}

    def to_toml(self) -> str:
        """The effective configuration as TOML text that :func:`load_config` reads back."""
        return dumps_toml(self.to_dict())

    def replace(self, **changes: Any) -> Config:
        """A copy with some attributes changed, validated again (a tabulated parameter keeps
        its values: its table is not read again)."""
        raw = self.to_dict()
        for name, value in changes.items():
            section = _SECTION_OF.get(name)
            if section is None:
                raise TypeError(f"Config has no attribute {name!r}")
            raw[section][name] = value
        listed = {n: p.sample_values for n, p in self.parameters.items()}
        tabulated = {n: values for n, values in listed.items() if values is not None}
        return _validate(raw, explicit_samples=True, table_values=tabulated,
                         drive_values=self.drive_values)  # fmt: skip

    @property
    def drive_values(self) -> tuple[np.ndarray, ...] | None:
        """The measured drive's knots as :func:`config_from_dict` takes them back (``None``:
        a constant drive): ``(time, top_speed)``, and the weight on bit (``drive.wob``)."""
        return None if self.drive is None else self.drive.knots

    @property
    def samples_per_cell(self) -> int:
        """A sweep's samples per cell (every other run: ``n_samples``)."""
        return self.n_samples // self.study.n_cells if isinstance(self.study, Grid) else \
            self.n_samples

    @cached_property
    def cells(self) -> tuple[Config, ...]:
        """A sweep's cells, each the plain run (``samples_per_cell`` samples, the same seed)
        of its settings, in the grid's C order; a plain run or a sensitivity study is its own
        one cell.

        Raises
        ------
        ConfigError
            A cell's settings are not a valid configuration (the message names the cell).
        """
        if not isinstance(self.study, Grid):
            return (self,)
        base = self.to_dict()
        del base["study"]
        base["simulation"]["n_samples"] = self.samples_per_cell
        cells = []
        for c in range(self.study.n_cells):
            raw = copy.deepcopy(base)
            for key, value in zip(self.study.keys, self.study.cell(c), strict=True):
                _set_axis(raw, key, value, self.model)
            try:
                cells.append(_validate(raw, explicit_samples=True,
                                       drive_values=self.drive_values))  # fmt: skip
            except ConfigError as exc:
                raise ConfigError(
                    exc.key, f"{exc.message} (in the grid cell {self.study.describe(c)})"
                ) from None
        return tuple(cells)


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


def with_study(config: Config, study: Study) -> Config:
    """``config`` (its ``n_samples`` the samples per cell, or ``n`` of a sensitivity study) as
    the one ensemble of ``study``, summary-only, validated.

    Raises
    ------
    ConfigError
        The study does not fit the configuration (the message names the setting or the cell).
    """
    if config.study is not None:
        raise ConfigError("study", "the configuration is a study already")
    raw = config.to_dict()
    raw["study"] = study.to_table()
    raw["simulation"]["n_samples"] = study.rows(config.n_samples)
    raw["output"]["trajectories"] = False
    return _validate(raw, explicit_samples=True, drive_values=config.drive_values)


_SECTION_OF = {
    key: section for section, table in DEFAULTS.items() if section != "parameters" for key in table
} | {"speeds": "output"}


# --------------------------------------------------------------------------------------------
# Reading and overriding


def load_config(
    path: str | Path | None = None,
    *,
    overrides: list[str] | tuple[str, ...] = (),
    samples: int | None = None,
    seed: int | None = None,
    parameter_table: str | Path | None = None,
    deterministic: bool = False,
    numerics: bool = True,
) -> Config:
    """Read a configuration, apply overrides and validate it.

    Parameters
    ----------
    path
        A TOML file; ``None`` gives the paper's configuration (step transition). A relative
        path it names (:data:`PATH_KEYS`) is relative to its directory.
    overrides
        ``"KEY=VALUE"`` strings, the dotted key path and a TOML value (bare words are strings);
        a relative path one names is relative to the working directory.
    samples, seed
        Replace ``simulation.n_samples`` and ``simulation.seed``.
    parameter_table
        A CSV file (relative: to the working directory) with a header of parameter names and
        one row per sample; its columns replace the configured parameters and the run has one
        sample per row.
    deterministic
        One sample with every random parameter at its mean (a uniform at its midpoint).
    numerics
        ``False``: leave out the checks of the integration (the step's size and stability, the
        output grid, the chunks), for a command that reads only the model (``drillmc
        modes``); the configuration is then not one to run.

    Raises
    ------
    ConfigError
        Naming the setting by its dotted key path, what is wrong and what is allowed.
    """
    raw: dict[str, Any] = {}
    if path is not None:
        raw = _read_toml(Path(path))
    return config_from_dict(
        raw,
        overrides=overrides,
        samples=samples,
        seed=seed,
        parameter_table=parameter_table,
        deterministic=deterministic,
        base_dir=Path(datafile.absolute(str(path))).parent if path is not None else None,
        numerics=numerics,
    )


def config_from_dict(
    raw: dict[str, Any],
    *,
    overrides: list[str] | tuple[str, ...] = (),
    samples: int | None = None,
    seed: int | None = None,
    parameter_table: str | Path | None = None,
    deterministic: bool = False,
    base_dir: Path | None = None,
    table_values: Mapping[str, np.ndarray] | None = None,
    drive_values: tuple[np.ndarray, ...] | None = None,
    numerics: bool = True,
) -> Config:
    """Like :func:`load_config`, from the nested dictionary a TOML file would give.

    Parameters
    ----------
    base_dir
        What a relative path in ``raw`` (:data:`PATH_KEYS`) is relative to; the working
        directory by default. Paths in ``overrides`` and ``parameter_table`` are relative to
        the working directory.
    table_values
        The values of the tabulated parameters by name, e.g. a result file's
        ``/parameters/<name>`` (one float64 per sample): a ``{distribution = "table", file =
        ...}`` parameter takes its values from here and its file is never opened (``file``
        stays as the table's provenance). Entries of parameters that are not tabulated are
        ignored. ``None``: read every table from its file.
    drive_values
        The measured drive's knots ``(time, top_speed)`` (and ``wob``: :attr:`Drive.knots`) on
        the run's clock, e.g. a result file's ``/drive``: ``[drive] top_speed`` is then never
        opened. ``None``: read it.
    overrides, samples, seed, parameter_table, deterministic, numerics
        As for :func:`load_config`.

    Raises
    ------
    ConfigError
        As :func:`load_config`; also when ``table_values`` lacks a tabulated parameter, or holds
        values that are not one finite number per sample; or when a configuration read from
        files would not read back from its stored form as itself (:func:`_check_stored_form`).
    """
    if not isinstance(raw, dict):
        raise ConfigError("config", "expected a table of sections")
    _check_nesting(raw)  # before copy.deepcopy recurses over it
    raw = copy.deepcopy(raw)
    _absolute_paths(raw, base_dir)  # the file's paths: relative to the file's directory
    for item in overrides:
        key, value = parse_override(item)
        set_key(raw, key, value)
        _absolute_paths(raw, None)  # what is still relative came from the command line
    # A parameter table sets the sample count; only an explicit `samples` may contradict it.
    explicit_samples = samples is not None
    sim = _section(raw, "simulation")
    if samples is not None:
        sim["n_samples"] = samples
    if seed is not None:
        sim["seed"] = seed
    tables: dict[str, _TableFile] = {}
    if parameter_table is not None:  # read once, here, relative to the working directory
        table = _read_table(parameter_table, "--parameters", read_sections(raw).model.names)
        tables[table.path] = table
        params = _section(raw, "parameters")
        for name in table.columns:
            params[name] = {"distribution": "table", "file": table.path, "sha256": table.digest}
    config = _validate(
        raw,
        explicit_samples=explicit_samples,
        tables=tables,
        table_values=table_values,
        drive_values=drive_values,
        numerics=numerics,
    )
    if deterministic:
        config = _deterministic(config)
    read_tables = table_values is None and any(
        p.sample_values is not None for p in config.parameters.values()
    )
    if read_tables or (drive_values is None and config.drive is not None):
        _check_stored_form(config, numerics)
    return config


def _absolute_paths(raw: dict[str, Any], base: Path | None) -> None:
    """Make every relative path ``raw`` names (:data:`PATH_KEYS`) absolute against ``base``
    (the working directory if ``None``), in place, without looking at the file system: the
    measured drive, and the ``file`` of every parameter table wherever a parameter is given
    (``[parameters]``, ``[top]``, ``[bit]``, and the entries of ``[string]``'s lists)."""
    drive = raw.get("drive")
    if isinstance(drive, dict) and isinstance(drive.get("top_speed"), str) and drive["top_speed"]:
        drive["top_speed"] = datafile.absolute(drive["top_speed"], base)
    values: list[Any] = []
    for section in ("parameters", "top", "bit"):
        table = raw.get(section)
        values.extend(table.values() if isinstance(table, dict) else ())
    string = raw.get("string")
    for key in ("J", "k", "c", "d") if isinstance(string, dict) else ():
        values.extend(string[key] if isinstance(string.get(key), list) else ())
    for value in values:
        if isinstance(value, dict) and isinstance(value.get("file"), str) and value["file"]:
            value["file"] = datafile.absolute(value["file"], base)


def _check_stored_form(config: Config, numerics: bool = True) -> None:
    """Refuse a configuration whose stored form a result's reader would refuse, or read back
    as another configuration: its TOML as UTF-8 text (the ``config`` attribute), read back with
    its tabulated values and its drive's knots as the reader takes them
    (:func:`drillmc.store.layout.check_layout`), must give ``config`` again. A configuration
    read from files is checked so before anything is written.

    Raises
    ------
    ConfigError
        Keyed ``config``.
    """
    listed = {n: p.sample_values for n, p in config.parameters.items()}
    try:
        text = config.to_toml()
        text.encode("utf-8")
        back = config_from_dict(
            tomllib.loads(text),
            table_values={n: v for n, v in listed.items() if v is not None},
            drive_values=config.drive_values,
            numerics=numerics,
        )
    except (UnicodeError, tomllib.TOMLDecodeError, ConfigError) as exc:
        raise ConfigError(
            "config", f"its stored form would not read back ({exc}); nothing is run"
        ) from None
    if back != config:
        raise ConfigError("config", "its stored form would read back as another configuration; "
                          "nothing is run")  # fmt: skip


def parse_override(item: str) -> tuple[str, Any]:
    """Split ``"KEY=VALUE"``; the value is read as TOML, falling back to a bare string."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError("--set", f"{_short(item)} is not KEY=VALUE (e.g. parameters.c_b=0.003)")
    text = text.strip()
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    except RecursionError:
        raise ConfigError(
            "--set", f"{_short(key)}: the value nests tables or arrays too deeply to be read"
        ) from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise ConfigError("--set", f"{_short(key)}: the value cannot be read: {exc}") from None
    return key, value


def set_key(raw: dict[str, Any], key: str, value: Any) -> None:
    """Set a dotted key in a raw configuration, reaching into parameter tables."""
    parts = key.split(".")
    if parts[0] not in DEFAULTS and parts[0] not in OWN_SECTIONS:
        raise ConfigError(
            _short_key(key), f"unknown section {_short(parts[0])}; allowed: "
            f"{_list((*DEFAULTS, *OWN_SECTIONS))}"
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
    if len(parts) > 2:
        raise ConfigError(_short_key(key), f"section {parts[0]!r} has no nested tables")
    section[parts[1]] = value


def _read_toml(path: Path) -> dict[str, Any]:
    file = datafile.read(path, "config", "a TOML file", largest=MAX_CONFIG_BYTES,
                         why="; a configuration is a few kB (give the parameter table as a CSV "
                         "file)")  # fmt: skip
    # universal newlines, as a text file is read
    text = datafile.text(file, "config").replace("\r\n", "\n").replace("\r", "\n")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("config", f"{str(path)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(
            "config", f"{str(path)!r} nests tables or arrays too deeply to be read"
        ) from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise ConfigError("config", f"{str(path)!r} cannot be read: {exc}") from None


@dataclass(frozen=True)
class _TableFile:
    """A parameter table as read once: its resolved path, its SHA-256 and its columns."""

    path: str
    digest: str
    columns: dict[str, np.ndarray]


def _read_table(path: str | Path, key: str, names: tuple[str, ...] = PARAMETER_NAMES
                ) -> _TableFile:  # fmt: skip
    """Read a parameter table once (:mod:`drillmc.datafile`; relative: to the working
    directory), its columns checked to be parameters (of ``names``, the model's) and finite,
    read-only views of one array."""
    file = datafile.read(path, key, "a CSV file")
    table = datafile.read_csv(file, key, "parameter names")
    for name in table.names:
        if name not in names:
            raise ConfigError(
                key, f"column {_short(name)} is not a parameter; allowed: {_list(names)}"
            )
    for j, name in enumerate(table.names):
        column = table.values[:, j]
        if name in UNBOUNDED:  # a torque limit may be inf, "none"
            column = np.where(column == math.inf, 0.0, column)
        datafile.check_values(column, key, where=table.where, label=f"column {name!r}",
                              largest=sys.float_info.max)  # fmt: skip
    table.values.setflags(write=False)  # the configuration's values
    columns = {name: table.values[:, j] for j, name in enumerate(table.names)}
    return _TableFile(file.path, file.digest, columns)


def read_parameter_table(path: str | Path, *, key: str = "--parameters",
                         names: tuple[str, ...] = PARAMETER_NAMES) -> dict[str, np.ndarray]:
    """Read a CSV parameter table: a header of parameter names, one row of numbers a sample.

    Parameters
    ----------
    path
        A regular file (a FIFO, a device or a directory is refused unread); relative: to the
        working directory.
    key
        The option or setting that named the table, for the errors.

    Returns
    -------
    dict
        Each column as a float64 array (read-only), by parameter name.

    Raises
    ------
    ConfigError
        Keyed ``key``, in one line naming the first bad line (:func:`drillmc.datafile.read_csv`),
        a column that is not a parameter, or a value that is not a finite number.
    """
    return _read_table(path, key, names).columns


# --------------------------------------------------------------------------------------------
# Validation


def _validate(
    raw: dict[str, Any],
    *,
    explicit_samples: bool,
    tables: dict[str, _TableFile] | None = None,
    table_values: Mapping[str, np.ndarray] | None = None,
    drive_values: tuple[np.ndarray, ...] | None = None,
    numerics: bool = True,
) -> Config:
    """``raw`` (its paths absolute) validated; ``tables``: the parameter tables read already,
    by resolved path (and those read here are added); ``numerics=False`` leaves out the checks
    of the integration (the step's size and stability, the output grid, the chunks), for a
    command that only reads the model (``drillmc modes``)."""
    study = design.from_table(raw["study"]) if "study" in raw else None
    raw = {s: table for s, table in raw.items() if s != "study"}
    sections = read_sections(raw)
    model = sections.model
    defaults = parameter_defaults(sections)
    for section in raw:
        if section in OWN_SECTIONS:
            continue  # read_sections and sensors_from_table check them
        if section not in DEFAULTS:
            raise ConfigError(_short_key(section), "unknown section; allowed: "
                              f"{_list((*DEFAULTS, *OWN_SECTIONS))}")  # fmt: skip
        if not isinstance(raw[section], dict):
            raise ConfigError(section, "expected a table")
        for key in raw[section]:
            if key not in (defaults if section == "parameters" else DEFAULTS[section]):
                allowed = model.names if section == "parameters" else DEFAULTS[section]
                what = "parameter" if section == "parameters" else "key"
                raise ConfigError(
                    f"{section}.{_short_key(key)}", f"unknown {what}; allowed: {_list(allowed)}"
                )
    merged = {s: {**copy.deepcopy(DEFAULTS[s]), **raw.get(s, {})} for s in DEFAULTS}
    merged["parameters"] = {**copy.deepcopy(defaults), **raw.get("parameters", {})}
    for name, value in merged["parameters"].items():
        if value is None:
            source = next(k for k, names in model.string_names.items() if name in names)
            raise ConfigError(f"parameters.{name}", f"missing; give it in string.{source} (a "
                              f"list, top to bottom) or as parameters.{name}")  # fmt: skip

    tables = {} if tables is None else tables
    used: set[str] = set()
    # where the user gave each parameter: [parameters] overrides the model's sections
    keys = sections.keys | {name: f"parameters.{name}" for name in raw.get("parameters", {})}
    parameters = {
        name: _parameter(keys.get(name, f"parameters.{name}"), merged["parameters"][name],
                         tables, used, table_values, model.names, name)  # fmt: skip
        for name in model.names
    }
    tr, sim, out = merged["transition"], merged["simulation"], merged["output"]
    shape = _choice("transition.shape", tr["shape"], SHAPES)
    step_at = _choice("transition.step_at", tr["step_at"], STEP_AT)
    t_end = _positive("simulation.t_end", sim["t_end"])
    dt = _positive("simulation.dt", sim["dt"])
    output_dt = _positive("simulation.output_dt", sim["output_dt"])
    n_samples = _positive_int("simulation.n_samples", sim["n_samples"], MAX_SAMPLES)
    seed = check_seed("simulation.seed", sim["seed"])
    refine = _positive_int("simulation.refine", sim["refine"], MAX_REFINE)
    refine_speed = _number("simulation.refine_speed", sim["refine_speed"])
    if refine_speed < 0:
        raise ConfigError("simulation.refine_speed", "must be >= 0 rad/s")
    sampler = _choice("simulation.sampler", sim["sampler"], SAMPLERS)
    dtype = _choice("output.dtype", out["dtype"], DTYPES)
    compression = _choice("output.compression", out["compression"], COMPRESSIONS)
    chunk_samples = _positive_int("output.chunk_samples", out["chunk_samples"], MAX_CHUNK)
    chunk_times = _positive_int("output.chunk_times", out["chunk_times"], MAX_CHUNK)
    fsync = _boolean("output.fsync", out["fsync"])
    trajectories = _boolean("output.trajectories", out["trajectories"])
    speeds = _choice("output.speeds", out["speeds"], SPEEDS)

    if numerics and output_dt / dt > MAX_STEPS_PER_OUTPUT:
        raise ConfigError(
            "simulation.dt",
            f"{dt} s makes {output_dt / dt:.3g} steps per output interval; at most "
            f"{MAX_STEPS_PER_OUTPUT:,} are allowed (raise simulation.dt or lower output_dt)",
        )
    if numerics and not _is_multiple(output_dt, dt):
        raise ConfigError(
            "simulation.output_dt",
            f"{output_dt} s is not a whole multiple of simulation.dt = {dt} s",
        )
    if numerics and t_end / output_dt >= MAX_TIMES:
        raise ConfigError(
            "simulation.t_end",
            f"{t_end} s makes {t_end / output_dt:.3g} output times; at most {MAX_TIMES:,} "
            "are allowed",
        )
    if numerics and not _is_multiple(t_end, output_dt):
        raise ConfigError(
            "simulation.t_end",
            f"{t_end} s is not a whole multiple of simulation.output_dt = {output_dt} s",
        )

    if used:
        (table,) = (tables[path] for path in used)
        n_rows = len(next(iter(table.columns.values())))
        if explicit_samples and n_samples != n_rows:
            raise ConfigError(
                "simulation.n_samples",
                f"{n_samples} samples asked for (--samples), but the parameter table has "
                f"{n_rows} rows (one sample per row); drop --samples or make them agree",
            )
        n_samples = n_rows
    if numerics:
        _check_chunk(chunk_samples, chunk_times, n_samples, round(t_end / output_dt) + 1, dtype)

    _check_physics(parameters, model, shape, keys)
    if numerics:
        _check_step_size(parameters, dt, refine, refine_speed, model, keys)
    elif not model.paper:  # the model alone (drillmc modes): its rates still within floats
        _check_finite_rates(parameters, model, keys)
    dr = merged["drive"]
    drive = _drive(dr, t_end, dt, drive_values)
    if drive is not None and drive.wob is not None:
        if model.law.layer != ("WOB",):
            raise ConfigError("drive.wob", f"the {model.law.name!r} law has no weight on bit; "
                              "a measured WOB drives a law scaled by it ([bit] law = "
                              "\"field\")")  # fmt: skip
        largest = Fixed(float(np.max(drive.wob)))  # the step's check at the record's largest
        _check_step_size(parameters | {"WOB1": largest, "WOB2": largest}, dt, refine,
                         refine_speed, model, keys)  # fmt: skip
    initial_bit_speed = _number("drive.initial_bit_speed", dr["initial_bit_speed"])
    initial_twist = _number("drive.initial_twist", dr["initial_twist"])
    initial_state = _initial_state(dr["initial_state"], model)
    if initial_state or initial_bit_speed or initial_twist:
        _check_initial_state(initial_state, initial_bit_speed, initial_twist, parameters,
                             model, dt)  # fmt: skip
    config = Config(
        parameters=parameters,
        shape=shape,
        step_at=step_at,
        t_end=t_end,
        dt=dt,
        output_dt=output_dt,
        n_samples=n_samples,
        seed=seed,
        refine=refine,
        refine_speed=refine_speed,
        sampler=sampler,
        dtype=dtype,
        compression=compression,
        chunk_samples=chunk_samples,
        chunk_times=chunk_times,
        fsync=fsync,
        trajectories=trajectories,
        drive=drive,
        initial_bit_speed=initial_bit_speed,
        initial_twist=initial_twist,
        model=model,
        initial_state=initial_state,
        speeds=speeds,
        geometry=_geometry_table(raw),
        sensors=sensors_from_table(raw.get(SENSORS_SECTION)),
    )
    if study is not None:
        config = replace(config, study=study)
        _check_study(config)
    return config


def _geometry_table(raw: dict[str, Any]) -> dict[str, Any] | None:
    """The ``[string]`` table of a string given as geometry sections, as written (``None``:
    lists, or the paper's model)."""
    table = raw.get("string", {})
    if not isinstance(table, dict) or "sections" not in table:
        return None
    return {key: copy.deepcopy(table[key]) for key in ("sections", "bit_inertia") if key in table}


def parameter_defaults(sections: Any) -> dict[str, Any]:
    """Every parameter of the model of ``sections`` (:func:`drillmc.models.sections.
    read_sections`, or a raw configuration) with its value before ``[parameters]``: the model's
    sections' value, else the law's or the top's declared default, else the paper's
    (docs/spec.md section 4); ``None`` where there is none (a chain's per-inertia values)."""
    if isinstance(sections, dict):
        sections = read_sections(sections)
    out = {}
    for spec in sections.model.parameters:
        default = spec.default if spec.default is not None else DEFAULTS["parameters"].get(
            spec.name)  # fmt: skip
        out[spec.name] = sections.values.get(spec.name, default)
    return out


def _drive(
    table: dict[str, Any],
    t_end: float,
    dt: float,
    values: tuple[np.ndarray, ...] | None,
) -> Drive | None:
    """The ``[drive]`` table's measured drive (``None`` if ``top_speed`` is ``""``), its knots
    from ``values`` if given, else read from the file (its path absolute), and kept where they
    cover the run.

    A knot within ``1e-9 dt`` of a step boundary ``i*dt`` is put on it (a record at 1 kHz less
    ``start`` misses the grid by rounding, 1e-15 s): a step then holds no knot and takes the
    kernel's fast path. Knots read from a file pass the check that knots given back
    (``values``, a result's ``/drive``) must pass, :func:`_check_knots`, before they are kept:
    two that would fall on one step boundary are refused, naming them."""
    file = table["top_speed"]
    if not isinstance(file, str):
        raise ConfigError("drive.top_speed", "expected the path of a CSV or .mat record")
    digest = _digest("drive.sha256", table["sha256"])
    start = _number("drive.start", table["start"])
    unit = _choice("drive.speed_unit", table["speed_unit"], tuple(SPEED_UNITS))
    columns = table["columns"]
    wob = _boolean("drive.wob", table["wob"])
    if not isinstance(columns, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in columns.items()
    ):
        raise ConfigError("drive.columns", "expected a table of names, e.g. {time = \"t\", "
                          "top_speed = \"Top_Speed\"}")  # fmt: skip
    if not file:
        if digest:
            raise ConfigError("drive.sha256", "is given, but drive.top_speed names no record")
        if wob:
            raise ConfigError("drive.wob", "is true, but drive.top_speed names no record")
        return None
    weight = None
    if values is None:
        signals = ("time", "top_speed", "wob") if wob else ("time", "top_speed")
        record = read_signals(file, signals, columns=columns, speed_unit=unit,
                              key="drive.top_speed", least=2)  # fmt: skip
        if digest and digest != record.digest:
            raise _changed("drive.sha256", file, record.digest, digest)
        time, speed = record.data["time"], record.data["top_speed"]
        time -= start  # in place: the record's own array, on the run's clock
        if not (time[0] <= 0.0 and time[-1] >= t_end):
            raise ConfigError(
                "drive.top_speed",
                f"{_short(file)} covers {time[0] + start:g} .. {time[-1] + start:g} s; the run "
                f"needs drive.start .. drive.start + simulation.t_end = {start:g} .. "
                f"{start + t_end:g} s",
            )
        first = int(np.searchsorted(time, 0.0, side="right")) - 1
        last = int(np.searchsorted(time, t_end, side="left"))
        kept = time[first : last + 1]
        time, speed = _on_grid(kept, dt), speed[first : last + 1].copy()
        if wob:
            weight = record.data["wob"][first : last + 1].copy()
        merged = np.flatnonzero(np.diff(time) <= 0)
        if merged.size:
            i = int(merged[0])
            a, b = float(kept[i] + start), float(kept[i + 1] + start)
            raise ConfigError(
                "drive.top_speed",
                f"the sample at {record.where(first + i)} and the next, at {a!r} and {b!r} s, "
                "would fall on one step boundary, as each knot within 1e-9 * simulation.dt = "
                f"{1e-9 * dt:g} s of one is put on it; remove one of them",
            )
        file, digest = record.path, record.digest
    else:
        if len(values) != 2 + wob:
            raise ConfigError("drive.wob", "the stored drive's knots " + (
                "lack the weight on bit (/drive/wob)" if wob else "hold a weight on bit that "
                "drive.wob does not name"))  # fmt: skip
        time, speed = (_owned(v) for v in values[:2])
        weight = _owned(values[2]) if wob else None
        if time.ndim == 1:
            snapped = _on_grid(time, dt)
            time = time if np.array_equal(snapped, time) else snapped
    _check_knots(time, speed, t_end)
    if weight is not None:
        _check_knots(time, weight, t_end)
        if not (weight >= 0.0).all():
            raise ConfigError("drive.wob", f"the weight on bit of {_short(file)} falls to "
                              f"{float(weight.min()):g} N; it must be >= 0")  # fmt: skip
    for array in (time, speed) if weight is None else (time, speed, weight):
        array.setflags(write=False)  # shared, not copied, by the configurations made from it
    return Drive(time=time, top_speed=speed, file=file, start=start,
                 columns=tuple(sorted(columns.items())), speed_unit=unit,
                 digest=digest, wob=weight)  # fmt: skip


def _owned(values: Any) -> np.ndarray:
    """Knots given back as a float64 array: one already frozen (a configuration's) shared, any
    other copied (the configuration owns its values)."""
    if isinstance(values, np.ndarray) and values.dtype == np.float64 and not (
        values.flags.writeable
    ):
        return values
    return np.array(values, dtype=np.float64)


def _check_knots(time: np.ndarray, speed: np.ndarray, t_end: float) -> None:
    """Refuse knots that are not increasing or do not cover ``[0, t_end]``: the check of a
    drive given back (a result's ``/drive``), which a drive read from a file passes too."""
    if not (time.ndim == speed.ndim == 1 and time.shape == speed.shape and time.size >= 2
            and np.isfinite(time).all() and np.isfinite(speed).all()
            and (np.diff(time) > 0).all() and time[0] <= 0.0 and time[-1] >= t_end):
        raise ConfigError("drive.top_speed", "the stored drive is not increasing knots "
                          "that cover the run")  # fmt: skip


def _digest(key: str, value: Any) -> str:
    """A ``sha256`` setting: ``""`` or 64 hexadecimal digits (returned in lower case)."""
    if not isinstance(value, str) or (value and not re.fullmatch(r"[0-9a-fA-F]{64}", value)):
        raise ConfigError(key, f"{_short(value)} is not a SHA-256 (64 hexadecimal digits), nor "
                          '"" (none)')  # fmt: skip
    return value.lower()


def _changed(key: str, file: str, found: str, expected: str) -> ConfigError:
    return ConfigError(key, f"{_short(file)} has the SHA-256 {found[:16]}..., not the "
                       f"{expected[:16]}... the configuration names: the file changed since "
                       f"(give {key} = \"\" to take it as it is now)")  # fmt: skip


def _on_grid(time: np.ndarray, dt: float) -> np.ndarray:
    """``time`` with each value within ``1e-9 dt`` of a multiple of ``dt`` put on it."""
    grid = np.round(time / dt) * dt
    return np.where(np.abs(grid - time) <= 1e-9 * dt, grid, time)


def _check_study(config: Config) -> None:
    """Refuse a study whose design does not fit its configuration."""
    study = config.study
    if any(p.sample_values is not None for p in config.parameters.values()):
        raise ConfigError("study", "a study draws its samples; it cannot use a parameter table")
    if study.rows(config.n_samples) != config.n_samples if isinstance(study, Saltelli) else \
            config.n_samples % study.n_cells:  # fmt: skip
        raise ConfigError(
            "simulation.n_samples",
            f"{config.n_samples:,} rows do not fit the study's design of "
            + (f"{study.rows():,} rows" if isinstance(study, Saltelli) else
               f"{study.n_cells:,} cells (a whole number of samples per cell)"),
        )  # fmt: skip
    if isinstance(study, Saltelli):
        drawn = tuple(n for n, p in config.parameters.items() if p.is_random)
        if study.names != drawn:
            raise ConfigError(
                "study.parameters",
                f"{list(study.names)} are not the configuration's random parameters "
                f"{list(drawn)}",
            )
        if not drawn:
            raise ConfigError("study", "a sensitivity study needs at least one random parameter")
        return
    _check_axes(study, config.model)
    if study.numerics_keys and config.trajectories:
        raise ConfigError(
            "output.trajectories",
            f"a sweep of {study.numerics_keys[0]} changes the output grid between cells, so it "
            "is summary-only: set output.trajectories = false",
        )
    config.cells  # noqa: B018  (every cell validated, the errors naming the cell)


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
                raise ConfigError("--grid", f"{owner[name]} and {key} both set the parameter "
                                  f"{name}: give one of them")  # fmt: skip
            owner[name] = key


def _check_chunk(
    chunk_samples: int, chunk_times: int, n_samples: int, n_times: int, dtype: str
) -> None:
    """Refuse a chunk (as used: no larger than the run) of more than :data:`MAX_CHUNK_BYTES`."""
    rows, cols = min(chunk_samples, n_samples), min(chunk_times, n_times)
    size = rows * cols * np.dtype(dtype).itemsize
    if size <= MAX_CHUNK_BYTES:
        return
    clipped = (
        f" (clipped to the run's {n_samples:,} samples and {n_times:,} times)"
        if (rows, cols) != (chunk_samples, chunk_times)
        else ""
    )
    raise ConfigError(
        "output.chunk_samples",
        f"a chunk of output.chunk_samples x output.chunk_times = {chunk_samples:,} x "
        f"{chunk_times:,} values of {dtype}{clipped} is {size / 2**20:,.0f} MiB; at most "
        f"{MAX_CHUNK_BYTES // 2**20} MiB is allowed, as a run holds up to five chunks' worth of "
        "buffers; lower either (the defaults are 128 x 1024)",
    )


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


def _stored_column(key: str, file: str, values: Any, unbounded: bool = False) -> np.ndarray:
    """A tabulated parameter's values given to :func:`config_from_dict` (``table_values``),
    checked as a table's column is: one finite number per sample (``unbounded``: or ``inf``,
    a torque limit's "none")."""
    if values is None:
        raise ConfigError(
            key,
            f"is tabulated (from {_short(file)}), but no values were given for it; the table "
            "is not read again",
        )
    try:
        array = np.asarray(values)
    except (TypeError, ValueError) as exc:  # e.g. a ragged list
        raise ConfigError(key, f"the values given are not an array of numbers ({exc})") from None
    if array.dtype.kind not in "iuf":
        raise ConfigError(key, f"the values given are {array.dtype}, not real numbers")
    if array.ndim != 1 or array.size == 0:
        raise ConfigError(
            key, f"the values given have shape {array.shape}; expected one per sample"
        )
    column = array.astype(np.float64)  # a copy: the configuration owns its values
    bad = np.flatnonzero(~(np.isfinite(column) | (unbounded & (column == math.inf))))
    if bad.size:
        raise ConfigError(
            key, f"the value of sample {bad[0]} is {column[bad[0]]}, not a finite number"
        )
    return column


def _check_physics(parameters: dict[str, Parameter], model: Chain = PAPER,
                   shape: str = "step",
                   keys: Mapping[str, str] | None = None) -> None:  # fmt: skip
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
    pairs = [("t1", "t2", "t1 >= t2" if shape == "linear" else "t1 > t2")]
    if model.law.layer == ("T_cb", "T_sb"):
        pairs = [("T_cb1", "T_sb1", "T_cb1 > T_sb1"), ("T_cb2", "T_sb2", "T_cb2 > T_sb2"), *pairs]
    for low, high, what in pairs:
        a, b = parameters[low], parameters[high]
        strict = low == "t1" and shape == "linear"
        values_a, values_b = a.sample_values, b.sample_values
        if values_a is not None and values_b is not None:  # paired sample by sample
            bad = np.flatnonzero(values_a >= values_b if strict else values_a > values_b)
            if bad.size:
                raise ConfigError(
                    f"parameters.{low}", f"row {bad[0] + 1} of the parameter table has {what}"
                )
            continue
        hi_a, lo_b = a.bounds[1], b.bounds[0]
        if hi_a > lo_b or (strict and hi_a == lo_b):
            raise ConfigError(
                f"parameters.{low}",
                f"the configured values allow {what} in some sample ({low} up to {hi_a}, "
                f"{high} down to {lo_b}); make {low}'s values lie below {high}'s",
            )


def growth_rate_bound(parameters: Mapping[str, ParameterKind]) -> float:
    """The largest near-zero-speed growth rate over the configured values [1/s].

    ``lambda = (gamma_b * (T_sb - T_cb) - c - c_b) / J_b`` (docs/spec.md section 5): the negative
    damping of the decaying slip torque at small ``|w|``, maximised over every parameter's range.

    Parameters
    ----------
    parameters
        Every model parameter by name, as its kind; when all four friction torques list their
        values sample by sample (a parameter table), the torque gap is taken row by row.
    """
    lo = {n: p.bounds[0] for n, p in parameters.items()}
    hi = {n: p.bounds[1] for n, p in parameters.items()}
    gap = max(hi["T_sb1"] - lo["T_cb1"], hi["T_sb2"] - lo["T_cb2"])
    listed = {n: parameters[n].sample_values for n in ("T_sb1", "T_cb1", "T_sb2", "T_cb2")}
    if all(values is not None for values in listed.values()):  # paired sample by sample
        gap = float(
            max(
                np.max(listed["T_sb1"] - listed["T_cb1"]),
                np.max(listed["T_sb2"] - listed["T_cb2"]),
            )
        )
    net = hi["gamma_b"] * gap - lo["c"] - lo["c_b"]
    return max(net, 0.0) / lo["J_b"]


def _check_step_size(
    parameters: dict[str, Parameter], dt: float, refine: int, refine_speed: float,
    model: Chain = PAPER, keys: Mapping[str, str] | None = None,
) -> None:  # fmt: skip
    """Refuse a step too large for RK4: near zero bit speed (the friction's negative damping),
    and for a chain beyond the stability limit of its linear part, naming its stiffest term
    by the user's keys (``keys``: where each parameter was given, by name; by default
    ``parameters.<name>``); a term beyond floating point is refused keyed by where it was
    given."""
    if model.paper:
        rate = growth_rate_bound(parameters)
    else:
        rate = model.growth_rate_bound({n: p.bounds for n, p in parameters.items()})
    h = dt / refine if refine_speed > 0 else dt
    if rate * h > 1.0:
        largest = (refine if refine_speed > 0 else 1) / rate
        raise ConfigError(
            "simulation.dt",
            f"{dt} s is too large for RK4 near zero bit speed: the growth rate there reaches "
            f"{rate:.4g} 1/s over the configured values, and the step used there "
            f"(dt/{refine if refine_speed > 0 else 1}) must keep rate * step <= 1; "
            f"the largest allowed dt is {largest:.4g} s",
        )
    # the linear part's stability, the paper's model's too (its damping over the bit's inertia:
    # c = 10 N m s/rad at dt = 0.01 s is past it, and every sample left the finite range)
    keys = {} if keys is None else keys
    bounds = {n: p.bounds for n, p in parameters.items()}
    values = model.stiffest(bounds)
    terms = model.rate_terms(values)
    named = _named_term(values, keys)
    _check_finite_rates(parameters, model, keys)
    stable = model.stable_step(bounds)
    if dt > stable:
        rate, names, what = max(terms)
        formula = model.law.zero_slope_term[1] if model.law.zero_slope_term else ""
        raise ConfigError(
            "simulation.dt",
            f"{dt} s is beyond RK4's stability limit for this string: its fastest linear "
            f"mode over the configured values needs dt <= {stable:.4g} s; the stiffest "
            f"term is the {what} {named(names[0])} over the inertia "
            f"{', '.join(named(n) for n in names[1:])}, about {rate:.4g} 1/s "
            f"({_stiff_hint(what, keys.get(names[0], f'parameters.{names[0]}'), formula)}, or "
            "lower simulation.dt)",
        )


def _named_term(values: Mapping[str, float], keys: Mapping[str, str]):
    """``name = value (the user's key)`` of a parameter, for a message."""

    def named(name: str) -> str:
        return f"{name} = {values[name]:.4g} ({keys.get(name, f'parameters.{name}')})"

    return named


def _check_finite_rates(parameters: dict[str, Parameter], model: Chain,
                        keys: Mapping[str, str] | None = None) -> None:  # fmt: skip
    """Refuse a chain whose linear rates (a stiffness or damping over an inertia) are beyond
    floating point at the configured values' stiffest corner, keyed by where the term was
    given: no integration, step check or mode analysis can use them."""
    keys = {} if keys is None else keys
    values = model.stiffest({n: p.bounds for n, p in parameters.items()})
    named = _named_term(values, keys)
    for rate, names, what in model.rate_terms(values):
        if not math.isfinite(rate):
            raise ConfigError(keys.get(names[0], f"parameters.{names[0]}"), f"the {what} "
                              f"{named(names[0])} over the inertia "
                              f"{', '.join(named(n) for n in names[1:])} gives a rate of "
                              f"{rate} 1/s, beyond floating point; the string's values must "
                              "keep each ratio within about 1e300")  # fmt: skip


def _stiff_hint(what: str, key: str, formula: str = "") -> str:
    """What would make the stiffest term of a chain (:meth:`~drillmc.models.chain.Chain.
    rate_terms`) slower, in a step-size error's words (``formula``: the law's slope at zero
    speed, :attr:`~drillmc.laws.base.Law.zero_slope_term`)."""
    if what == "spring" and key.startswith("string.sections["):
        return f"cut {key} in fewer segments (its n)"
    if what == "spring":
        return f"soften {key} or raise the inertias it joins"
    if what == "gain":
        return f"lower {key}"
    if what == "law":
        return f"soften the law's slope at zero speed, {formula}"
    return f"lower {key} or raise the inertias it acts on"


def _deterministic(config: Config) -> Config:
    """One sample, every parameter fixed at its kind's centre (a table has none)."""
    parameters: dict[str, Parameter] = {
        name: Fixed(float(p.centre())) for name, p in config.parameters.items()
    }
    return replace(config, parameters=parameters, n_samples=1)


# --------------------------------------------------------------------------------------------
# Small checks


def _section(raw: dict[str, Any], name: str) -> dict[str, Any]:
    section = raw.setdefault(name, {})
    if not isinstance(section, dict):
        raise ConfigError(name, "expected a table")
    return section


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _initial_state(value: Any, model: Chain) -> tuple[float, ...]:
    """``drive.initial_state``: ``()``, or a chain's state vector, one number a row."""
    key = "drive.initial_state"
    if not isinstance(value, list | tuple):
        raise ConfigError(key, f"expected a list of numbers, got {_describe(value)}")
    if not value:
        return ()
    if model.paper:
        raise ConfigError(key, "is a chain's state; the paper's model starts from "
                          "drive.initial_bit_speed and drive.initial_twist")  # fmt: skip
    if len(value) != model.n_state:
        raise ConfigError(key, f"has {len(value)} numbers; the model's state has "
                          f"{model.n_state} (twists, speeds, the top's rows)")  # fmt: skip
    return tuple(_number(key, v) for v in value)


#: The largest magnitude of an initial state's entry whatever the model: squares of the state
#: (the field law's ``a_3 w^2``, the analysis's mean squares) stay finite below it.
MAX_STATE = 1e150


def state_limit(parameters: Mapping[str, ParameterKind], model: Chain, dt: float) -> float:
    """The largest magnitude of an initial state's entry that the kernel's RK4 can integrate
    without overflow [rad, rad/s]: with ``a`` the largest absolute row sum of the linear part
    (:meth:`~drillmc.models.chain.Chain.linear_rates`) at the stiffest configured corner, each
    stage of a step is at most ``a (1 + a dt)^3 |y|`` and each stage's state ``(1 + a dt)^4
    |y|`` (plus the bounded torques), so ``|y| <= 1e300 / (max(1, a) (1 + a dt)^4)`` keeps
    every intermediate below 1e300 of float64's 1.8e308; and at most :data:`MAX_STATE`."""
    values = model.stiffest({n: p.bounds for n, p in parameters.items()})
    with np.errstate(all="ignore"):
        a = float(np.abs(model.linear_rates(values)).sum(axis=1).max())
        limit = 1e300 / (max(1.0, a) * (1.0 + a * dt) ** 4)
    return min(MAX_STATE, limit) if math.isfinite(limit) else 0.0


def _check_initial_state(state: tuple[float, ...], bit_speed: float, twist: float,
                         parameters: Mapping[str, ParameterKind], model: Chain,
                         dt: float) -> None:  # fmt: skip
    """Refuse an initial state the kernel cannot integrate (:func:`state_limit`): a run of it
    would write NaN for every sample."""
    limit = state_limit(parameters, model, dt)
    given = [("drive.initial_state", i, v) for i, v in enumerate(state)] or [
        ("drive.initial_bit_speed", None, bit_speed), ("drive.initial_twist", None, twist)]
    for key, i, value in given:
        if abs(value) > limit:
            which = f"entry {i} ({value!r})" if i is not None else repr(value)
            raise ConfigError(key, f"{which} is beyond what the kernel can integrate: each "
                              f"entry must be at most {limit:.3g} in magnitude [rad, rad/s], "
                              "where RK4's stages at this model's rates and the state's squares "
                              "stay within float64")  # fmt: skip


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
        raise ConfigError(key, f"{_short(seed)} is not allowed; a seed is a whole number from 0 "
                          f"to 2**64 - 1 = {MAX_SEED}")  # fmt: skip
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


# --------------------------------------------------------------------------------------------
# TOML output (tomllib only reads)


def dumps_toml(data: dict[str, dict[str, Any]]) -> str:
    """Write a configuration dictionary (sections of scalars, arrays, inline tables) as TOML."""
    lines: list[str] = []
    for section, table in data.items():
        lines.append(f"[{section}]")
        lines.extend(f"{key} = {_toml_value(value)}" for key, value in table.items())
        lines.append("")
    return "\n".join(lines)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # JSON's escapes are TOML's
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {value!r} as TOML")

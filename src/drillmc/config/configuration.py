"""The validated configuration (:class:`Config`): what a run is, frozen, and how one is made
from a raw configuration and made again with some of it changed (:meth:`Config.replace`, a
sweep's :attr:`Config.cells`, :func:`with_study`), each time validated
(:mod:`drillmc.config.validate`)."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from .. import design
from ..design import Grid, Saltelli, Study
from ..errors import ConfigError
from ..models.chain import PAPER, Chain
from ..models.sections import KINDS
from ..models.tuning import NO_TUNING, tuned_names
from ..sensors import Sensors
from .axes import _check_axes, _check_cell_axes, _check_choices, _set_axis, _set_kind
from .defaults import DEFAULTS, SENSORS_SECTION
from .drive import Drive
from .kinds import Parameter
from .tables import _TableFile
from .toml import dumps_toml
from .validate import _fields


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
    tune
        ``[top] tune``: the speed controller's gains chosen from the string
        (:mod:`drillmc.models.tuning`: ``"impedance"`` or ``"stiff"``), which replaced any the
        file gave (they are ``parameters``' values); ``None``: as given. A kind's own
        ``[top.kinds.KIND] tune`` (``"none"``: as given) takes its place for that kind.
    top_kinds
        ``[top.kinds.KIND]``: each kind of top's own settings, as given
        (:func:`drillmc.models.sections.kind_tables`): those of the top's kind are in
        ``parameters``; a sweep over ``top.kind`` gives each cell its kind's.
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
    tune: str | None = None
    top_kinds: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def tuning(self) -> str | None:
        """The tuning that set the top's gains: its kind's own ``tune``, else ``[top]``'s
        (``None``: none, the gains as given)."""
        how = self.top_kinds.get(self.model.top.kind, {}).get("tune", self.tune)
        return None if how in (None, NO_TUNING) else how

    @property
    def tuned_gains(self) -> tuple[str, ...]:
        """The parameters :attr:`tuning` set (none without one)."""
        return tuned_names(self.model.top) if self.tuning else ()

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
        return (
            {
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
                }
                | ({"speeds": self.speeds} if self.speeds != DEFAULTS["output"]["speeds"] else {}),
            }
            | ({"drive": drive} if (drive := self._drive_table()) else {})
            | self._model_tables()
            | ({SENSORS_SECTION: table} if (table := self.sensors.to_table()) else {})
            | ({"study": self.study.to_table()} if self.study is not None else {})
        )

    def _model_tables(self) -> dict[str, Any]:
        """The model's sections, its structure only (its values are all in ``[parameters]``);
        none for the paper's model."""
        kinds = {KINDS: copy.deepcopy(self.top_kinds)} if self.top_kinds else {}
        if self.model.paper:
            return {"top": kinds} if kinds else {}
        string = {"n": self.model.n} | copy.deepcopy(self.geometry or {})
        return {
            "string": string,
            "top": {"kind": self.model.top.kind}
            | ({"tune": self.tune} if self.tune else {})
            | kinds,
            "bit": {"law": self.model.law.name},
        }

    def _drive_table(self) -> dict[str, Any]:
        """The ``[drive]`` table, its default values left out (none at all: no table)."""
        table = self.drive.to_toml_value() if self.drive is not None else {}
        table |= {
            "initial_bit_speed": self.initial_bit_speed,
            "initial_twist": self.initial_twist,
            "initial_state": list(self.initial_state),
        }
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
        return _validate(
            raw, explicit_samples=True, table_values=tabulated, drive_values=self.drive_values
        )

    @property
    def drive_values(self) -> tuple[np.ndarray, ...] | None:
        """The measured drive's knots as :func:`config_from_dict` takes them back (``None``:
        a constant drive): ``(time, top_speed)``, and the weight on bit (``drive.wob``)."""
        return None if self.drive is None else self.drive.knots

    @property
    def samples_per_cell(self) -> int:
        """A sweep's samples per cell (every other run: ``n_samples``)."""
        return (
            self.n_samples // self.study.n_cells
            if isinstance(self.study, Grid)
            else self.n_samples
        )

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
            axes = dict(zip(self.study.keys, self.study.cell(c), strict=True))
            model = self.model  # an axis the model cannot take is refused by its key alone
            if "top.kind" in axes:
                model = _set_kind(raw, axes["top.kind"], self)
            for key, value in axes.items():
                _set_axis(raw, key, value, model)
            if axes.get("top.tune") == NO_TUNING and self.tuning:
                raise ConfigError(
                    "grid",
                    f"top.tune={NO_TUNING}: the file's gains were replaced by its tuning "
                    f"{self.tuning!r}; give them without a tune to sweep them against it",
                )
            try:
                cell = _validate(raw, explicit_samples=True, drive_values=self.drive_values)
                _check_cell_axes(cell, axes)
                cells.append(cell)
            except ConfigError as exc:
                raise ConfigError(
                    exc.key,
                    f"{exc.message} (in the grid cell {self.study.describe(c)})",
                    refers=exc.refers,
                ) from None
        return tuple(cells)

    @cached_property
    def matrix_parameters(self) -> tuple[Any, ...]:
        """The parameter matrix's columns' declarations (:class:`drillmc.spec.ParameterSpec`):
        the model's parameters, and for a sweep over ``top.kind`` every other kind's own after
        them, in the order of the cells (a cell's row holds NaN in the columns its kind does
        not have)."""
        return self._every_kind("parameters")

    @cached_property
    def summaries(self) -> tuple[Any, ...]:
        """The summaries a run stores (:class:`drillmc.schema.Field`): the model's, and for a
        sweep over ``top.kind`` every other kind's after them (NaN in a cell whose kind has
        none: the paper's prescribed top has no motor torque)."""
        return self._every_kind("summaries")

    @property
    def matrix_names(self) -> tuple[str, ...]:
        """The names of :attr:`matrix_parameters`: ``model.names`` but for a sweep of kinds."""
        return tuple(spec.name for spec in self.matrix_parameters)

    def cell_columns(self, cell: Config) -> np.ndarray:
        """The columns of :attr:`matrix_parameters` that hold ``cell``'s parameters, in its
        model's order (``P[:, config.cell_columns(cell)]`` are the cell's rows as its kernel
        takes them)."""
        return _columns(self.matrix_parameters, cell.model.parameters)

    def summary_columns(self, cell: Config) -> np.ndarray:
        """The columns of :attr:`summaries` that hold ``cell``'s summaries, in its model's
        order."""
        return _columns(self.summaries, cell.model.summaries)

    def _every_kind(self, what: str) -> tuple[Any, ...]:
        """The model's declarations ``what`` (``"parameters"``, ``"summaries"``), then those
        of every other kind of top of a sweep over ``top.kind`` that are new, by name."""
        items = list(getattr(self.model, what))
        if isinstance(self.study, Grid) and "top.kind" in self.study.keys:
            for cell in self.cells:
                names = {item.name for item in items}
                items += [item for item in getattr(cell.model, what) if item.name not in names]
        return tuple(items)


def _columns(every: tuple[Any, ...], own: tuple[Any, ...]) -> np.ndarray:
    """Where each of ``own``'s declarations stands among ``every``'s, by name."""
    index = {item.name: j for j, item in enumerate(every)}
    return np.array([index[item.name] for item in own], dtype=np.intp)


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
    command that only reads the model (``drillmc modes``). The steps are those of
    :func:`~drillmc.config.validate._fields`; a study's design is read before them and checked
    against the configuration after (:func:`_check_study`)."""
    study = design.from_table(raw["study"]) if "study" in raw else None
    raw = {s: table for s, table in raw.items() if s != "study"}
    config = Config(
        **_fields(
            raw,
            explicit_samples=explicit_samples,
            tables=tables,
            table_values=table_values,
            drive_values=drive_values,
            numerics=numerics,
        )
    )
    if study is not None:
        config = replace(config, study=study)
        _check_study(config)
    return config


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
    if isinstance(study, Grid):  # by the grid's own key, before its table is read back
        _check_choices(study)
    raw = config.to_dict()
    raw["study"] = study.to_table()
    raw["simulation"]["n_samples"] = study.rows(config.n_samples)
    raw["output"]["trajectories"] = False
    return _validate(raw, explicit_samples=True, drive_values=config.drive_values)


def _check_study(config: Config) -> None:
    """Refuse a study whose design does not fit its configuration."""
    study = config.study
    if any(p.sample_values is not None for p in config.parameters.values()):
        raise ConfigError("study", "a study draws its samples; it cannot use a parameter table")
    if (
        study.rows(config.n_samples) != config.n_samples
        if isinstance(study, Saltelli)
        else config.n_samples % study.n_cells
    ):
        raise ConfigError(
            "simulation.n_samples",
            f"{config.n_samples:,} rows do not fit the study's design of "
            + (
                f"{study.rows():,} rows"
                if isinstance(study, Saltelli)
                else f"{study.n_cells:,} cells (a whole number of samples per cell)"
            ),
        )
    if isinstance(study, Saltelli):
        drawn = tuple(n for n, p in config.parameters.items() if p.is_random)
        if study.names != drawn:
            raise ConfigError(
                "study.parameters",
                f"{list(study.names)} are not the configuration's random parameters {list(drawn)}",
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


#: The section of each attribute that :meth:`Config.replace` may change.
_SECTION_OF = {
    key: section for section, table in DEFAULTS.items() if section != "parameters" for key in table
} | {"speeds": "output"}

"""Validation: a raw configuration (its paths absolute, its study taken out) checked step by
step into the fields of a :class:`~drillmc.config.configuration.Config`.

:func:`_fields` takes the steps in turn, and the first that fails raises, keyed by the setting
it names: the sections and keys known, the defaults merged in, each parameter read as its kind,
the scalar settings, the output grid, a parameter table's rows, the chunks, the physics, the
step size, the measured drive and the initial state.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..laws import LAWS
from ..models.chain import Chain
from ..models.sections import KINDS, read_sections
from ..models.tuning import NO_TUNING, TUNINGS
from ..models.tuning import tune as tune_gains
from ..sensors import from_table as sensors_from_table
from .defaults import (
    COMPRESSIONS,
    DEFAULTS,
    DTYPES,
    MAX_CHUNK,
    MAX_CHUNK_BYTES,
    MAX_REFINE,
    MAX_SAMPLES,
    MAX_STEPS_PER_OUTPUT,
    MAX_TIMES,
    OWN_SECTIONS,
    SAMPLERS,
    SENSORS_SECTION,
    SHAPES,
    SPEEDS,
    STEP_AT,
)
from .drive import Drive, _drive
from .kinds import Fixed, Parameter
from .parameters import _check_physics, _parameter, parameter_defaults
from .stability import (
    _check_finite_rates,
    _check_initial_state,
    _check_step_size,
    _initial_state,
)
from .tables import _TableFile
from .values import (
    _boolean,
    _choice,
    _is_multiple,
    _list,
    _number,
    _positive,
    _positive_int,
    _short_key,
    check_seed,
)


def _fields(
    raw: dict[str, Any],
    *,
    explicit_samples: bool,
    tables: dict[str, _TableFile] | None = None,
    table_values: Mapping[str, np.ndarray] | None = None,
    drive_values: tuple[np.ndarray, ...] | None = None,
    numerics: bool = True,
) -> dict[str, Any]:
    """Every field of a :class:`~drillmc.config.configuration.Config` but its ``study``, from
    ``raw`` (its paths absolute, no ``[study]``); ``tables``: the parameter tables read
    already, by resolved path (and those read here are added); ``numerics=False`` leaves out
    the checks of the integration (the step's size and stability, the output grid, the
    chunks), for a command that only reads the model (``drillmc modes``)."""
    sections = read_sections(raw)
    model = sections.model
    defaults = parameter_defaults(sections)
    _check_known(raw, defaults, model)
    merged = _merged(raw, defaults, model)

    tables = {} if tables is None else tables
    used: set[str] = set()
    # where the user gave each parameter: [parameters] overrides the model's sections
    # a parameter given nowhere is the setting of the section that declares it (top.lp)
    declared = {} if model.paper else _setting_keys(model)
    keys = declared | sections.keys
    keys |= {name: f"parameters.{name}" for name in raw.get("parameters", {})}
    parameters = {
        name: _parameter(
            keys.get(name, f"parameters.{name}"),
            merged["parameters"][name],
            tables,
            used,
            table_values,
            model.names,
            name,
        )
        for name in model.names
    }
    tune = _tune(raw, parameters, model, keys)
    fields = _settings(merged)
    t_end, dt, output_dt = fields["t_end"], fields["dt"], fields["output_dt"]
    refine, refine_speed = fields["refine"], fields["refine_speed"]
    if numerics:
        _check_output_grid(t_end, dt, output_dt)
    if used:
        fields["n_samples"] = _table_rows(tables, used, fields["n_samples"], explicit_samples)
    if numerics:
        _check_chunk(
            fields["chunk_samples"],
            fields["chunk_times"],
            fields["n_samples"],
            round(t_end / output_dt) + 1,
            fields["dtype"],
        )

    _check_physics(parameters, model, fields["shape"], keys)
    if numerics:
        _check_step_size(parameters, dt, refine, refine_speed, model, keys)
    elif not model.paper:  # the model alone (drillmc modes): its rates still within floats
        _check_finite_rates(parameters, model, keys)
    drive = _drive(merged["drive"], t_end, dt, drive_values)
    if drive is not None and drive.wob is not None:
        _check_wob(drive, parameters, model, dt, refine, refine_speed, keys)
    start = _start(merged["drive"], parameters, model, dt)
    return (
        fields
        | start
        | {
            "parameters": parameters,
            "drive": drive,
            "model": model,
            "geometry": _geometry_table(raw),
            "sensors": sensors_from_table(raw.get(SENSORS_SECTION)),
            "tune": tune,
            "top_kinds": sections.kinds,
        }
    )


def _setting_keys(model: Chain) -> dict[str, str]:
    """Each parameter of the model's top and law by its section's setting (``tau_lp`` ->
    ``top.lp``, ``gamma_b`` -> ``bit.gamma_b``): where a user would give it."""
    return {f"{spec.name}": f"top.{spec.setting}" for spec in model.top.parameters} | {
        spec.name: f"bit.{spec.setting}" for spec in model.law.parameters
    }


def _tune(
    raw: dict[str, Any], parameters: dict[str, Parameter], model: Chain, keys: dict[str, str]
) -> str | None:
    """``[top] tune`` (or the top's kind's own, ``[top.kinds.KIND] tune``): the controller's
    gains from the string at its parameters' means (:func:`drillmc.models.tuning.tune`), set
    into ``parameters`` in place of any given (and ``keys`` pointed at the tune's key). Returns
    ``[top]``'s own ``tune`` as given (``None``: none), which every kind of a grid's cells
    inherits (a top without gains has no ``tune``:
    :func:`drillmc.models.sections.read_sections` refuses it)."""
    top = raw.get("top", {}) if isinstance(raw.get("top"), dict) else {}
    own = top.get(KINDS, {}).get(model.top.kind, {})
    given = top.get("tune")
    for how, key in ((given, "top.tune"), (own.get("tune"), f"top.{KINDS}.{model.top.kind}.tune")):
        if how is not None and (not isinstance(how, str) or how not in (*TUNINGS, NO_TUNING)):
            raise ConfigError(
                key, f"{how!r} is not a tuning; allowed: {', '.join((*TUNINGS, NO_TUNING))}"
            )
    key = f"top.{KINDS}.{model.top.kind}.tune" if "tune" in own else "top.tune"
    how = own.get("tune", given)
    if how is None or how == NO_TUNING:
        return given
    centres = {
        name: float(p.centre() if p.sample_values is None else np.mean(p.sample_values))
        for name, p in parameters.items()
    }
    sections = (_geometry_table(raw) or {}).get("sections")
    tuning = tune_gains(model, centres, how, sections[0] if sections else None)
    for name, value in tuning.gains.items():
        parameters[name] = Fixed(float(value))
        keys[name] = key
    return given


def _check_known(raw: dict[str, Any], defaults: dict[str, Any], model: Chain) -> None:
    """Refuse a section, a key or a parameter that no setting names (``defaults``: the model's
    parameters, :func:`~drillmc.config.parameters.parameter_defaults`), and a section that is
    not a table."""
    for section in raw:
        if section in OWN_SECTIONS:
            continue  # read_sections and sensors_from_table check them
        if section not in DEFAULTS:
            raise ConfigError(
                _short_key(section),
                f"unknown section; allowed: {_list((*DEFAULTS, *OWN_SECTIONS))}",
            )
        if not isinstance(raw[section], dict):
            raise ConfigError(section, "expected a table")
        for key in raw[section]:
            if key not in (defaults if section == "parameters" else DEFAULTS[section]):
                allowed = model.names if section == "parameters" else DEFAULTS[section]
                what = "parameter" if section == "parameters" else "key"
                raise ConfigError(
                    f"{section}.{_short_key(key)}", f"unknown {what}; allowed: {_list(allowed)}"
                )


def _merged(raw: dict[str, Any], defaults: dict[str, Any], model: Chain) -> dict[str, Any]:
    """Every section's defaults with ``raw``'s values over them (``defaults``: the model's
    parameters'); a parameter that has no value yet (a chain's per-inertia one) is refused."""
    merged = {s: {**copy.deepcopy(DEFAULTS[s]), **raw.get(s, {})} for s in DEFAULTS}
    merged["parameters"] = {**copy.deepcopy(defaults), **raw.get("parameters", {})}
    for name, value in merged["parameters"].items():
        if value is None:
            source = next(k for k, names in model.string_names.items() if name in names)
            raise ConfigError(
                f"parameters.{name}",
                f"missing; give it in string.{source} (a "
                f"list, top to bottom) or as parameters.{name}",
            )
    return merged


def _settings(merged: dict[str, Any]) -> dict[str, Any]:
    """The settings of ``[transition]``, ``[simulation]`` and ``[output]``, each checked, in
    this order, by the names of their :class:`~drillmc.config.configuration.Config` fields."""
    tr, sim, out = merged["transition"], merged["simulation"], merged["output"]
    fields = {
        "shape": _choice("transition.shape", tr["shape"], SHAPES),
        "step_at": _choice("transition.step_at", tr["step_at"], STEP_AT),
        "t_end": _positive("simulation.t_end", sim["t_end"]),
        "dt": _positive("simulation.dt", sim["dt"]),
        "output_dt": _positive("simulation.output_dt", sim["output_dt"]),
        "n_samples": _positive_int("simulation.n_samples", sim["n_samples"], MAX_SAMPLES),
        "seed": check_seed("simulation.seed", sim["seed"]),
        "refine": _positive_int("simulation.refine", sim["refine"], MAX_REFINE),
        "refine_speed": _number("simulation.refine_speed", sim["refine_speed"]),
    }
    if fields["refine_speed"] < 0:
        raise ConfigError("simulation.refine_speed", "must be >= 0 rad/s")
    return fields | {
        "sampler": _choice("simulation.sampler", sim["sampler"], SAMPLERS),
        "dtype": _choice("output.dtype", out["dtype"], DTYPES),
        "compression": _choice("output.compression", out["compression"], COMPRESSIONS),
        "chunk_samples": _positive_int("output.chunk_samples", out["chunk_samples"], MAX_CHUNK),
        "chunk_times": _positive_int("output.chunk_times", out["chunk_times"], MAX_CHUNK),
        "fsync": _boolean("output.fsync", out["fsync"]),
        "trajectories": _boolean("output.trajectories", out["trajectories"]),
        "speeds": _choice("output.speeds", out["speeds"], SPEEDS),
    }


def _check_output_grid(t_end: float, dt: float, output_dt: float) -> None:
    """Refuse an output grid that is not whole steps, nor whole output intervals up to
    ``t_end``, or that has too many of either."""
    if output_dt / dt > MAX_STEPS_PER_OUTPUT:
        raise ConfigError(
            "simulation.dt",
            f"{dt} s makes {output_dt / dt:.3g} steps per output interval; at most "
            f"{MAX_STEPS_PER_OUTPUT:,} are allowed (raise simulation.dt or lower output_dt)",
        )
    if not _is_multiple(output_dt, dt):
        raise ConfigError(
            "simulation.output_dt",
            f"{output_dt} s is not a whole multiple of simulation.dt = {dt} s",
        )
    if t_end / output_dt >= MAX_TIMES:
        raise ConfigError(
            "simulation.t_end",
            f"{t_end} s makes {t_end / output_dt:.3g} output times; at most {MAX_TIMES:,} "
            "are allowed",
        )
    if not _is_multiple(t_end, output_dt):
        raise ConfigError(
            "simulation.t_end",
            f"{t_end} s is not a whole multiple of simulation.output_dt = {output_dt} s",
        )


def _table_rows(
    tables: dict[str, _TableFile], used: set[str], n_samples: int, explicit_samples: bool
) -> int:
    """The sample count of a run of tabulated parameters: the rows of the one table ``used``,
    which an explicit ``samples`` (``explicit_samples``) must not contradict."""
    (table,) = (tables[path] for path in used)
    n_rows = len(next(iter(table.columns.values())))
    if explicit_samples and n_samples != n_rows:
        raise ConfigError(
            "simulation.n_samples",
            f"{n_samples} samples asked for ({{samples}}), but the parameter table has "
            f"{n_rows} rows (one sample per row); drop {{samples}} or make them agree",
            refers=("samples",),
        )
    return n_rows


def _check_wob(
    drive: Drive,
    parameters: dict[str, Parameter],
    model: Chain,
    dt: float,
    refine: int,
    refine_speed: float,
    keys: Mapping[str, str],
) -> None:
    """Refuse a measured weight on bit (``drive.wob``) for a law that has none, and a step too
    large for RK4 at the record's largest weight on bit."""
    if model.law.layer != ("WOB",):
        scaled = ", ".join(f'"{name}"' for name, law in LAWS.items() if law.layer == ("WOB",))
        raise ConfigError(
            "drive.wob",
            f"the {model.law.name!r} law has no weight on bit; "
            f"a measured WOB drives a law scaled by it ([bit] law = {scaled})",
        )
    largest = Fixed(float(np.max(drive.wob)))  # the step's check at the record's largest
    _check_step_size(
        parameters | {"WOB1": largest, "WOB2": largest}, dt, refine, refine_speed, model, keys
    )


def _start(
    table: dict[str, Any], parameters: dict[str, Parameter], model: Chain, dt: float
) -> dict[str, Any]:
    """The state at ``t = 0`` from the ``[drive]`` table (``initial_bit_speed``,
    ``initial_twist``, ``initial_state``, by their field names), refused where the kernel could
    not integrate it (:func:`~drillmc.config.stability.state_limit`)."""
    initial_bit_speed = _number("drive.initial_bit_speed", table["initial_bit_speed"])
    initial_twist = _number("drive.initial_twist", table["initial_twist"])
    initial_state = _initial_state(table["initial_state"], model)
    if initial_state or initial_bit_speed or initial_twist:
        _check_initial_state(
            initial_state, initial_bit_speed, initial_twist, parameters, model, dt
        )
    return {
        "initial_bit_speed": initial_bit_speed,
        "initial_twist": initial_twist,
        "initial_state": initial_state,
    }


def _geometry_table(raw: dict[str, Any]) -> dict[str, Any] | None:
    """The ``[string]`` table of a string given as geometry sections, as written (``None``:
    lists, or the paper's model)."""
    table = raw.get("string", {})
    if not isinstance(table, dict) or "sections" not in table:
        return None
    return {key: copy.deepcopy(table[key]) for key in ("sections", "bit_inertia") if key in table}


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

"""Loading: a TOML file (or the nested dictionary it gives) read, overridden (``--set``,
``--samples``, ``--seed``, ``--parameters``, ``--deterministic``) and only then validated into
a :class:`~drillmc.config.configuration.Config`.

Every path a configuration can name (:data:`~drillmc.config.defaults.PATH_KEYS`) is made
absolute once, here, where it enters: given on the command line it is relative to the working
directory, written in a file to that file's directory (:mod:`drillmc.datafile`). A
configuration built from files is read back from its stored form, as a result's reader would,
before it is returned (:func:`config_from_dict`).
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import datafile
from ..errors import ConfigError
from ..models.sections import read_sections
from .configuration import Config, _validate
from .defaults import MAX_CONFIG_BYTES
from .kinds import Fixed, Parameter
from .overrides import parse_override, set_key
from .tables import _read_table, _TableFile
from .values import _check_nesting, _section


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
        table = _read_table(parameter_table, "parameter_table", read_sections(raw).model.names)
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
        raise ConfigError(
            "config", "its stored form would read back as another configuration; nothing is run"
        )


def _read_toml(path: Path) -> dict[str, Any]:
    file = datafile.read(
        path,
        "config",
        "a TOML file",
        largest=MAX_CONFIG_BYTES,
        why="; a configuration is a few kB (give the parameter table as a CSV file)",
    )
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


def _deterministic(config: Config) -> Config:
    """One sample, every parameter fixed at its kind's centre (a table has none)."""
    parameters: dict[str, Parameter] = {
        name: Fixed(float(p.centre())) for name, p in config.parameters.items()
    }
    return replace(config, parameters=parameters, n_samples=1)

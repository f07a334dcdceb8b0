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

One concept a module, each importing only those below it:

- :mod:`~drillmc.config.load`: a file or dictionary read, overridden, validated and read back;
- :mod:`~drillmc.config.configuration`: :class:`Config`, remade validated (``replace``, a
  sweep's ``cells``, :func:`with_study`);
- :mod:`~drillmc.config.validate`: the steps of validation, in order;
- :mod:`~drillmc.config.axes`: a sweep's grid axes set in a cell and checked;
- :mod:`~drillmc.config.overrides`: ``--set KEY=VALUE`` read and set;
- :mod:`~drillmc.config.parameters`: a parameter's setting read as its kind, the physics checked;
- :mod:`~drillmc.config.stability`: the step RK4 can take and the state it can integrate;
- :mod:`~drillmc.config.drive`: a measured top drive (:class:`Drive`), its record's knots;
- :mod:`~drillmc.config.tables`: CSV parameter tables, and their values given back;
- :mod:`~drillmc.config.kinds`: the parameter kinds (:class:`ParameterKind`);
- :mod:`~drillmc.config.values`: a user's values checked, and shown in messages;
- :mod:`~drillmc.config.defaults`: the defaults, sections, choices and limits;
- :mod:`~drillmc.config.toml`: a configuration written as TOML.

The names below are the package's, as they were when it was one module.
"""

# The paper's model, which the configuration's default is (drillmc.models.chain).
from ..models.chain import PAPER as PAPER

# The parameters' names (in the matrix's column order), UDUNITS units and long names live in
# drillmc.schema; they are re-exported here, where most of the package has imported them from.
from ..schema import PARAMETER_LONG_NAMES, PARAMETER_NAMES, PARAMETER_UNITS
from .configuration import Config, with_study
from .defaults import (
    COMPRESSIONS,
    DEFAULTS,
    DTYPES,
    MAX_CHUNK,
    MAX_CHUNK_BYTES,
    MAX_CONFIG_BYTES,
    MAX_NESTING,
    MAX_REFINE,
    MAX_SAMPLES,
    MAX_SEED,
    MAX_STEPS_PER_OUTPUT,
    MAX_TIMES,
    MODEL_SECTIONS,
    OWN_SECTIONS,
    PATH_KEYS,
    SAMPLERS,
    SENSORS_SECTION,
    SHAPES,
    SPEEDS,
    STEP_AT,
    UNBOUNDED,
)
from .drive import Drive
from .kinds import Fixed, Parameter, ParameterKind, Tabulated, TruncNormal, Uniform
from .load import config_from_dict, load_config
from .overrides import parse_override, set_key
from .parameters import parameter_defaults
from .stability import MAX_STATE, growth_rate_bound, state_limit
from .tables import read_parameter_table
from .toml import dumps_toml
from .values import check_seed

__all__ = [
    "COMPRESSIONS",
    "DEFAULTS",
    "DTYPES",
    "MAX_CHUNK",
    "MAX_CHUNK_BYTES",
    "MAX_CONFIG_BYTES",
    "MAX_NESTING",
    "MAX_REFINE",
    "MAX_SAMPLES",
    "MAX_SEED",
    "MAX_STATE",
    "MAX_STEPS_PER_OUTPUT",
    "MAX_TIMES",
    "MODEL_SECTIONS",
    "OWN_SECTIONS",
    "PARAMETER_LONG_NAMES",
    "PARAMETER_NAMES",
    "PARAMETER_UNITS",
    "PATH_KEYS",
    "SAMPLERS",
    "SENSORS_SECTION",
    "SHAPES",
    "SPEEDS",
    "STEP_AT",
    "UNBOUNDED",
    "Config",
    "Drive",
    "Fixed",
    "Parameter",
    "ParameterKind",
    "Tabulated",
    "TruncNormal",
    "Uniform",
    "check_seed",
    "config_from_dict",
    "dumps_toml",
    "growth_rate_bound",
    "load_config",
    "parameter_defaults",
    "parse_override",
    "read_parameter_table",
    "set_key",
    "state_limit",
    "with_study",
]

"""Every setting of a configuration, declared once: its section and key, default, kind (what is
checked), units and meaning.

Numba-free and nearly import-free, at the bottom of the package with :mod:`drillmc.schema`:
:mod:`drillmc.config` validates each setting by its declaration, and the configuration reference
(:mod:`drillmc.reference`, the docs site's; a test checks every key is there) is generated from
here and from the model's own declarations (:mod:`drillmc.models`, :mod:`drillmc.tops`,
:mod:`drillmc.laws`), which declare the model's sections and parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: Bounds that keep every count a machine integer (and a run from being unending by mistake).
MAX_SAMPLES = 2**40
MAX_REFINE = 1024
MAX_CHUNK = 2**24
#: The seeds every seeded command takes: 0 to 2**64 - 1.
MAX_SEED = 2**64 - 1


@dataclass(frozen=True)
class Setting:
    """One setting.

    Attributes
    ----------
    section, key
        Where it is set: ``[section] key = ...``, ``--set section.key=...``.
    default
        Its value when not given.
    kind
        What it must be: ``"positive"`` (a number > 0), ``"number"``, ``"non_negative"``,
        ``"count"`` (an integer from 1 to ``largest``), ``"seed"``, ``"bool"``, ``"choice"``
        (one of ``choices``), ``"path"`` (a file, relative to the configuration's directory),
        ``"text"``, ``"table"`` (of names), ``"numbers"`` (a list of numbers).
    units
        UDUNITS units (``""``: none).
    meaning
        What it does, in a sentence.
    choices
        The allowed values of a ``"choice"``.
    largest
        The largest ``"count"``.
    """

    section: str
    key: str
    default: Any
    kind: str
    units: str
    meaning: str
    choices: tuple[str, ...] = ()
    largest: int = 0

    @property
    def dotted(self) -> str:
        return f"{self.section}.{self.key}"


SETTINGS: tuple[Setting, ...] = (
    Setting(
        "transition",
        "shape",
        "step",
        "choice",
        "",
        "how the rock's torques pass from layer 1 to layer 2: one jump, or a ramp from t1 to t2",
        choices=("step", "linear"),
    ),
    Setting(
        "transition",
        "step_at",
        "midpoint",
        "choice",
        "",
        "where a step jumps: (t1 + t2)/2, t1 or t2",
        choices=("midpoint", "t1", "t2"),
    ),
    Setting("simulation", "t_end", 100.0, "positive", "s", "simulated time, from 0"),
    Setting("simulation", "dt", 0.01, "positive", "s", "the integration step"),
    Setting(
        "simulation",
        "output_dt",
        0.01,
        "positive",
        "s",
        "spacing of the output grid, a whole multiple of dt",
    ),
    Setting(
        "simulation", "n_samples", 10000, "count", "1", "Monte Carlo samples", largest=MAX_SAMPLES
    ),
    Setting(
        "simulation",
        "seed",
        20171203,
        "seed",
        "1",
        f"seed of the parameter matrix, 0 to {MAX_SEED}",
    ),
    Setting(
        "simulation",
        "refine",
        16,
        "count",
        "1",
        "the step is cut in this many parts while |bit speed| < refine_speed",
        largest=MAX_REFINE,
    ),
    Setting(
        "simulation",
        "refine_speed",
        4.0,
        "non_negative",
        "rad/s",
        "below this bit speed the step is refined (0: never)",
    ),
    Setting(
        "simulation",
        "sampler",
        "random",
        "choice",
        "",
        "pseudo-random streams, one per parameter, or one scrambled Sobol sequence "
        "(quasi-Monte Carlo)",
        choices=("random", "sobol"),
    ),
    Setting(
        "output",
        "dtype",
        "float32",
        "choice",
        "",
        "the trajectories' stored type",
        choices=("float32", "float64"),
    ),
    Setting(
        "output",
        "compression",
        "none",
        "choice",
        "",
        "gzip (deflate, every HDF5 reader has it) or none",
        choices=("none", "gzip"),
    ),
    Setting(
        "output",
        "chunk_samples",
        128,
        "count",
        "1",
        "samples per HDF5 chunk, and the kernel's block",
        largest=MAX_CHUNK,
    ),
    Setting(
        "output",
        "chunk_times",
        1024,
        "count",
        "1",
        "output times per HDF5 chunk",
        largest=MAX_CHUNK,
    ),
    Setting(
        "output",
        "fsync",
        False,
        "bool",
        "",
        "fsync every block before recording it (survives a power loss; slower)",
    ),
    Setting(
        "output",
        "trajectories",
        True,
        "bool",
        "",
        "store every output time; false stores the parameters and summaries only",
    ),
    Setting(
        "output",
        "speeds",
        "bit",
        "choice",
        "",
        "the bit's speed only, or every inertia's (a chain: /speed (sample, inertia, time))",
        choices=("bit", "all"),
    ),
    Setting(
        "drive",
        "top_speed",
        "",
        "path",
        "",
        'a measured top speed (CSV or .mat record) replacing parameters.Omega; "": none',
    ),
    Setting(
        "drive",
        "sha256",
        "",
        "text",
        "",
        "the SHA-256 of the record's bytes, written by drillmc when it reads the record; "
        "a record that no longer matches a given one is refused",
    ),
    Setting("drive", "start", 0.0, "number", "s", "the record's time at the run's t = 0"),
    Setting(
        "drive",
        "columns",
        {},
        "table",
        "",
        "the record's names of time and top_speed, where they differ",
    ),
    Setting(
        "drive",
        "speed_unit",
        "rad/s",
        "choice",
        "",
        "the record's unit of speed",
        choices=("rad/s", "rpm"),
    ),
    Setting(
        "drive",
        "wob",
        False,
        "bool",
        "",
        "the record's weight on bit (its signal wob [N], named by columns) drives the "
        "field law's WOB, piecewise linear between its samples, replacing WOB1 and WOB2",
    ),
    Setting("drive", "initial_bit_speed", 0.0, "number", "rad/s", "the bit's speed at t = 0"),
    Setting("drive", "initial_twist", 0.0, "number", "rad", "the string's twist at t = 0"),
    Setting(
        "drive",
        "initial_state",
        [],
        "numbers",
        "",
        "a chain's whole state at t = 0 (twists [rad], speeds [rad/s], the top's rows, as "
        "the chain kernel orders them), replacing initial_bit_speed and initial_twist; [] "
        "none (a chain calibration writes it)",
    ),
)

#: Settings whose values are names, not numbers, and which a grid may still sweep
#: (``--grid top.kind=pi,soft_speed,z_torque``): each value a choice of the setting
#: (:mod:`drillmc.design`; a kind of top changes the cell's model, :mod:`drillmc.models.sections`).
CATEGORICAL = ("top.kind", "top.tune")

#: The settings by section, in order.
SECTIONS: dict[str, dict[str, Setting]] = {}
for _s in SETTINGS:
    SECTIONS.setdefault(_s.section, {})[_s.key] = _s


def defaults() -> dict[str, dict[str, Any]]:
    """Every declared setting's default, by section (fresh copies of tables)."""
    return {
        section: {
            key: (type(s.default)(s.default) if isinstance(s.default, dict | list) else s.default)
            for key, s in table.items()
        }
        for section, table in SECTIONS.items()
    }

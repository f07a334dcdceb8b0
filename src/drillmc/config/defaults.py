"""What a configuration may hold: the paper's values as every key's default, the sections, the
choices of the settings and the bounds of its counts and sizes.

The settings themselves are declared in :mod:`drillmc.settings`; this module adds the model's
parameters (docs/spec.md section 4) and the limits that only the configuration checks.
"""

from __future__ import annotations

from typing import Any

from .. import settings
from .kinds import _truncnorm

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
PATH_KEYS = (
    "parameters.<name>.file",
    "top.<key>.file",
    "bit.<key>.file",
    "string.<J|k|c|d>[i].file",
    "drive.top_speed",
)

SHAPES = settings.SECTIONS["transition"]["shape"].choices
SAMPLERS = settings.SECTIONS["simulation"]["sampler"].choices
STEP_AT = settings.SECTIONS["transition"]["step_at"].choices
DTYPES = settings.SECTIONS["output"]["dtype"].choices
COMPRESSIONS = settings.SECTIONS["output"]["compression"].choices
SPEEDS = settings.SECTIONS["output"]["speeds"].choices

"""drillmc: Monte Carlo ensembles of a drill-string's torsional stick-slip vibration while the bit
passes from one rock layer to another.

The public API, flat::

    import drillmc
    config = drillmc.load_config("configs/paper_step.toml", overrides=["parameters.c_b=0.003"])
    result = drillmc.run(config.replace(n_samples=200))       # in memory
    result.bit_speed, result.torque_on_bit, result.summary["stick_slip_after"]
    drillmc.run(config, "step.h5")                            # a chunked HDF5 file
    with drillmc.open_result("step.h5") as r: ...
"""

from ._version import __version__
from .config import PARAMETER_NAMES, Config, config_from_dict, load_config
from .ensemble import run
from .errors import ConfigError, DrillmcError, StoreError
from .kernel import SUMMARY_NAMES, integrate
from .sampling import parameter_matrix
from .store import Result, open_result

__all__ = [
    "PARAMETER_NAMES",
    "SUMMARY_NAMES",
    "Config",
    "ConfigError",
    "DrillmcError",
    "Result",
    "StoreError",
    "__version__",
    "config_from_dict",
    "integrate",
    "load_config",
    "open_result",
    "parameter_matrix",
    "run",
]

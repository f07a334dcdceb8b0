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

from typing import TYPE_CHECKING

from ._version import __version__
from .config import Config, config_from_dict, load_config
from .errors import ConfigError, DrillmcError, StoreError
from .schema import PARAMETER_NAMES, SUMMARY_NAMES
from .store import Result, open_result

if TYPE_CHECKING:
    from .ensemble import run
    from .kernel import integrate
    from .sampling import parameter_matrix

#: Imported on first use: reading a result (open_result, info, post, plot, verify) never
#: imports numba, nor scipy.
_LAZY = {"run": "ensemble", "integrate": "kernel", "parameter_matrix": "sampling"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib  # noqa: PLC0415

        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'drillmc' has no attribute {name!r}")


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

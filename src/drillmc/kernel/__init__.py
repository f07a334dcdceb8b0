"""The numerics: the ensemble kernel and its parts, one concept a module (docs/spec.md section 5).

- :mod:`~drillmc.kernel.driver`: the paper model's driver, :func:`start`, :func:`initial_state`,
  :func:`advance`, :func:`summarize` and the parallel :func:`simulate_block`; the groups of
  lanes, the fast and the exact path, the output grid;
- :mod:`~drillmc.kernel.chain`: the chain driver, every other model's (one state vector a
  sample), with :mod:`~drillmc.kernel.physics` (the laws and tops compiled in);
- :mod:`~drillmc.kernel.bookkeeping`: what both drivers record, once: the run's
  :class:`Numerics`, the record at ``t = 0``, the summaries' accumulation and end, the blanking;
- :mod:`~drillmc.kernel.blocks`: a block of any model through its driver, and
  :func:`integrate` (``drillmc.integrate``), any model's samples over the whole grid;
- :mod:`~drillmc.kernel.layout`: the rows and columns of the kernel's arrays, from
  :mod:`drillmc.schema` (checked on import);
- :mod:`~drillmc.kernel.rk4`: the slip equations and the RK4 stages;
- :mod:`~drillmc.kernel.karnopp`: the stick/slip switches as exact mode changes;
- :mod:`~drillmc.kernel.profile`: the rock transition;
- :mod:`~drillmc.kernel.top_drive`: the top drive, constant or a measured table;
- :mod:`~drillmc.kernel.fastexp`: the vectorisable ``exp``;
- :mod:`~drillmc.kernel._jit`: the numba options every kernel function is compiled with.
"""

from ..schema import SUMMARY_NAMES
from .blocks import Integration, integrate
from .bookkeeping import Numerics, numerics
from .driver import (
    advance,
    initial_state,
    simulate_block,
    start,
    summarize,
)
from .layout import LANES, N_STATE

__all__ = [
    "LANES",
    "N_STATE",
    "SUMMARY_NAMES",
    "Integration",
    "Numerics",
    "advance",
    "initial_state",
    "integrate",
    "numerics",
    "simulate_block",
    "start",
    "summarize",
]

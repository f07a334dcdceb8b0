"""``demo_lag``, a plugin's copy of drillmc's ``lag`` (``drillmc/sensors/lag.py`` under another
name, its imports made absolute, its instrument the module's ``SENSOR``): a first-order
instrument, a time constant ``tau`` [s] per channel (``tau_torque``, ``tau_speed``):

    tau dy/dt = x - y,        y(0) = x(0)

(docs/spec.md section 9; ``tau = 0``: ``y = x``). On the record's grid it is solved exactly for
an input linear between samples (a first-order hold), so its only error is that of the linear
interpolation between the model's output samples::

    a = exp(-h/tau)
    y_(n+1) = a y_n + (1 - a) x_n + (1 - (tau/h)(1 - a)) (x_(n+1) - x_n)
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from drillmc.sensors.base import Instrument, linear_filter
from drillmc.spec import non_negative

PARAMETERS = (non_negative("tau", "s", "first-order lag's time constant", 0.0),)


def coefficients(tau: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The lag's exact first-order-hold filter ``(b, a)`` for a step ``h`` [s]."""
    if tau <= 0.0:
        return np.array([1.0, 0.0]), np.array([1.0, 0.0])
    a = math.exp(-h / tau)
    b0 = 1.0 - (tau / h) * -math.expm1(-h / tau)
    return np.array([b0, (1.0 - a) - b0]), np.array([1.0, -a])


def respond(x: np.ndarray, dt: float, values: Mapping[str, np.ndarray]) -> np.ndarray:
    """Rows of ``x`` through lags of ``values["tau"]`` (one a row) [s]."""
    tau = np.broadcast_to(np.asarray(values["tau"], float), (np.atleast_2d(x).shape[0],))
    return linear_filter(x, lambda r: coefficients(float(tau[r]), dt))


SENSOR = Instrument(
    name="demo_lag",
    title="a first-order lag",
    equation="tau dy/dt = x - y",
    parameters=PARAMETERS,
    bounds={"tau": (1e-4, 0.2)},
    log_scale=("tau",),
    respond=respond,
)

"""``none``: an ideal instrument, ``y = x``: each channel reports its quantity as it is (the
default, drillmc 0.9.0's)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .base import Instrument


def respond(x: np.ndarray, dt: float, values: Mapping[str, np.ndarray]) -> np.ndarray:
    """``x`` itself (a copy)."""
    return np.array(x, float)


INSTRUMENT = Instrument(
    name="none",
    title="an ideal instrument: the quantity as it is",
    equation="y = x",
    parameters=(),
    bounds={},
    log_scale=(),
    respond=respond,
)

"""``second_order``: a second-order low-pass, a cut-off ``f`` [Hz] and a damping ratio
``zeta`` per channel (``f_torque``, ``zeta_torque``, ``f_speed``, ``zeta_speed``):

    y'' + 2 zeta w_c y' + w_c^2 y = w_c^2 x,     w_c = 2 pi f,    y(0) = x(0), y'(0) = 0

(docs/spec.md section 9), an instrument's anti-aliasing filter or a torque cell's own
resonance. Solved exactly for an input linear between samples (a first-order hold,
:func:`scipy.signal.cont2discrete`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..spec import non_negative, positive
from .base import Instrument, linear_filter

PARAMETERS = (
    positive("f", "Hz", "second-order low-pass's cut-off", 100.0),
    non_negative("zeta", "1", "second-order low-pass's damping ratio", 1.0 / math.sqrt(2.0)),
)


def coefficients(f: float, zeta: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The low-pass's exact first-order-hold filter ``(b, a)`` for a step ``h`` [s]."""
    from scipy.signal import cont2discrete  # noqa: PLC0415

    wc = 2.0 * math.pi * f
    b, a, _ = cont2discrete(([wc * wc], [1.0, 2.0 * zeta * wc, wc * wc]), h, method="foh")
    return np.ravel(b), np.ravel(a)


def respond(x: np.ndarray, dt: float, values: Mapping[str, np.ndarray]) -> np.ndarray:
    """Rows of ``x`` through low-passes of ``values["f"]`` [Hz], ``values["zeta"]``."""
    n = np.atleast_2d(x).shape[0]
    f = np.broadcast_to(np.asarray(values["f"], float), (n,))
    zeta = np.broadcast_to(np.asarray(values["zeta"], float), (n,))
    return linear_filter(x, lambda r: coefficients(float(f[r]), float(zeta[r]), dt))


INSTRUMENT = Instrument(
    name="second_order",
    title="a second-order low-pass",
    equation="y'' + 2 zeta w_c y' + w_c^2 y = w_c^2 x, w_c = 2 pi f",
    parameters=PARAMETERS,
    bounds={"f": (5.0, 500.0), "zeta": (0.1, 2.0)},
    log_scale=("f",),
    respond=respond,
)

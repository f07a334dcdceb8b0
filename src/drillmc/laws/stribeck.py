"""``stribeck``: Karnopp's stick/slip switch with a Stribeck curve:

    T_b = T_cb + (T_sb - T_cb) * exp(-(|w| / w_s)^delta)

``delta = 1`` is ``karnopp_exp`` with ``gamma_b = 1/w_s``; ``delta = 2`` is the Gaussian
Stribeck curve. In the slip equations ``(x / w_s)^delta`` is continued to ``x < 0`` as
``sign(x) |x / w_s|^delta``, smooth through zero for ``delta >= 1`` (RK4's stages overshoot zero
before the zero-speed instant is located).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ..spec import ParameterSpec, columns, positive
from .base import Law

PARAMETERS = (
    positive("w_s", "rad/s", "Stribeck speed of the slip torque's fall", 1.0 / 0.9),
    ParameterSpec("delta", "1", "Stribeck exponent (1: exponential decay)", 1.0, 1.0),
)
StribeckColumns = columns("StribeckColumns", PARAMETERS, __name__)


def slip_torque(law: StribeckColumns, p, x: float, T_cb: float, T_sb: float) -> float:
    """``T_cb + (T_sb - T_cb) exp(-(x/w_s)^delta)`` [N m], odd-continued below ``x = 0``."""
    u = x / p[law.w_s]
    return T_cb + (T_sb - T_cb) * math.exp(-math.copysign(abs(u) ** p[law.delta], u))


def steepest_fall(values: Mapping[str, float], T_cb: float, T_sb: float) -> float:
    """``(T_sb - T_cb)/w_s`` times the largest ``delta u^(delta-1) exp(-u^delta)`` over
    ``u >= 0``, at ``u^delta = (delta - 1)/delta`` (at ``u = 0`` for ``delta = 1``)."""
    delta = values["delta"]
    u = ((delta - 1.0) / delta) ** (1.0 / delta) if delta > 1.0 else 0.0
    peak = delta * u ** (delta - 1.0) * math.exp(-(u**delta)) if delta > 1.0 else 1.0
    return max((T_sb - T_cb) / values["w_s"] * peak, 0.0)


LAW = Law(
    name="stribeck",
    title="Karnopp's switch, slip torque on a Stribeck curve",
    equation="T_b = T_cb + (T_sb - T_cb) exp(-(|w|/w_s)^delta)",
    parameters=PARAMETERS,
    layer=("T_cb", "T_sb"),
    sticks=True,
    columns=StribeckColumns,
    slip_torque=slip_torque,
    steepest_fall=steepest_fall,
    idle=("w_s", "delta"),
)

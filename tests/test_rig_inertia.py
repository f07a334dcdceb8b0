"""The bit's inertia read off the rig record (``benchmarks.rig_inertia``, issue 28): the
regression recovers a string it is given, and the rig comparison's lower bound on every
candidate's bit inertia is the record's own lowest estimate, rounded down."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import rig_inertia as ri
from drillmc.measurement import Measurement, read_measurement


def _synthetic(k: float, c: float, J_b: float, T_0: float) -> Measurement:
    """A record whose torque is exactly ``k theta + c (w_top - w_bit) - J_b dw_bit/dt + T_0``,
    its speeds slow (a few Hz, far below the regression's 50 Hz low-pass)."""
    dt = 1e-3
    t = np.arange(0.0, 8.0, dt)
    w_top = 5.0 + 0.3 * np.sin(1.1 * t)
    w_bit = 5.0 + 4.0 * np.sin(2 * np.pi * 2.7 * t) + np.cos(2 * np.pi * 0.9 * t)
    acc = 4.0 * 2 * np.pi * 2.7 * np.cos(2 * np.pi * 2.7 * t) - 2 * np.pi * 0.9 * np.sin(
        2 * np.pi * 0.9 * t
    )
    theta = np.cumsum(w_top - w_bit) * dt
    torque = k * theta + c * (w_top - w_bit) - J_b * acc + T_0
    return Measurement(t, w_top, w_bit, torque, "synthetic")


def test_the_regression_recovers_a_known_string():
    r = ri.regress(_synthetic(3.0, 0.05, 2.3e-3, 1.7), (2.0, 6.0))
    assert r.k == pytest.approx(3.0, rel=1e-4)
    assert r.c == pytest.approx(0.05, rel=1e-3)
    assert r.J_b == pytest.approx(2.3e-3, rel=1e-3)
    assert r.r2 > 0.999999


def test_a_lag_on_the_regressors_is_the_instrument_s():
    """Through a lag, the regression fits the lagged signals: a record whose torque is the
    string's through a 10 ms lag is fitted best, and recovers the string, at that lag."""
    from scipy.signal import lfilter

    record = _synthetic(3.0, 0.05, 2.3e-3, 1.7)
    a = record.dt / (0.010 + record.dt)
    T = record.torque_on_bit
    lagged = lfilter([a], [1.0, a - 1.0], T - T[0]) + T[0]
    record = Measurement(record.time, record.top_speed, record.bit_speed, lagged, "lagged")
    fits = {tau: ri.regress(record, (2.0, 6.0), tau) for tau in ri.LAGS}
    assert max(fits, key=lambda tau: fits[tau].r2) == 0.010
    assert fits[0.010].J_b == pytest.approx(2.3e-3, rel=1e-3)


def test_the_comparison_s_bound_is_the_record_s_lowest_estimate():
    rows = ri.table(read_measurement(ri.RECORD, columns=ri.COLUMNS, speed_unit="rpm"))
    assert len(rows) == len(ri.LAGS) * len(ri.WINDOWS) == 24
    lowest = min(r.J_b for r in rows.values())
    assert ri.BIT_INERTIA_LOW <= lowest <= 1.05 * ri.BIT_INERTIA_LOW  # the data's, rounded down
    assert min(r.r2 for r in rows.values()) > 0.79  # the regression describes the channel

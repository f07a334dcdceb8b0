"""The bit's inertia, read off the rig record: ``python -m benchmarks.rig_inertia``.

The record's torque channel carries an inertia term: regressed over a window as

    T(t) ~ k theta + c (w_top - w_bit) - J_b dw_bit/dt + T_0,

with ``theta`` the twist integrated from the two speed channels, the torque is what a torque
measured below the bit's inertia reads (issue 28: ``T_fb = T_string - c_b w_b - J_b
dw_b/dt``), and ``J_b`` [kg m^2] is the inertia between the torque's sensor and the rock.
This prints ``k``, ``c``, ``J_b`` and R^2 over each 4-s window of 33-57 s, with the regressors
as they are and through a first-order lag of 5, 10 and 20 ms (an instrument's, as
:mod:`drillmc.sensors` models it, started with the output equal to the input), then the lowest
``J_b`` of them all: :data:`BIT_INERTIA_LOW`, the rig comparison's lower bound on every
candidate's bit inertia, must not exceed it. The signals are low-passed at 50 Hz forward and
backward first (below the channels' 100 Hz), and the acceleration is their central difference.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from benchmarks.calibration import RECORD, record_columns

#: The record's variables by signal (``drillmc calibrate``'s ``--columns``), its speeds in rpm.
COLUMNS = record_columns()

#: The windows [s] (4 s each, the fit window's length) and the lags [s] of the regression.
WINDOWS = tuple((t, t + 4.0) for t in np.arange(33.0, 57.0, 4.0))
LAGS = (0.0, 0.005, 0.010, 0.020)
#: The low-pass of the signals before the regression [Hz].
CUTOFF = 50.0
#: The rig comparison's lower bound on a candidate's bit inertia [kg m^2]: at most the
#: smallest ``J_b`` this regression gives in any window at any lag (2.07e-3, 37-41 s, no
#: lag), rounded down; ``tests/test_rig_inertia.py`` holds it to that.
BIT_INERTIA_LOW = 2e-3


@dataclass(frozen=True)
class Regression:
    """One window's least-squares fit of the torque channel."""

    k: float
    """Stiffness [N m/rad]."""
    c: float
    """Damping [N m s/rad]."""
    J_b: float
    """The bit's inertia [kg m^2]."""
    r2: float
    """Coefficient of determination."""


def regressors(record, tau: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The regression's columns over the whole of ``record`` (a
    :class:`~drillmc.measurement.Measurement`), ``theta``, ``w_top - w_bit``, ``-dw_bit/dt``
    and 1, through a first-order lag of ``tau`` [s] (0: none), and the low-passed torque."""
    from scipy.signal import lfilter  # noqa: PLC0415

    from drillmc.measurement import low_pass  # noqa: PLC0415

    dt = record.dt
    w_top, w_bit, T = (
        low_pass(x, dt, CUTOFF) for x in (record.top_speed, record.bit_speed, record.torque_on_bit)
    )
    theta = np.cumsum(record.top_speed - record.bit_speed) * dt
    X = np.column_stack([theta, w_top - w_bit, -np.gradient(w_bit, dt), np.ones_like(theta)])
    if tau > 0.0:
        a = dt / (tau + dt)  # backward Euler of tau dy/dt = x - y, y(0) = x(0)
        X = lfilter([a], [1.0, a - 1.0], X - X[0], axis=0) + X[0]
    return X, T


def regress(record, window: tuple[float, float], tau: float = 0.0) -> Regression:
    """The regression of ``record``'s torque over ``window`` [s], the regressors through a
    first-order lag of ``tau`` [s] (0: none)."""
    return _fit(*regressors(record, tau), record.time, window)


def _fit(
    X: np.ndarray, T: np.ndarray, time: np.ndarray, window: tuple[float, float]
) -> Regression:
    """Least squares of ``T`` on the columns ``X`` over ``window`` of ``time`` [s]."""
    inside = (time >= window[0]) & (time < window[1])
    X, y = X[inside], T[inside]
    X[:, 0] -= X[:, 0].mean()
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    r2 = 1.0 - np.sum((y - X @ beta) ** 2) / np.sum((y - y.mean()) ** 2)
    return Regression(float(beta[0]), float(beta[1]), float(beta[2]), float(r2))


def table(record) -> dict[tuple[float, tuple[float, float]], Regression]:
    """Every window's regression at every lag, keyed ``(tau, window)`` (each lag's regressors
    built once)."""
    rows = {}
    for tau in LAGS:
        X, T = regressors(record, tau)
        rows |= {(tau, w): _fit(X, T, record.time, w) for w in WINDOWS}
    return rows


def bit_inertia_bound(config) -> dict[str, tuple[float, float]]:
    """The rig comparison's search bounds of ``config``'s bit inertia (its string's last
    ``J``), by name: from :data:`BIT_INERTIA_LOW` to its default upper bound [kg m^2]."""
    from drillmc.calibration.definition import default_bounds  # noqa: PLC0415

    name = config.model.string_names["J"][-1]
    return {name: (BIT_INERTIA_LOW, default_bounds(config.model)[name][1])}


def main() -> None:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.rig_inertia",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.parse_args()
    from drillmc.measurement import read_measurement  # noqa: PLC0415

    record = read_measurement(RECORD, columns=COLUMNS, speed_unit="rpm")
    rows = table(record)
    print("| lag [ms] | window [s] | k [N m/rad] | c [N m s/rad] | J_b [kg m^2] | R^2 |")
    print("|---|---|---|---|---|---|")
    for (tau, (t0, t1)), r in rows.items():
        print(
            f"| {1e3 * tau:g} | {t0:g}-{t1:g} | {r.k:.3f} | {r.c:.4f} | {r.J_b:.3e} | {r.r2:.3f} |"
        )
    low = min(rows.items(), key=lambda item: item[1].J_b)
    (tau, (t0, t1)), r = low
    print(
        f"\nlowest J_b: {r.J_b:.3e} kg m^2 ({t0:g}-{t1:g} s, lag {1e3 * tau:g} ms); "
        f"the comparison's lower bound: {BIT_INERTIA_LOW:g}"
    )


if __name__ == "__main__":
    main()

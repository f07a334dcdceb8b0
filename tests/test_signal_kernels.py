"""The cost's signal processing (drillmc.signal_kernels) gives scipy's and numpy's numbers bit
for bit, compiled (many rows) or not (a few): the low-pass, the instruments' filters and the
hysteresis cycle, so that a fit's every generation is the same as with scipy's functions."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.signal import butter, lfilter, lfilter_zi, sosfiltfilt

from drillmc import signal_kernels
from drillmc.measurement import low_pass
from drillmc.merit import hysteresis
from drillmc.sensors import lag, second_order
from drillmc.sensors.base import linear_filter, steady_states
from drillmc.signal_kernels import compiled

DT = 1e-3


def signals(rows: int, samples: int, seed: int = 0) -> np.ndarray:
    """Stick-slip-like rows: random walks clipped at zero (stuck spells), with a jump."""
    rng = np.random.default_rng(seed)
    x = np.clip(np.cumsum(rng.standard_normal((rows, samples)), axis=1) * 0.3 + 2.0, 0.0, None)
    x[:, samples // 2 :] += 1.5
    return x


@pytest.mark.parametrize(("order", "cutoff"), [(4, 10.0), (4, 50.0), (2, 100.0), (3, 5.0)])
@pytest.mark.parametrize(("rows", "samples"), [(1, 40), (7, 999), (70, 4000)])
def test_sosfiltfilt_is_scipys(order: int, cutoff: float, rows: int, samples: int) -> None:
    sos = butter(order, cutoff, fs=1.0 / DT, output="sos")
    x = signals(rows, samples, seed=order * samples)
    assert np.array_equal(compiled.sosfiltfilt(sos, x), sosfiltfilt(sos, x))
    assert np.array_equal(signal_kernels.sosfiltfilt(sos, x), sosfiltfilt(sos, x))


def test_low_pass_keeps_the_shape_and_scipys_numbers() -> None:
    sos = butter(4, 10.0, fs=1.0 / DT, output="sos")
    x = signals(6, 500)
    one = low_pass(x[2], DT)
    assert one.shape == (500,)
    assert np.array_equal(one, sosfiltfilt(sos, x[2]))
    stacked = x.reshape(2, 3, 500)
    assert np.array_equal(low_pass(stacked, DT), sosfiltfilt(sos, stacked))
    view = x[:, ::2]  # not contiguous, and read-only
    view.flags.writeable = False
    assert np.array_equal(low_pass(view, DT), sosfiltfilt(sos, view))


def test_non_finite_rows_stay_non_finite_and_leave_the_others() -> None:
    sos = butter(4, 10.0, fs=1.0 / DT, output="sos")
    x = signals(4, 300)
    x[1, 100] = np.nan
    x[2, 5] = np.inf
    ours, scipys = compiled.sosfiltfilt(sos, x), sosfiltfilt(sos, x)
    assert np.array_equal(np.isfinite(ours), np.isfinite(scipys))
    assert not np.isfinite(ours[1]).any() and not np.isfinite(ours[2]).all()
    assert np.array_equal(ours[[0, 3]], scipys[[0, 3]])


def test_too_short_or_not_sections_is_refused_as_scipy_refuses_it() -> None:
    sos = butter(4, 10.0, fs=1.0 / DT, output="sos")
    for bad in (sos[:, :5], 2.0 * sos, sos[:0]):  # not (n, 6), a0 not one, no section
        for x in (np.ones(100), np.ones((8, 100))):
            with pytest.raises(ValueError, match="second-order sections"):
                signal_kernels.sosfiltfilt(bad, x)
    with pytest.raises(ValueError, match="padlen, which is 15"):
        compiled.sosfiltfilt(sos, np.ones((8, 15)))
    with pytest.raises(ValueError, match="padlen"):
        signal_kernels.sosfiltfilt(sos, np.ones(15))  # scipy's own
    assert compiled.sosfiltfilt(sos, np.ones((8, 16))).shape == (8, 16)


def scipy_rows(x: np.ndarray, filters: list, states: list | None = None) -> np.ndarray:
    """Each row through scipy's lfilter from a steady state at the row's first value:
    ``states`` (default ``lfilter_zi``'s) times it."""
    states = [lfilter_zi(b, a) for b, a in filters] if states is None else states
    return np.array(
        [
            lfilter(b, a, row, zi=zi * row[0])[0]
            for row, (b, a), zi in zip(x, filters, states, strict=True)
        ]
    )


@pytest.mark.parametrize("rows", [1, 9, 60])
def test_lags_are_scipys_each_row_its_own(rows: int) -> None:
    rng = np.random.default_rng(rows)
    x = signals(rows, 2000, seed=rows)
    tau = np.exp(rng.uniform(np.log(1e-4), np.log(0.2), rows))
    tau[0] = 0.0  # no lag: the row itself
    filters = [lag.coefficients(float(t), DT) for t in tau]
    ours = linear_filter(x, lambda r: filters[r])
    assert np.array_equal(ours[0], x[0])
    # lfilter_zi's arithmetic is another solve's; the states agree to rounding, and with the
    # states of drillmc's own steady_states the filters are scipy's bit for bit
    assert np.allclose(ours, scipy_rows(x, filters), rtol=1e-13, atol=1e-12)
    assert np.array_equal(ours, scipy_rows(x, filters, steady_states(filters)))


def test_second_order_low_passes_are_scipys() -> None:
    rng = np.random.default_rng(5)
    x = signals(12, 1500, seed=5)
    filters = [
        second_order.coefficients(float(f), float(z), DT)
        for f, z in zip(rng.uniform(5, 400, 12), rng.uniform(0.1, 2.0, 12), strict=True)
    ]
    exact = scipy_rows(x, filters, steady_states(filters))
    assert np.array_equal(linear_filter(x, lambda r: filters[r]), exact)


def test_filters_of_other_lengths_and_without_poles() -> None:
    x = signals(3 * signal_kernels.COMPILED_ROWS, 200)
    fir = (np.array([0.25, 0.5, 0.25]), np.array([1.0]))  # scipy's convolution
    short = (np.array([0.5]), np.array([1.0, -0.5]))  # b shorter than a: zero-padded
    first = lag.coefficients(0.01, DT)
    filters = [fir, short, first] * signal_kernels.COMPILED_ROWS  # each group compiled
    exact = scipy_rows(x, filters, steady_states(filters))
    assert np.array_equal(linear_filter(x, lambda r: filters[r]), exact)


def test_lfilter_refuses_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match="do not match"):
        signal_kernels.lfilter(np.ones((2, 2)), np.ones((2, 3)), np.ones((2, 5)), np.ones((2, 1)))
    with pytest.raises(ValueError, match="signals for 2 filters"):
        signal_kernels.lfilter(np.ones((2, 2)), np.ones((2, 2)), np.ones((3, 5)), np.ones((2, 1)))


EDGES = [np.linspace(0.5, 9.0, 13), np.array([0.0, 1.0, 4.0, 4.5, 30.0])]


@pytest.mark.parametrize("edges", EDGES)
def test_hysteresis_is_numpys(edges: np.ndarray) -> None:
    w = signals(25, 3000, seed=11) * 2.0
    T = 1.0 + 0.1 * w + np.sin(np.arange(3000) * 0.01)
    w[3, 40] = np.nan  # a speed left out, its neighbours' branch decelerating
    T[4, 100:110] = np.inf  # torques left out
    w[5, :] = edges[-1]  # on the last edge: in the last bin
    w[6, ::7] = edges[1]  # on an inner edge: in the bin above it
    sums, counts = compiled.cell_sums(w, T, edges, DT)
    by_numpy = [signal_kernels.cell_sums(w[r : r + 1], T[r : r + 1], edges, DT) for r in range(25)]
    assert np.array_equal(sums, np.vstack([s for s, _ in by_numpy]))
    assert np.array_equal(counts, np.vstack([c for _, c in by_numpy]))
    with np.errstate(invalid="ignore"):  # an empty cell: NaN
        means = sums / counts
    assert np.array_equal(hysteresis(w, T, edges, DT), means, equal_nan=True)
    assert (counts > 0).any() and counts.sum() < w.size


def test_few_rows_need_no_numba() -> None:
    """A record's, a plot's or a fit's best candidate's few rows are scipy's and numpy's: a
    command that reads or draws a result does not import numba."""
    code = """
import sys
import numpy as np
from drillmc.measurement import low_pass
from drillmc.merit import hysteresis, cycle_width
from drillmc.sensors import lag
from drillmc.sensors.base import linear_filter
x = np.abs(np.sin(np.arange(2000) * 0.01)) * 5
w, T = low_pass(x, 1e-3), low_pass(x[None].repeat(3, 0), 1e-3)
linear_filter(T, lambda r: lag.coefficients(0.02, 1e-3))
cycle_width(w, T[0], 1e-3)
print(sorted(m for m in sys.modules if m.split('.')[0] == 'numba'))
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "[]"


@pytest.mark.parametrize("rows", [1, signal_kernels.COMPILED_ROWS])
def test_cycle_sums_refuse_what_numpy_cannot_bin(rows: int) -> None:
    edges = np.linspace(0.0, 5.0, 6)
    with pytest.raises(ValueError, match="two samples or more"):
        signal_kernels.cell_sums(np.ones((rows, 1)), np.ones((rows, 1)), edges, DT)
    with pytest.raises(ValueError, match="alike"):
        signal_kernels.cell_sums(np.ones((rows, 9)), np.ones((rows, 8)), edges, DT)
    with pytest.raises(ValueError, match="make no bin"):
        signal_kernels.cell_sums(np.ones((rows, 9)), np.ones((rows, 9)), edges[:1], DT)

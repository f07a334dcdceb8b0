"""The summaries a study reports without trajectories (docs/spec.md section 6, last bullet): the
stick-slip period after t2, the fraction of [t2, t_end] spent stuck, and the largest torque on
bit over [t2, t_end] and over the whole run. The first two against the independent reference's
exact event times (kernels/reference.py), the maxima against the kernel's own output grid."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import paper_config, reference_runs

import drillmc
from drillmc import kernel
from drillmc.schema import PARAMETER_INDEX

#: The kernel's stick instants agree with the reference's to ~1e-7 s (RK4 at dt = 5 ms and the
#: located zero-speed instant); a mean of their differences is held to this [s].
EVENT_TOL = 1e-6
#: ... and a fraction of [t2, t_end] (some 30 s) made of a dozen such instants to this.
FRACTION_TOL = 1e-6

T2 = PARAMETER_INDEX["t2"]


def _col(S: np.ndarray, name: str) -> np.ndarray:
    return S[:, drillmc.SUMMARY_NAMES.index(name)]


def _starts_after(ref: dict[str, np.ndarray], t2: float) -> np.ndarray:
    """The reference's stick starts in [t2, t_end]."""
    starts = ref["stick_times"]
    return starts[starts >= t2]


def _reference_period(ref: dict[str, np.ndarray], t2: float) -> float:
    """Mean time between consecutive stick starts in [t2, t_end]; 0 if fewer than two."""
    after = _starts_after(ref, t2)
    return float(np.diff(after).mean()) if len(after) >= 2 else 0.0


def _reference_stuck_fraction_after(ref: dict[str, np.ndarray], t2: float, t_end: float) -> float:
    """Fraction of [t2, t_end] inside the reference's stick phases: the start-up stick from 0 to
    the first break-away, each later one from its start to the next break-away (or t_end)."""
    starts = np.concatenate([[0.0], ref["stick_times"]])
    breaks = ref["breakaway_times"]
    assert len(breaks) in (len(starts), len(starts) - 1)  # stuck at t_end: one break-away fewer
    ends = np.concatenate([breaks, [t_end]])[: len(starts)]
    assert (starts <= ends).all()
    inside = np.clip(ends, t2, t_end) - np.clip(starts, t2, t_end)
    return float(inside.sum() / (t_end - t2))


def _assert_agrees_with_reference(config, P, refs, S):
    t_end = config.t_end
    period = _col(S, "stick_slip_period")
    fraction = _col(S, "stuck_fraction_after")
    for i, ref in enumerate(refs):
        t2 = P[i, T2]
        expected = _reference_period(ref, t2)
        if expected == 0.0:
            assert period[i] == 0.0, (i, period[i])
        else:
            assert abs(period[i] - expected) < EVENT_TOL, (i, period[i], expected)
        assert _col(S, "stick_slip_after")[i] == (len(_starts_after(ref, t2)) > 0)
        expected = _reference_stuck_fraction_after(ref, t2, t_end)
        assert abs(fraction[i] - expected) < FRACTION_TOL, (i, fraction[i], expected)


def _assert_torque_maxima(config, P, T, S):
    t = np.arange(config.n_times) * config.output_dt
    magnitude = np.abs(T)
    np.testing.assert_array_equal(_col(S, "max_torque"), magnitude.max(axis=1))
    after = np.array([magnitude[i, t >= P[i, T2]].max() for i in range(len(P))])
    np.testing.assert_array_equal(_col(S, "max_torque_after"), after)


# --------------------------------------------------------------------------------------------
# Low damping at the bit: a dozen and more stick-slip cycles per sample, persisting after t2.


@pytest.fixture(scope="module")
def low_damping():
    config = paper_config(c_b=0.003, shape="step")
    assert config.t_end == 100.0
    P = drillmc.parameter_matrix(config.replace(n_samples=30))
    w, T, S = drillmc.integrate(config, P, dtype="float64")
    return config, P, reference_runs(config, P), (w, T, S)


def test_period_and_stuck_fraction_after_agree_with_reference(low_damping):
    config, P, refs, (_, _, S) = low_damping
    # the samples re-stick after t2, several times each
    assert min(len(_starts_after(r, t2)) for r, t2 in zip(refs, P[:, T2], strict=True)) >= 3
    assert (_col(S, "stick_slip_period") > 0).all()
    _assert_agrees_with_reference(config, P, refs, S)


def test_torque_maxima_are_the_output_grids(low_damping):
    config, P, _, (_, T, S) = low_damping
    _assert_torque_maxima(config, P, T, S)
    # over the whole run at least as large as after t2, and the start-up's T_sb1 reached
    assert (_col(S, "max_torque") >= _col(S, "max_torque_after")).all()
    assert (_col(S, "max_torque") > P[:, PARAMETER_INDEX["T_sb1"]] - 1e-6).all()


# --------------------------------------------------------------------------------------------
# One sample, t2 placed against its stick phases. With the step at t1, t2 enters only the
# summaries, not the motion: a stick that spans t2, a slip phase across t2, a single stick start
# after t2 and none.


@pytest.fixture(scope="module")
def placed_t2():
    config = paper_config(c_b=0.003, shape="step", step_at="t1")
    base = drillmc.parameter_matrix(config.replace(n_samples=1))
    ref = reference_runs(config, base)[0]
    starts, breaks = ref["stick_times"], ref["breakaway_times"]
    t1 = base[0, PARAMETER_INDEX["t1"]]
    assert len(starts) >= 12 and starts[-1] < config.t_end - 0.1
    k = np.flatnonzero(starts > t1 + 5.0)[0]  # a stick phase well after the jump
    # break-away k+1 ends stick phase k (break-away 0 ends the start-up stick)
    t2s = [
        0.5 * (starts[k] + breaks[k + 1]),  # inside a stick phase
        0.5 * (breaks[k + 1] + starts[k + 1]),  # inside the slip phase after it
        0.5 * (starts[-2] + starts[-1]),  # one stick start after t2
        0.5 * (starts[-1] + config.t_end),  # none
    ]
    P = np.repeat(base, len(t2s), axis=0)
    P[:, T2] = t2s
    refs = reference_runs(config, P)
    w, T, S = drillmc.integrate(config, P, dtype="float64")
    return config, P, refs, (w, T, S)


def test_t2_placed_against_the_stick_phases(placed_t2):
    config, P, refs, (w, T, S) = placed_t2
    # t2 changed the summaries only
    assert (w == w[0]).all() and (T == T[0]).all()
    for ref in refs[1:]:
        np.testing.assert_array_equal(ref["stick_times"], refs[0]["stick_times"])
    counts = [len(_starts_after(r, t2)) for r, t2 in zip(refs, P[:, T2], strict=True)]
    assert counts[0] >= 2 and counts[1] >= 2 and counts[2:] == [1, 0]
    period = _col(S, "stick_slip_period")
    assert (period[:2] > 0).all() and (period[2:] == 0).all()
    assert _col(S, "stick_slip_after").tolist() == [1, 1, 1, 0]
    # a stick phase spans the first t2: [t2, t_end] begins stuck
    time = np.arange(config.n_times) * config.output_dt
    assert w[0, np.searchsorted(time, P[0, T2])] == 0.0
    _assert_agrees_with_reference(config, P, refs, S)
    _assert_torque_maxima(config, P, T, S)


@pytest.mark.parametrize("widths", [(1, 7, 300), (1024,)])
def test_windows_change_no_summary(placed_t2, widths):
    # The bookkeeping after t2 (the first stick start, the count, the stuck time, the maxima)
    # carries across windows: a run cut anywhere gives the same summaries, bit for bit.
    config, P, _, (_, _, whole) = placed_t2
    n = len(P)
    summary = np.full((n, len(drillmc.SUMMARY_NAMES)), np.nan)
    state = kernel.start(n)
    k0, k = 0, 0
    while k0 < config.n_times:
        k1 = min(k0 + widths[k % len(widths)], config.n_times)
        w_k, T_k = np.empty((n, k1 - k0)), np.empty((n, k1 - k0))
        kernel.advance(config, P, state, (k0, k1), w_k, T_k, summary)
        k0, k = k1, k + 1
    assert np.array_equal(summary, whole, equal_nan=True)


# --------------------------------------------------------------------------------------------
# The paper's step study.


def test_paper_step_period_is_physical(paper_step):
    # Stick-slip persists after the step in part of the samples: their period is a few seconds
    # (about 5.7 to 6.4 s with the paper's values: a stick phase of 2 to 3.3 s, then the slip).
    config = paper_step.replace(n_samples=1024)
    P = drillmc.parameter_matrix(config)
    w, T, S = drillmc.integrate(config, P, dtype="float64")
    period = _col(S, "stick_slip_period")
    after = _col(S, "stick_slip_after")
    fraction = _col(S, "stuck_fraction_after")
    assert (period > 0).sum() >= 20
    assert (period[period > 0] > 0.5).all() and (period[period > 0] < 10.0).all()
    assert not (after == 0)[period > 0].any()  # a period needs stick phases after t2
    assert ((fraction >= 0) & (fraction <= 1)).all()
    assert (fraction[period > 0] > 0).all()
    # The output grid tells the same: stick starts (a first w = 0) in [t2, t_end] and the
    # fraction of its times stuck, each start or end within one output interval of the exact one.
    dt_out = config.output_dt
    time = np.arange(config.n_times) * dt_out
    checked = 0
    for i in range(len(P)):
        t2 = P[i, T2]
        stuck = w[i] == 0.0
        grid_starts = time[1:][stuck[1:] & ~stuck[:-1]]
        if ((grid_starts >= t2) & (grid_starts < t2 + dt_out)).any():
            continue  # a stick that began just before t2 may show first after it
        grid_after = grid_starts[grid_starts >= t2]
        if len(grid_after) >= 2:
            assert abs(np.diff(grid_after).mean() - period[i]) <= dt_out, i
            checked += 1
        else:
            assert period[i] == 0.0, i
        late = time >= t2
        bound = (2 * len(grid_after) + 2) * dt_out / (config.t_end - t2)
        assert abs(stuck[late].mean() - fraction[i]) <= bound, i
    assert checked >= 20
    _assert_torque_maxima(config, P, T, S)


def test_float32_outputs_hold_the_maxima_rounded():
    # The maxima come from the float64 values; rounding is monotone, so a float32 run's stored
    # torque has the rounded maximum.
    config = paper_config(shape="linear").replace(n_samples=70)
    P = drillmc.parameter_matrix(config)
    _, T, S = drillmc.integrate(config, P, dtype="float32")
    assert T.dtype == np.float32
    t = np.arange(config.n_times) * config.output_dt
    np.testing.assert_array_equal(_col(S, "max_torque").astype(np.float32), np.abs(T).max(axis=1))
    after = np.array([np.abs(T[i, t >= P[i, T2]]).max() for i in range(len(P))])
    np.testing.assert_array_equal(_col(S, "max_torque_after").astype(np.float32), after)


def test_nonfinite_sample_has_no_summaries():
    config = paper_config(shape="step").replace(n_samples=3, t_end=6.0)
    P = drillmc.parameter_matrix(config)
    P[1, PARAMETER_INDEX["J_b"]] = 0.0  # refused by validation; forced here through the API
    _, _, S = drillmc.integrate(config, P, dtype="float64")
    assert _col(S, "nonfinite").tolist() == [0.0, 1.0, 0.0]
    new = ("stick_slip_period", "stuck_fraction_after", "max_torque_after", "max_torque")
    for name in new:
        assert np.isnan(_col(S, name)[1]), name
        assert np.isfinite(_col(S, name)[[0, 2]]).all(), name

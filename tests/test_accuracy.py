"""The kernel against the independent event-driven reference (kernels/reference.py)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import max_errors, paper_config, reference_runs

import drillmc
from drillmc import kernel
from kernels import naive

# Bounds of the integrator issue, at the default dt = 5 ms.
W_TOL = 5e-4  # rad/s
T_TOL = 1e-2  # N m
W_TOL_LOW_DAMPING = 1e-3  # rad/s
ORDER_GAIN = 11.0  # the max error falls at least this much when dt halves

TRANSITIONS = [("linear", "midpoint"), ("step", "midpoint"), ("step", "t1"), ("step", "t2")]


def _with_resticking(config: drillmc.Config, n: int) -> np.ndarray:
    """``n`` paper samples, the first few chosen among those that re-stick."""
    P = drillmc.parameter_matrix(config.replace(n_samples=400))
    _, _, S = drillmc.integrate(config.replace(t_end=100.0), P)
    n_stick = S[:, drillmc.SUMMARY_NAMES.index("n_stick")]
    many = np.flatnonzero(n_stick >= 2)[:4]
    rest = np.setdiff1d(np.arange(len(P)), many)[: n - len(many)]
    return P[np.concatenate([many, rest])]


@pytest.fixture(scope="module", params=TRANSITIONS, ids=lambda p: f"{p[0]}-{p[1]}")
def paper_case(request):
    shape, step_at = request.param
    config = paper_config(shape=shape, step_at=step_at)
    P = _with_resticking(config, 20)
    return config, P, reference_runs(config, P)


def test_paper_samples_agree_with_reference(paper_case):
    config, P, refs = paper_case
    err_w, err_T, S = max_errors(config, P, refs)
    assert err_w.max() < W_TOL, err_w
    assert err_T.max() < T_TOL, err_T
    # The samples include repeated stick-slip, and every stick phase is found.
    n_stick = S[:, drillmc.SUMMARY_NAMES.index("n_stick")]
    assert (n_stick >= 2).sum() >= 2
    assert np.array_equal(n_stick, [len(r["stick_times"]) for r in refs])


def test_error_is_fourth_order_through_the_events(paper_case):
    config, P, refs = paper_case
    coarse = max_errors(config, P, refs)[0].max()
    fine = max_errors(config.replace(dt=config.dt / 2), P, refs)[0].max()
    assert coarse / fine > ORDER_GAIN, (coarse, fine)


@pytest.fixture(scope="module")
def low_damping():
    config = paper_config(c_b=0.003, shape="step")
    P = drillmc.parameter_matrix(config.replace(n_samples=4))
    return config, P, reference_runs(config, P)


def test_low_damping_many_cycles(low_damping):
    config, P, refs = low_damping
    err_w, err_T, S = max_errors(config, P, refs)
    n_stick = S[:, drillmc.SUMMARY_NAMES.index("n_stick")]
    assert n_stick.min() >= 12  # a dozen and more stick-slip cycles per sample
    assert err_w.max() < W_TOL_LOW_DAMPING, err_w
    assert err_T.max() < T_TOL, err_T
    fine = max_errors(config.replace(dt=config.dt / 2), P, refs)[0].max()
    assert err_w.max() / fine > ORDER_GAIN


@pytest.mark.parametrize("shape", ["step", "linear"])
def test_hard_to_soft_transition(shape):
    # Layer 1 is the harder rock: the torques fall through the transition.
    config = paper_config(
        shape=shape, c_b=0.01, T_cb1=5.0, T_sb1=8.0, T_cb2=3.0, T_sb2=6.0
    ).replace(n_samples=6)
    P = drillmc.parameter_matrix(config)
    refs = reference_runs(config, P)
    err_w, err_T, S = max_errors(config, P, refs)
    assert err_w.max() < W_TOL_LOW_DAMPING and err_T.max() < T_TOL, (err_w, err_T)
    # stick-slip in the hard layer, none left once the soft layer is reached
    assert S[:, drillmc.SUMMARY_NAMES.index("stick_slip_before")].all()


def test_stick_that_begins_at_the_step():
    # Find when the bit re-sticks in a run without a transition, then put the step there.
    base = paper_config(c_b=0.01, T_cb2=3.0, T_sb2=6.0, shape="step", step_at="t1", t_end=40.0)
    base = base.replace(n_samples=1)
    row = drillmc.parameter_matrix(base)
    row[:, 7], row[:, 9] = 3.0, 6.0  # T_cb1, T_sb1: one layer
    sticks = reference_runs(base, row)[0]["stick_times"]
    t_stick = sticks[sticks > 10.0][0]
    row[:, 11], row[:, 12] = t_stick, t_stick + 10.0  # t1 at the stick instant
    row[:, 8], row[:, 10] = 3.5, 6.5  # a slightly harder layer from t1
    refs = reference_runs(base, row)
    assert abs(refs[0]["stick_times"] - t_stick).min() < 1e-9
    err_w, err_T, S = max_errors(base, row, refs)
    assert err_w.max() < W_TOL and err_T.max() < T_TOL, (err_w, err_T)
    assert S[0, drillmc.SUMMARY_NAMES.index("n_stick")] == len(refs[0]["stick_times"])


def test_breakaway_at_a_step_down():
    # A stick phase spans the jump; the softer layer's T_sb is below T_eb, so the bit breaks
    # away exactly at the jump.
    base = paper_config(c_b=0.01, shape="step", step_at="t1", t_end=60.0).replace(n_samples=1)
    row = drillmc.parameter_matrix(base)
    row[:, 7:11] = [5.0, 3.0, 8.0, 4.0]  # T_cb1, T_cb2, T_sb1, T_sb2
    row[:, 11:13] = [50.0, 55.0]
    ref = reference_runs(base, row[:, :])[0]
    sticks, breaks = ref["stick_times"], ref["breakaway_times"]
    later = breaks[breaks > 20.0]
    # choose t1 inside a stick phase: halfway between a stick and the following break-away
    start = sticks[sticks > 20.0][0]
    end = later[later > start][0]
    row[:, 11] = 0.5 * (start + end)
    ref = reference_runs(base, row)[0]
    assert np.isclose(ref["breakaway_times"], row[0, 11], atol=1e-12).any()
    err_w, err_T, _ = max_errors(base, row, [ref])
    assert err_w.max() < W_TOL and err_T.max() < T_TOL, (err_w, err_T)


def test_first_breakaway_is_exact(paper_step):
    # In the start-up stick T_eb = c*Omega + k*Omega*t, so break-away is at
    # t0 = (T_sb1 - c*Omega) / (k*Omega), about 4.1 s with the paper's values.
    config = paper_step.replace(n_samples=50, t_end=10.0)
    P = drillmc.parameter_matrix(config)
    w, T, S = drillmc.integrate(config, P)
    J_b, c, c_b, k, D_v, gamma_b, Omega, T_cb1, T_cb2, T_sb1 = P[:, :10].T
    expected = (T_sb1 - c * Omega) / (k * Omega)
    got = S[:, drillmc.SUMMARY_NAMES.index("t_breakaway")]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert 3.2 < expected.min() and expected.max() < 5.0
    # While stuck the stored bit speed is exactly 0.0.
    time = np.arange(config.n_times) * config.output_dt
    for i in range(len(P)):
        assert np.all(w[i, time < expected[i]] == 0.0)
        assert np.all(w[i, (time > expected[i] + 0.05) & (time < expected[i] + 1.0)] > 0.0)


def test_literal_port_misses_on_resticking():
    config = paper_config(shape="step")
    P = _with_resticking(config, 4)[:2]
    refs = reference_runs(config, P)
    assert all(len(r["stick_times"]) >= 2 for r in refs)
    out = naive.simulate(P, shape="step", dt=config.dt)
    ref_w = np.array([r["bit_speed"] for r in refs])
    assert np.abs(out["bit_speed"] - ref_w).max(axis=1).min() > 1.0
    # ... while the package's kernel on the same samples is within W_TOL
    assert max_errors(config, P, refs)[0].max() < W_TOL


@pytest.mark.parametrize("shape", ["step", "linear"])
def test_fast_path_changes_no_result(shape):
    # The vectorised fast path computes exactly what the exact path would: bit for bit, for
    # every kind of sample (re-sticking ones, low damping, a group shorter than the lanes).
    config = paper_config(shape=shape, c_b=0.01)
    P = drillmc.parameter_matrix(config.replace(n_samples=70))
    fast = drillmc.integrate(config, P, dtype="float64")
    exact = drillmc.integrate(config, P, dtype="float64", vector=False)
    for a, b in zip(fast, exact, strict=True):
        assert np.array_equal(a, b, equal_nan=True)
    assert fast[2][:, drillmc.SUMMARY_NAMES.index("n_stick")].max() >= 5


@pytest.mark.parametrize("widths", [(1, 7, 300), (1024,), (64, 5000)])
def test_windows_change_no_result(widths):
    # A run integrated window by window (the state carried across) equals the run in one
    # window, bit for bit, however the output grid is cut.
    config = paper_config(shape="linear", c_b=0.01).replace(t_end=30.0)
    P = drillmc.parameter_matrix(config.replace(n_samples=70))
    whole = drillmc.integrate(config, P, dtype="float64")
    w, T = (np.full((70, config.n_times), np.nan) for _ in range(2))
    summary = np.full((70, len(drillmc.SUMMARY_NAMES)), np.nan)
    state = kernel.start(70)
    k0, k = 0, 0
    while k0 < config.n_times:
        k1 = min(k0 + widths[k % len(widths)], config.n_times)
        w_k, T_k = np.empty((70, k1 - k0)), np.empty((70, k1 - k0))
        kernel.advance(config, P, state, (k0, k1), w_k, T_k, summary)
        w[:, k0:k1], T[:, k0:k1] = w_k, T_k
        k0, k = k1, k + 1
    for a, b in zip(whole, (w, T, summary), strict=True):
        assert np.array_equal(a, b, equal_nan=True)

"""A bit started fast the wrong way (``drive.initial_bit_speed`` of thousands of rad/s): the
twist grows to ~1200 rad before the bit's speed reaches zero, so the bit crosses zero at
~2900 rad/s^2, and one nominal step from ``|w|`` just above ``refine_speed`` carried RK4's
stages far past zero, into the slip torque's continuation ``exp(gamma_b |w|)``, which
overflowed: every sample at -2767 rad/s was flagged non-finite (hypothesis found it; the fuzz
test's exit-1 contract), though the state is finite and the event-driven reference integrates
it."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CONFIGS, max_errors, reference_runs

import drillmc
from drillmc import kernel


# The bound: the accuracy of the samples that never failed (-2750 rad/s: 4.7e-3 rad/s; at
# +5000 the first sample, whose crossing step overshoots only mildly: 5.5e-2).
@pytest.mark.parametrize("speed, bound", [(-2767.0, 1e-2), (-3000.0, 1e-2), (5000.0, 0.1)])
def test_a_fast_start_through_zero_speed_stays_finite(speed, bound):
    config = drillmc.load_config(
        CONFIGS / "paper_step.toml",
        samples=2,
        overrides=["simulation.t_end=1.0", f"drive.initial_bit_speed={speed}"],
    )
    P = drillmc.parameter_matrix(config)
    err_w, err_T, S = max_errors(config, P, reference_runs(config, P))
    assert (S[:, drillmc.SUMMARY_NAMES.index("nonfinite")] == 0).all()
    assert err_w.max() < bound and err_T.max() < bound
    fast = kernel.integrate(config, P, "float64")
    exact = kernel.integrate(config, P, "float64", vector=False)
    for a, b in zip(fast, exact, strict=True):
        assert np.array_equal(a, b, equal_nan=True)

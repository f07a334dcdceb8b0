"""The vectorisable exp against libm."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from drillmc.kernel.fastexp import exp

#: Horner's scheme to 1 ulp; Estrin's (``serial``) rounds a few more times, to 2.
ULPS = {False: 1.0, True: 2.0}


@njit
def _exp_all(x, out, serial):
    for i in range(x.shape[0]):
        out[i] = exp(x[i], serial) if serial else exp(x[i])


def _ulps(x: np.ndarray, serial: bool = False) -> np.ndarray:
    out = np.empty_like(x)
    _exp_all(x, out, serial)
    ref = np.exp(x)
    return np.abs(out - ref) / np.spacing(ref)


@pytest.mark.parametrize("serial", [False, True])
def test_within_one_ulp_over_the_range(serial):
    x = np.concatenate([np.linspace(-708, 709, 200_001), np.linspace(-1, 1, 10_001)])
    assert _ulps(x, serial).max() <= ULPS[serial]


@settings(max_examples=200, deadline=None)
@given(st.floats(-708, 709), st.booleans())
def test_random_arguments(x, serial):
    assert _ulps(np.array([x]), serial)[0] <= ULPS[serial]


@pytest.mark.parametrize("serial", [False, True])
def test_clamped_outside_and_exact_at_zero(serial):
    x = np.array([0.0, -1000.0, 1000.0, np.inf, -np.inf])
    out = np.empty(5)
    _exp_all(x, out, serial)
    assert out[0] == 1.0
    inside = np.array([-708.0, 709.0])
    clamped = np.empty(2)
    _exp_all(inside, clamped, serial)
    assert out[1] == out[4] == clamped[0] and out[2] == out[3] == clamped[1]

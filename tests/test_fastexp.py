"""The vectorisable exp against libm."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from drillmc.fastexp import exp


@njit
def _exp_all(x, out):
    for i in range(x.shape[0]):
        out[i] = exp(x[i])


def _ulps(x: np.ndarray) -> np.ndarray:
    out = np.empty_like(x)
    _exp_all(x, out)
    ref = np.exp(x)
    return np.abs(out - ref) / np.spacing(ref)


def test_within_one_ulp_over_the_range():
    x = np.concatenate([np.linspace(-708, 709, 200_001), np.linspace(-1, 1, 10_001)])
    assert _ulps(x).max() <= 1.0


@settings(max_examples=200, deadline=None)
@given(st.floats(-708, 709))
def test_random_arguments(x):
    assert _ulps(np.array([x]))[0] <= 1.0


def test_clamped_outside_and_exact_at_zero():
    x = np.array([0.0, -1000.0, 1000.0])
    out = np.empty(3)
    _exp_all(x, out)
    assert out[0] == 1.0
    inside = np.array([-708.0, 709.0])
    clamped = np.empty(2)
    _exp_all(inside, clamped)
    assert out[1] == clamped[0] and out[2] == clamped[1]

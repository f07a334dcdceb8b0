"""The parameter matrix: supports, moments, reproducibility."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

import drillmc
from drillmc.config import PARAMETER_NAMES


@pytest.fixture(scope="module")
def matrix(paper_step):
    return drillmc.parameter_matrix(paper_step.replace(n_samples=40_000))


def test_supports_are_respected(paper_step, matrix):
    for j, name in enumerate(PARAMETER_NAMES):
        lo, hi = paper_step.parameters[name].bounds
        assert lo <= matrix[:, j].min() and matrix[:, j].max() <= hi, name


def test_moments_within_sampling_error(paper_step, matrix):
    n = len(matrix)
    for j, name in enumerate(PARAMETER_NAMES):
        p = paper_step.parameters[name]
        if not p.is_random:
            assert np.all(matrix[:, j] == p.value)
            continue
        dist = stats.truncnorm((p.lo - p.mean) / p.std, (p.hi - p.mean) / p.std, p.mean, p.std)
        mean, std = dist.mean(), dist.std()
        assert abs(matrix[:, j].mean() - mean) < 4 * std / np.sqrt(n), name
        assert abs(matrix[:, j].std() - std) < 4 * std / np.sqrt(2 * n), name
        # the whole distribution: Kolmogorov-Smirnov against scipy's truncated normal
        assert stats.kstest(matrix[:, j], dist.cdf).pvalue > 1e-3, name


def test_same_seed_same_matrix_and_prefix(paper_step):
    a = drillmc.parameter_matrix(paper_step.replace(n_samples=1000))
    b = drillmc.parameter_matrix(paper_step.replace(n_samples=1000))
    c = drillmc.parameter_matrix(paper_step.replace(n_samples=300))
    d = drillmc.parameter_matrix(paper_step.replace(n_samples=1000, seed=1))
    assert np.array_equal(a, b)
    assert np.array_equal(a[:300], c)  # the first n rows do not depend on the total
    assert not np.any(a[:, 7] == d[:, 7])


def test_fixing_one_parameter_leaves_the_others(paper_step):
    a = drillmc.parameter_matrix(paper_step.replace(n_samples=100))
    fixed = drillmc.load_config(None, overrides=["parameters.T_cb1=3.0"], samples=100)
    b = drillmc.parameter_matrix(fixed)
    assert np.all(b[:, 7] == 3.0)
    assert np.array_equal(np.delete(a, 7, axis=1), np.delete(b, 7, axis=1))


@settings(max_examples=60, deadline=None)
@given(
    mean=st.floats(-50, 50),
    std=st.floats(0.01, 10),
    a=st.floats(-8, 8),
    width=st.floats(0.01, 10),
)
def test_inverse_cdf_matches_scipy(mean, std, a, width):
    lo, hi = mean + a * std, mean + (a + width) * std
    if not lo <= mean <= hi:
        mean = 0.5 * (lo + hi)
    config = drillmc.load_config(
        None,
        overrides=[
            f'parameters.Omega={{distribution="truncnorm", mean={mean!r}, std={std!r}, '
            f"support=[{lo!r}, {hi!r}]}}",
        ],
        samples=200,
    )
    x = drillmc.parameter_matrix(config)[:, 6]
    assert np.all((lo <= x) & (x <= hi))
    # the same uniforms through scipy's exact truncnorm.ppf
    u = np.random.Generator(
        np.random.PCG64(np.random.SeedSequence(config.seed, spawn_key=(6,)))
    ).random(200)
    za, zb = (lo - mean) / std, (hi - mean) / std
    expected = stats.truncnorm.ppf(u, za, zb, loc=mean, scale=std)
    np.testing.assert_allclose(x, expected, rtol=1e-9, atol=1e-9 * std)


def test_uniform_parameter():
    config = drillmc.load_config(
        None,
        overrides=['parameters.c_b={distribution="uniform", support=[0.01, 0.05]}'],
        samples=20_000,
    )
    x = drillmc.parameter_matrix(config)[:, 2]
    assert 0.01 <= x.min() and x.max() <= 0.05
    assert abs(x.mean() - 0.03) < 4 * 0.04 / np.sqrt(12 * len(x))

"""Quasi-Monte Carlo sampling (``simulation.sampler = "sobol"``)."""

from __future__ import annotations

import numpy as np
import pytest

import drillmc
from drillmc.config import PARAMETER_NAMES

RANDOM = ("T_cb1", "T_cb2", "T_sb1", "T_sb2", "t1", "t2")


def _matrix(sampler: str, n: int, seed: int = 20171203, **extra: str) -> np.ndarray:
    overrides = [f"simulation.sampler={sampler}", *(f"{k}={v}" for k, v in extra.items())]
    return drillmc.parameter_matrix(
        drillmc.load_config(None, samples=n, seed=seed, overrides=overrides)
    )


def test_sobol_means_are_closer_than_random_ones():
    config = drillmc.load_config(None)
    sobol, rand = _matrix("sobol", 1024), _matrix("random", 1024)
    for name in RANDOM:
        j = PARAMETER_NAMES.index(name)
        p = config.parameters[name]
        exact = np.mean(p.ppf((np.arange(200_000) + 0.5) / 200_000))  # the truncated mean
        err_sobol = abs(sobol[:, j].mean() - exact) / p.std
        err_random = abs(rand[:, j].mean() - exact) / p.std
        assert err_sobol < 0.01 and err_sobol < err_random, name
        assert p.lo <= sobol[:, j].min() and sobol[:, j].max() <= p.hi


def test_sobol_points_are_a_prefix_and_the_seed_scrambles():
    big = _matrix("sobol", 512)
    assert np.array_equal(_matrix("sobol", 256), big[:256])
    other = _matrix("sobol", 512, seed=7)
    assert not np.array_equal(big, other)
    fixed = [PARAMETER_NAMES.index(n) for n in PARAMETER_NAMES if n not in RANDOM]
    assert np.array_equal(big[:, fixed], _matrix("random", 512)[:, fixed])


def test_sobol_is_stratified_in_every_dimension():
    """Scrambled Sobol points put exactly n/k of n = 1024 points in each of k = 16 strata of
    every dimension's uniform; pseudo-random ones do not."""
    config = drillmc.load_config(None)
    P = _matrix("sobol", 1024)
    for name in RANDOM:
        p = config.parameters[name]
        edges = p.ppf(np.linspace(0, 1, 17))
        counts = np.histogram(P[:, PARAMETER_NAMES.index(name)], bins=edges)[0]
        assert (counts == 64).all(), (name, counts)


def test_an_unknown_sampler_is_refused():
    with pytest.raises(drillmc.ConfigError, match="simulation.sampler"):
        drillmc.load_config(None, overrides=["simulation.sampler=halton"])


def test_a_sobol_run_goes_through_the_kernel_and_store(tmp_path):
    config = drillmc.load_config(
        None, samples=64, overrides=["simulation.sampler=sobol", "simulation.t_end=10.0"]
    )
    result = drillmc.run(config, tmp_path / "sobol.h5")
    with result:
        assert result.complete and result.config.sampler == "sobol"
        assert np.array_equal(result.parameters["T_cb1"], drillmc.parameter_matrix(config)[:, 7])

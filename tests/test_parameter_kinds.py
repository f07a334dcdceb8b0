"""The parameter kinds: each answers for itself (range, centre, inverse CDF, TOML value), and the
sampler and the checks never ask which kind a parameter is."""

from __future__ import annotations

import dataclasses
import inspect
import tomllib

import numpy as np
import pytest
from scipy import stats

import drillmc
from drillmc import sampling
from drillmc.config import (
    PARAMETER_NAMES,
    Fixed,
    Tabulated,
    TruncNormal,
    Uniform,
    config_from_dict,
    growth_rate_bound,
)
from drillmc.errors import ConfigError

PROTOCOL = ("bounds", "is_random", "sample_values", "centre", "ppf", "to_toml_value")
#: Truncated normals: the paper's T_cb1, a support far into one tail, a narrow one, one whose
#: support starts at its mean, and a wide one that is nearly the whole normal.
TRUNCNORMALS = (
    TruncNormal(3.0, 0.15, 2.4, 3.6),
    TruncNormal(0.0, 1.0, -8.0, -0.5),
    TruncNormal(10.0, 2.0, 9.9, 10.3),
    TruncNormal(5.0, 0.5, 5.0, 7.0),
    TruncNormal(-20.0, 3.0, -60.0, 40.0),
)
#: Midpoints of N equal cells of [0, 1]: the mean of ppf over them is a quadrature of E[X].
N = 200_000
MIDPOINTS = (np.arange(N) + 0.5) / N


def _rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def _table() -> Tabulated:
    return Tabulated(values=np.array([3.1, 2.9, 3.4, 3.0]), file="/nowhere/p.csv")


@pytest.mark.parametrize(
    "kind", [Fixed(2.5), *TRUNCNORMALS, Uniform(0.01, 0.05), _table()], ids=repr
)
def test_every_kind_has_the_protocol(kind):
    for member in PROTOCOL:
        assert hasattr(kind, member), member
    lo, hi = kind.bounds
    assert lo <= hi
    x = kind.ppf(np.linspace(0.0, 1.0, 4, endpoint=False))
    assert x.dtype == np.float64 and x.shape == (4,)
    assert np.all((lo <= x) & (x <= hi))


# --------------------------------------------------------------------------------------------
# Fixed


def test_fixed():
    p = Fixed(20.0)
    assert p.bounds == (20.0, 20.0)
    assert p.centre() == 20.0
    assert not p.is_random
    assert p.sample_values is None
    assert p.to_toml_value() == 20.0
    x = p.ppf(_rng().random(7))
    assert x.shape == (7,) and np.all(x == 20.0)  # whatever the uniforms


# --------------------------------------------------------------------------------------------
# Truncated normal


@pytest.mark.parametrize("p", TRUNCNORMALS, ids=repr)
def test_truncnorm_bounds_centre_toml(p):
    assert p.bounds == (p.lo, p.hi)
    assert p.centre() == p.mean
    assert p.is_random and p.sample_values is None
    assert p.to_toml_value() == {
        "distribution": "truncnorm",
        "mean": p.mean,
        "std": p.std,
        "support": [p.lo, p.hi],
    }


@pytest.mark.parametrize("p", TRUNCNORMALS, ids=repr)
def test_truncnorm_ppf_ends_are_the_support(p):
    lo, hi = p.ppf(np.array([0.0, 1.0]))
    assert lo == pytest.approx(p.lo, rel=1e-12, abs=1e-12 * p.std)
    assert hi == pytest.approx(p.hi, rel=1e-12, abs=1e-12 * p.std)


@pytest.mark.parametrize("p", TRUNCNORMALS, ids=repr)
def test_truncnorm_ppf_is_monotone_and_within_the_support(p):
    x = p.ppf(np.linspace(0.0, 1.0, 100_001))
    assert np.all(np.diff(x) >= 0)
    assert np.all((p.lo - 1e-12 * p.std <= x) & (x <= p.hi + 1e-12 * p.std))


@pytest.mark.parametrize("p", TRUNCNORMALS, ids=repr)
def test_truncnorm_ppf_has_the_truncated_mean_and_std(p):
    dist = stats.truncnorm((p.lo - p.mean) / p.std, (p.hi - p.mean) / p.std, p.mean, p.std)
    x = p.ppf(MIDPOINTS)
    assert x.mean() == pytest.approx(dist.mean(), abs=1e-6 * p.std)
    assert x.std() == pytest.approx(dist.std(), rel=1e-4)


def test_truncnorm_ppf_matches_scipy():
    p = TRUNCNORMALS[0]
    u = _rng().random(1000)
    expected = stats.truncnorm.ppf(
        u, (p.lo - p.mean) / p.std, (p.hi - p.mean) / p.std, loc=p.mean, scale=p.std
    )
    np.testing.assert_allclose(p.ppf(u), expected, rtol=1e-12)


# --------------------------------------------------------------------------------------------
# Uniform


def test_uniform():
    p = Uniform(0.01, 0.05)
    assert p.bounds == (0.01, 0.05)
    assert p.centre() == pytest.approx(0.03)
    assert p.is_random and p.sample_values is None
    assert p.to_toml_value() == {"distribution": "uniform", "support": [0.01, 0.05]}


def test_uniform_ppf_is_affine():
    p = Uniform(-2.0, 6.0)
    u = _rng().random(1000)
    assert np.array_equal(p.ppf(u), -2.0 + 8.0 * u)
    assert list(p.ppf(np.array([0.0, 0.5, 1.0]))) == [-2.0, p.centre(), 6.0]
    v, a = _rng().random(1000)[::-1], 0.3
    np.testing.assert_allclose(p.ppf(a * u + (1 - a) * v), a * p.ppf(u) + (1 - a) * p.ppf(v))


# --------------------------------------------------------------------------------------------
# Tabulated


def test_tabulated():
    p = _table()
    assert p.bounds == (2.9, 3.4)
    assert p.is_random
    assert p.sample_values is p.values
    assert p.to_toml_value() == {"distribution": "table", "file": "/nowhere/p.csv"}
    with pytest.raises(ConfigError) as info:
        p.centre()
    assert info.value.key == "deterministic"


def test_tabulated_ppf_is_the_table_in_sample_order():
    p = _table()
    for u in (np.zeros(4), np.array([0.9, 0.1, 0.5, 0.2]), _rng().random(4)):
        assert np.array_equal(p.ppf(u), [3.1, 2.9, 3.4, 3.0])
    x = p.ppf(np.zeros(4))
    x[0] = -1.0  # a copy: the configuration's values stay as read
    assert p.values[0] == 3.1
    with pytest.raises(ValueError, match="one sample per row"):
        p.ppf(np.zeros(5))


# --------------------------------------------------------------------------------------------
# Through the configuration


@pytest.mark.parametrize(
    "value",
    [
        "0.02",
        '{distribution="uniform", support=[0.01, 0.05]}',
        '{distribution="truncnorm", mean=0.03, std=0.005, support=[0.02, 0.04]}',
    ],
)
def test_to_toml_value_reads_back(value):
    config = drillmc.load_config(None, overrides=[f"parameters.c_b={value}"])
    p = config.parameters["c_b"]
    assert config_from_dict({"parameters": {"c_b": p.to_toml_value()}}).parameters["c_b"] == p
    assert config_from_dict(tomllib.loads(config.to_toml())) == config


def test_deterministic_takes_each_kind_s_centre():
    config = drillmc.load_config(
        None, overrides=['parameters.c_b={distribution="uniform", support=[0.01, 0.05]}']
    )
    means = drillmc.load_config(
        None,
        overrides=['parameters.c_b={distribution="uniform", support=[0.01, 0.05]}'],
        deterministic=True,
    )
    assert means.n_samples == 1 and means.random_names == ()
    for name, p in config.parameters.items():
        assert means.parameters[name] == Fixed(p.centre()), name


def test_deterministic_refuses_a_table(tmp_path):
    table = tmp_path / "p.csv"
    table.write_text("T_cb1\n3.0\n3.1\n")
    with pytest.raises(ConfigError) as info:
        drillmc.load_config(None, parameter_table=table, deterministic=True)
    assert info.value.key == "deterministic"


# --------------------------------------------------------------------------------------------
# A kind of one's own: the sampler and the checks ask only the protocol


@dataclasses.dataclass(frozen=True)
class Exponential:
    """An exponential distribution of ``scale``, truncated at ``hi``: no kind drillmc has."""

    scale: float
    hi: float

    @property
    def bounds(self) -> tuple[float, float]:
        return (0.0, self.hi)

    @property
    def is_random(self) -> bool:
        return True

    @property
    def sample_values(self) -> np.ndarray | None:
        return None

    def centre(self) -> float:
        return self.scale

    def ppf(self, u: np.ndarray) -> np.ndarray:
        top = -np.expm1(-self.hi / self.scale)
        return -self.scale * np.log1p(-top * u)

    def to_toml_value(self) -> dict:
        return {"distribution": "exponential", "scale": self.scale}


def _with(config: drillmc.Config, **kinds: object) -> drillmc.Config:
    """``config`` with some parameters replaced, unvalidated (no kind of one's own validates)."""
    return dataclasses.replace(config, parameters={**config.parameters, **kinds})


def test_parameter_matrix_samples_a_kind_of_one_s_own():
    base = drillmc.load_config(None, samples=500)
    kind = Exponential(scale=0.02, hi=0.1)
    config = _with(base, c_b=kind)
    column = PARAMETER_NAMES.index("c_b")
    P = drillmc.parameter_matrix(config)
    u = np.random.Generator(
        np.random.PCG64(np.random.SeedSequence(base.seed, spawn_key=(column,)))
    ).random(500)  # the column's own stream
    assert np.array_equal(P[:, column], kind.ppf(u))
    assert np.all((0.0 <= P[:, column]) & (P[:, column] <= 0.1))
    others = [j for j in range(len(PARAMETER_NAMES)) if j != column]
    assert np.array_equal(P[:, others], drillmc.parameter_matrix(base)[:, others])


def test_parameter_matrix_asks_no_kind():
    source = inspect.getsource(sampling)
    assert "isinstance" not in source
    for kind in ("Fixed", "TruncNormal", "Uniform", "Tabulated"):
        assert kind not in source, kind


def test_checks_ask_only_the_protocol():
    base = drillmc.load_config(None)
    config = _with(base, T_sb2=Exponential(scale=1.0, hi=12.0), T_cb2=Fixed(3.0))
    assert "T_sb2" in config.random_names and "T_cb2" not in config.random_names
    # growth rate over the ranges (docs/spec.md section 5): gap max(7.2 - 2.4, 12 - 3) = 9 N m
    assert growth_rate_bound(config.parameters) == pytest.approx((0.9 * 9.0 - 0.0301) / 0.0318)
    toml = config.to_dict()["parameters"]["T_sb2"]
    assert toml == {"distribution": "exponential", "scale": 1.0}

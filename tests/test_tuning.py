"""``[top] tune`` (issue 30 point 3): a speed controller's gains from the string it drives, the
pipe's characteristic impedance ``zeta`` and the string's lowest mode (top clamped, bit free),
stored in the result and shown by ``info``."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

import drillmc
from drillmc.cli import main
from drillmc.errors import ConfigError
from drillmc.models.damping import reflection
from drillmc.models.modes import natural_modes

ROOT = Path(__file__).resolve().parents[1]
FIELD = ROOT / "configs" / "field_string.toml"
NL4 = ROOT / "configs" / "navarro_lopez_4dof.toml"
#: 5" drill pipe, steel: docs/spec.md section 10's 296.5 N m s/rad.
PIPE_ZETA = math.pi * (0.127**4 - 0.1086**4) / 32 * math.sqrt(79.3e9 * 7850.0)


def _centres(config):
    return {name: float(p.centre()) for name, p in config.parameters.items()}


def _lowest(config) -> float:
    """The string's lowest natural angular frequency, top clamped and bit free [rad/s]."""
    v, names = _centres(config), config.model.string_names
    J, k = [v[n] for n in names["J"]], [v[n] for n in names["k"]]
    return 2 * math.pi * natural_modes(J, k, top_free=False).frequencies[0]


def test_impedance_tuning_of_a_string_from_geometry():
    config = drillmc.load_config(FIELD, overrides=['top.tune="impedance"'])
    v = _centres(config)
    assert PIPE_ZETA == pytest.approx(296.5, abs=0.05)
    assert v["k_p"] == pytest.approx(PIPE_ZETA, rel=1e-12)
    assert v["k_i"] == pytest.approx(_lowest(config) ** 2 * v["J_0"], rel=1e-12)
    # the top then matches the pipe at the lowest mode: it reflects (almost) nothing there
    r = reflection(config.model, v, np.array([_lowest(config)]), PIPE_ZETA)[0]
    assert abs(r) == pytest.approx(v["c_r"] / (2 * PIPE_ZETA + v["c_r"]), abs=1e-9)
    assert config.to_dict()["top"]["tune"] == "impedance"
    again = drillmc.load_config(FIELD, overrides=['top.tune="impedance"', "top.k_p=1.0"])
    assert _centres(again)["k_p"] == v["k_p"]  # the tuning replaces any gain the file gives


def test_stiff_tuning_of_a_lumped_string_and_the_compensated_and_z_torque_tops():
    zeta = math.sqrt(698.063 * 2782.25)  # sqrt(k_1 J_1) of the 4-DOF benchmark's lists
    stiff = _centres(drillmc.load_config(NL4, overrides=['top.tune="stiff"']))
    assert (stiff["k_p"], stiff["k_i"]) == pytest.approx((50 * zeta, 5 * 930.0), rel=1e-12)
    soft = drillmc.load_config(
        NL4, overrides=['top.kind="soft_speed"', "top.J_c=400.0", 'top.tune="impedance"']
    )
    assert _centres(soft)["k_i"] == pytest.approx(_lowest(soft) ** 2 * (930.0 - 400.0))
    z = _centres(
        drillmc.load_config(
            NL4,
            overrides=['top.kind="z_torque"', 'top.tune="impedance"', "simulation.dt=0.001"],
        )
    )
    assert z["zeta"] == pytest.approx(zeta) and z["k_p"] == pytest.approx(zeta)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (['top.tune="soft"'], "'soft' is not a tuning; allowed: impedance, stiff"),
        (["top.tune=3"], "3 is not a tuning"),
        (['top.kind="torque"', "top.torque=9000.0", 'top.tune="stiff"'], "no gains to tune"),
    ],
)
def test_a_bad_tuning_is_named(overrides, message):
    raw = tomllib.loads(NL4.read_text())
    if any("torque" in o for o in overrides):
        for key in ("speed", "k_p", "k_i"):
            raw["top"].pop(key)
    with pytest.raises(ConfigError) as caught:
        drillmc.config_from_dict(raw, overrides=overrides)
    assert caught.value.key == "top.tune" and message in caught.value.message


def test_the_result_stores_the_gains_and_info_shows_them(tmp_path, capsys):
    out = tmp_path / "tuned.h5"
    args = ["run", str(FIELD), "-o", str(out), "--samples", "2", "--quiet"]
    assert main([*args, "--set", "simulation.t_end=2.0", "--set", 'top.tune="stiff"']) == 0
    with h5py.File(out) as f:
        k_p, k_i = f["parameters/k_p"][()], f["parameters/k_i"][()]
        stored = tomllib.loads(f.attrs["config"])
    np.testing.assert_allclose(k_p, 50 * PIPE_ZETA, rtol=1e-12)
    np.testing.assert_allclose(k_i, 5 * 500.0, rtol=1e-12)
    assert stored["top"]["tune"] == "stiff"
    capsys.readouterr()
    assert main(["info", str(out)]) == 0
    shown = capsys.readouterr().out
    assert f"k_p = {50 * PIPE_ZETA:.6g} N m s/rad" in shown and "tuned 'stiff'" in shown
    assert f"({50 * PIPE_ZETA * 2 * math.pi / 60 / 1e3:.4g} kN m/rpm)" in shown

"""Damped modes with the controller in the loop, the top's impedance and its reflection
(issue 30 point 4; docs/spec.md section 10): the specification's check values on the 4-DOF
benchmark, and the impedance that the generic linearisation of a top's own equations gives
against the closed forms of a PI and a soft-speed PI."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import drillmc
from drillmc.models.damping import (
    damped_modes,
    law_slope,
    lumped_impedance,
    reflection,
    top_impedance,
)
from drillmc.models.modes import natural_modes

ROOT = Path(__file__).resolve().parents[1]
NL4 = ROOT / "configs" / "navarro_lopez_4dof.toml"


def _benchmark(*overrides: str):
    config = drillmc.load_config(NL4, overrides=list(overrides), numerics=False)
    values = {name: float(p.centre()) for name, p in config.parameters.items()}
    return config.model, values


def test_the_4dof_benchmark_s_damped_modes_are_the_specification_s():
    """docs/spec.md section 10's check: the file's PI at 5 rad/s, the lower layer's law."""
    model, values = _benchmark()
    modes = damped_modes(model, values)
    np.testing.assert_allclose(modes.frequencies, [0.0624, 0.1653, 0.3108], atol=5e-5)
    np.testing.assert_allclose(modes.damping, [0.066, 0.097, 0.192], rtol=0.01)
    assert not modes.unstable.any()
    # the law's slope there: -(T_sb2 - T_cb2) gamma_b exp(-gamma_b Omega), Karnopp's decay
    expected = -(values["T_sb2"] - values["T_cb2"]) * 0.9 * math.exp(-0.9 * 5.0)
    assert modes.slope == pytest.approx(expected, rel=1e-8)
    assert law_slope(model, values, 5.0, layer=1) == pytest.approx(
        -(values["T_sb1"] - values["T_cb1"]) * 0.9 * math.exp(-4.5), rel=1e-8
    )


def test_friction_that_weakens_faster_than_the_mud_damps_makes_a_mode_unstable():
    """At 3 rad/s Karnopp's decay is steeper (dT/dw = -310 N m s/rad against c_b = 50): modes
    grow, and are labelled unstable; at 5 rad/s none does."""
    model, values = _benchmark()
    assert not damped_modes(model, values).unstable.any()
    slow = damped_modes(model, values | {"Omega": 3.0})
    assert slow.slope < -values["c_b"]
    assert slow.unstable.any() and (slow.damping[slow.unstable] < 0).all()
    assert (np.real(slow.eigenvalues[slow.unstable]) > 0).all()


@pytest.mark.parametrize("kind, J_c", [("pi", 0.0), ("soft_speed", 400.0)])
def test_the_impedance_of_a_pi_is_its_closed_form(kind, J_c):
    """``Z(i w) = c_r + k_p + i (w (J - J_c) - k_i / w)``, from the top's own equations."""
    extra = [f'top.kind="{kind}"'] + ([f"top.J_c={J_c}"] if kind == "soft_speed" else [])
    model, values = _benchmark(*extra)
    omega = np.array([0.1, 0.4, 1.0, 3.0])
    Z = top_impedance(model, values, omega)
    J = values["J_0"] - J_c
    closed = values["c_r"] + values["k_p"] + 1j * (omega * J - values["k_i"] / omega)
    np.testing.assert_allclose(Z, closed, rtol=1e-9)


def test_an_impedance_tuned_pi_absorbs_the_lowest_mode():
    """``k_p = zeta``, ``k_i = w_1^2 J`` (Kyllingstad and Nessjoen): the reactance vanishes at
    the string's lowest mode (top clamped, bit free), so ``r(w_1) = (zeta - c_r - k_p) / (zeta +
    c_r + k_p)``, about 0; the file's stiff PI reflects nearly everything there."""
    model, values = _benchmark()
    names = model.string_names
    J = [values[n] for n in names["J"]]
    k = [values[n] for n in names["k"]]
    w_1 = 2 * math.pi * natural_modes(J, k, top_free=False).frequencies[0]
    zeta = lumped_impedance(model, values)
    assert zeta == pytest.approx(math.sqrt(698.063 * 2782.25))
    tuned = values | {"k_p": zeta, "k_i": w_1**2 * values["J_0"]}
    r = reflection(model, tuned, np.array([w_1]), zeta)[0]
    c_r = values["c_r"]
    assert r == pytest.approx((zeta - c_r - zeta) / (zeta + c_r + zeta), abs=1e-9)
    assert abs(r) < 0.2
    assert abs(reflection(model, values, np.array([w_1]), zeta)[0]) > 0.85


def test_a_prescribed_speed_is_a_clamp():
    config = drillmc.load_config(ROOT / "configs" / "rig_best.toml", numerics=False)
    values = {name: float(p.centre()) for name, p in config.parameters.items()}
    assert reflection(config.model, values, np.array([1.0, 10.0]), 1.0).tolist() == [-1, -1]
    assert len(damped_modes(config.model, values).frequencies) >= 1


def test_drillmc_modes_prints_the_damped_modes_and_the_reflection(tmp_path, capsys):
    from drillmc.cli import main

    assert main(["modes", str(NL4)]) == 0
    out = capsys.readouterr().out
    damped = out[out.index("damped modes") :]
    for f, z in (("0.06239", "+0.0665"), ("0.1653", "+0.0970"), ("0.3108", "+0.192")):
        assert f in damped and z in damped
    assert "unstable" not in damped.split("linearised")[0] and "|r|" in damped
    assert "zeta = 1394 N m s/rad, sqrt(k_1 J_1)" in damped
    assert main(["modes", str(NL4), "--layer", "1", "--set", "top.speed=3.0"]) == 0
    slow = capsys.readouterr().out
    assert "unstable" in slow.split("linearised")[0] and "upper layer" in slow
    figure = tmp_path / "modes.png"
    assert main(["modes", str(NL4), "--plot", str(figure)]) == 0
    assert figure.stat().st_size > 0
    capsys.readouterr()
    rig = ROOT / "configs" / "rig_best.toml"
    assert main(["modes", str(rig)]) == 0
    clamped = capsys.readouterr().out
    assert "|r|" not in clamped[clamped.index("damped modes") :]  # a clamp reflects all


def test_a_controller_whose_loop_gain_exceeds_one_grows_without_oscillating():
    """A z_torque whose torque feedback k_p g / zeta exceeds 1 (the benchmark's stiff k_p =
    20,000 against zeta = 296.5: 17) has real eigenvalues above 0, reported as unstable; at the
    string's own scale (k_p = zeta = sqrt(k_1 J_1), the gains tests/test_controllers.py runs)
    none."""
    stiff_model, stiff = _benchmark('top.kind="z_torque"', "simulation.dt=0.001")
    modes = damped_modes(stiff_model, stiff)
    assert modes.growing.size and (modes.growing > 0).all() and not modes.stable
    zeta = math.sqrt(698.063 * 2782.25)
    model, values = _benchmark(
        'top.kind="z_torque"', f"top.k_p={zeta}", f"top.zeta={zeta}", "top.k_i=500.0"
    )
    assert damped_modes(model, values).growing.size == 0

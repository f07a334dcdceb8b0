"""The top-drive controllers (issue 30 point 2): ``soft_speed`` (a PI with inertia compensation)
and ``z_torque`` (a PI whose speed error the measured torque corrects, through three first-order
filters), each against the event-driven reference ``kernels/chain.py`` on docs/spec.md section
7's 4-DOF benchmark: within 5e-4 rad/s at its step, the error falling at least 8x when the step
is halved (float64 throughout)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_chain_kernel import BOUND, NL4, ROOT, _nl4_reference, _values

import drillmc
from drillmc.errors import ConfigError
from drillmc.kernel.bookkeeping import numerics_for
from drillmc.kernel.chain import integrate_chain
from drillmc.laws import LAWS
from drillmc.models.chain import Chain
from drillmc.tops import TOPS

#: Each controller's gains on the benchmark, the reference's top and the kernel's parameters,
#: and its step [s]: the benchmark's own for soft_speed; for z_torque the largest its 0.8 ms
#: low-pass lets RK4 take, rounded down (the step check refuses 0.01 s). The z_torque's gains
#: are the string's own scale (k_p = zeta = sqrt(k_1 J_1), the lumped pipe's impedance): with
#: the benchmark's stiff k_p = 20,000 its torque feedback, k_p g / zeta, would exceed 1.
CONTROLLERS = {
    "soft_speed": (
        {"speed": 5.0, "k_p": 20000.0, "k_i": 5000.0, "J_c": 500.0},
        {"Omega": 5.0, "k_p": 20000.0, "k_i": 5000.0, "J_c": 500.0},
        0.01,
    ),
    "z_torque": (
        {"speed": 5.0, "k_p": 1393.0, "k_i": 500.0, "g": 0.25, "zeta": 1393.0}
        | {"hp": 3.2, "lp": 8e-4},
        {"Omega": 5.0, "k_p": 1393.0, "k_i": 500.0, "g": 0.25, "zeta": 1393.0}
        | {"tau_hp": 3.2, "tau_lp": 8e-4},
        0.002,
    ),
}


def _run(kind: str, values: dict, dt: float, all_speeds: bool = False) -> dict:
    model = Chain(n=3, law=LAWS["karnopp_exp"], top=TOPS[kind])
    run = numerics_for(
        model, dt=dt, output_dt=0.01, t_end=100.0, step_at="t1", all_speeds=all_speeds
    )
    return integrate_chain(model, _values(model, NL4 | values), run)


@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_a_controller_matches_the_reference_and_converges_at_fourth_order(kind):
    reference_top, values, dt = CONTROLLERS[kind]
    ref = _nl4_reference({"kind": kind, "J": 930.0, "c_r": 425.0} | reference_top)
    errors = []
    for step in (dt, dt / 2):
        out = _run(kind, values, step)
        w = out["bit_speed"][0]
        agree = (w == 0.0) == (ref["bit_speed"] == 0.0)  # stick phases counted alike
        assert agree.mean() > 0.995
        assert np.abs(w - ref["bit_speed"])[agree].max() <= BOUND
        # the controller's own output: its motor torque, where its error shows
        errors.append(np.abs(out["motor_torque"][0] - ref["motor_torque"])[agree].max())
    assert errors[0] / errors[1] >= 8.0, errors
    assert errors[1] <= 1e-3 * np.abs(ref["motor_torque"]).max()
    assert out["summary"][0][0] == 0.0  # finite


def test_soft_speed_without_compensation_is_the_pi_bit_for_bit():
    soft = _run("soft_speed", {"Omega": 5.0, "k_p": 20000.0, "k_i": 5000.0, "J_c": 0.0}, 0.01)
    pi = _run("pi", {"Omega": 5.0, "k_p": 20000.0, "k_i": 5000.0, "T_max": math.inf}, 0.01)
    assert soft.keys() == pi.keys()
    for name in soft:
        np.testing.assert_array_equal(soft[name], pi[name], err_msg=name, strict=True)


def test_the_compensation_makes_the_top_lighter():
    """The top moves as J - J_c: its first oscillation about the set speed is faster."""
    gains = {"Omega": 5.0, "k_p": 500.0, "k_i": 100.0}
    heavy = _run("soft_speed", gains | {"J_c": 0.0}, 0.01, all_speeds=True)["speed"][0, 0]
    light = _run("soft_speed", gains | {"J_c": 800.0}, 0.01, all_speeds=True)["speed"][0, 0]
    t = np.arange(heavy.size) * 0.01
    first = [t[np.argmax(top >= 5.0)] for top in (heavy, light)]  # reaching the set speed
    assert first[1] < first[0]


@pytest.mark.parametrize(
    "overrides, key, message",
    [
        (['top.kind="soft_speed"', "top.J_c=930.0"], "top.J_c", "J_c >= J_0"),
        (['top.kind="soft_speed"', "top.limit=9000.0"], "top.limit", "allowed: kind, tune, J,"),
        (['top.kind="z_torque"', "top.lp=0.0"], "top.lp", "must be > 0"),
        (['top.kind="z_torque"'], "simulation.dt", "tau_lp"),
    ],
)
def test_a_controller_s_bad_setting_is_named(overrides, key, message):
    with pytest.raises(ConfigError) as caught:
        drillmc.load_config(ROOT / "configs" / "navarro_lopez_4dof.toml", overrides=overrides)
    assert caught.value.key == key and message in caught.value.message, str(caught.value)

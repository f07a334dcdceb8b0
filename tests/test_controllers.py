"""The top-drive controllers (issue 30 point 2): ``soft_speed`` (a PI with inertia compensation)
and ``z_torque`` (a PI whose speed error the measured torque corrects, through three first-order
filters), each against the event-driven reference ``kernels/chain.py`` on docs/spec.md section
7's 4-DOF benchmark: within 5e-4 rad/s at its step, the error falling at least 8x when the step
is halved (float64 throughout); the ``z_torque`` also under a torque limit that clips, through
its exact clip events (free, clipped, held at the limit, as ``pi``'s: tests/test_pi_limit.py)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_chain_kernel import BOUND, NL4, ROOT, _nl4_reference, _values

import drillmc
from drillmc.errors import ConfigError
from drillmc.kernel.bookkeeping import numerics_for
from drillmc.kernel.chain_run import integrate_chain, model_columns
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
        {"Omega": 5.0, "k_p": 20000.0, "k_i": 5000.0, "J_c": 500.0, "T_max": math.inf},
        0.01,
    ),
    "z_torque": (
        {"speed": 5.0, "k_p": 1393.0, "k_i": 500.0, "g": 0.25, "zeta": 1393.0}
        | {"hp": 3.2, "lp": 8e-4},
        {"Omega": 5.0, "k_p": 1393.0, "k_i": 500.0, "g": 0.25, "zeta": 1393.0}
        | {"tau_hp": 3.2, "tau_lp": 8e-4, "T_max": math.inf},
        0.002,
    ),
}


#: A torque limit [N m] the z_torque reaches on the benchmark (its demand peaks at 15.9 kN m
#: unlimited, at 17.4 s): held at the limit at 14.219 s, clipped at 14.342 s, the bit's first
#: break-away at 14.489 s, free again at 18.371 s.
Z_LIMIT = 14000.0


def _run(
    kind: str, values: dict, dt: float, all_speeds: bool = False, t_end: float = 100.0
) -> dict:
    model = Chain(n=3, law=LAWS["karnopp_exp"], top=TOPS[kind])
    run = numerics_for(
        model, dt=dt, output_dt=0.01, t_end=t_end, step_at="t1", all_speeds=all_speeds
    )
    return integrate_chain(model, _values(model, NL4 | values), run)


def _reference(top: dict, t_end: float, tol: float) -> dict:
    """The benchmark under ``top`` (the reference's), to ``tol`` (relative and absolute)."""
    return _nl4_reference({"J": 930.0, "c_r": 425.0} | top, t_end, tol)


def _longest_run(flags: np.ndarray) -> int:
    """The most consecutive ``True`` in ``flags``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flags.astype(int), [0]])))
    return int((edges[1::2] - edges[::2]).max()) if edges.size else 0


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
    gains = {"Omega": 5.0, "k_p": 20000.0, "k_i": 5000.0, "T_max": math.inf}
    soft = _run("soft_speed", gains | {"J_c": 0.0}, 0.01)
    pi = _run("pi", gains, 0.01)
    assert soft.keys() == pi.keys()
    for name in soft:
        np.testing.assert_array_equal(soft[name], pi[name], err_msg=name, strict=True)


def test_the_compensation_makes_the_top_lighter():
    """The top moves as J - J_c: its first oscillation about the set speed is faster."""
    gains = {"Omega": 5.0, "k_p": 500.0, "k_i": 100.0, "T_max": math.inf}
    heavy = _run("soft_speed", gains | {"J_c": 0.0}, 0.01, all_speeds=True)["speed"][0, 0]
    light = _run("soft_speed", gains | {"J_c": 800.0}, 0.01, all_speeds=True)["speed"][0, 0]
    t = np.arange(heavy.size) * 0.01
    first = [t[np.argmax(top >= 5.0)] for top in (heavy, light)]  # reaching the set speed
    assert first[1] < first[0]


def test_a_limited_z_torque_matches_the_reference_through_its_clip_events():
    """The benchmark's first 30 s under ``Z_LIMIT``: the controller holds at the limit, clips
    while the bit is stuck and frees itself in slip. At the z_torque's step and half of it: the
    bit's speed within the bound, the motor torque never beyond the limit and exactly at it over
    the clip, and its error after the start-up (whose low-pass transient the unlimited test
    measures) falling at least 8x; without refinement, against a reference to 1e-12."""
    reference_top, values, dt = CONTROLLERS["z_torque"]
    ref = _reference({"kind": "z_torque", "limit": Z_LIMIT} | reference_top, 30.0, 1e-12)
    kinds = [e["kind"] for e in ref["events"]]
    assert kinds == ["hold", "clip", "breakaway", "free"], kinds
    after = ref["time"] >= 1.0
    errors = []
    for step in (dt, dt / 2):
        out = _run("z_torque", values | {"T_max": Z_LIMIT}, step, t_end=30.0)
        w = out["bit_speed"][0]
        agree = (w == 0.0) == (ref["bit_speed"] == 0.0)  # stick phases counted alike
        assert agree.mean() > 0.995
        assert np.abs(w - ref["bit_speed"])[agree].max() <= BOUND
        T_m = out["motor_torque"][0]
        assert np.abs(T_m).max() <= Z_LIMIT  # never beyond the limit, not even by rounding
        assert _longest_run(T_m == Z_LIMIT) >= 300  # clipped, exactly, for 3 s and more
        errors.append(np.abs(T_m - ref["motor_torque"])[agree & after].max())
    assert errors[0] <= 1e-5 * Z_LIMIT, errors
    assert errors[0] / errors[1] >= 8.0, errors


def test_a_z_torque_clip_its_step_cannot_resolve_is_not_undone_at_once():
    """Under a 12 kN m limit the z_torque clips at 12.084 s with its demand rising at only 94 N
    m/s, and RK4's step of 2.5 low-pass time constants ends that step 0.4 N m below the limit
    where the exact motion stays 0.02 N m above it: the clip's release margin
    (``z_torque.RELEASE``) keeps the step moving on (without it the sample switched back and
    forth at one instant without end). Clipped, exactly, from there to 13 s as the reference."""
    reference_top, values, dt = CONTROLLERS["z_torque"]
    ref = _reference({"kind": "z_torque", "limit": 12000.0} | reference_top, 13.0, 1e-10)
    assert [e["kind"] for e in ref["events"]] == ["clip"]
    out = _run("z_torque", values | {"T_max": 12000.0}, dt, t_end=13.0)
    assert out["summary"][0][0] == 0.0  # finite, not stalled
    assert np.abs(out["bit_speed"][0] - ref["bit_speed"]).max() <= BOUND
    T_m = out["motor_torque"][0]
    np.testing.assert_array_equal(T_m[1209:], 12000.0)
    # before it, from 1 s on (the start-up's transient is the unlimited test's)
    np.testing.assert_allclose(T_m[100:1209], ref["motor_torque"][100:1209], rtol=1e-6)


def test_a_z_torque_limit_that_never_clips_is_no_limit_bit_for_bit():
    """An infinite limit compiles the plain top; a finite one above every demand compiles the
    modes, whose free mode is the plain top's arithmetic: the same run, bit for bit."""
    model = Chain(n=3, law=LAWS["karnopp_exp"], top=TOPS["z_torque"])
    values = CONTROLLERS["z_torque"][1]
    rows = [_values(model, NL4 | values | {"T_max": limit}) for limit in (math.inf, 1e9)]
    tops = [type(model_columns(model, P)[3]) for P in rows]
    assert tops == [TOPS["z_torque"].columns, TOPS["z_torque"].modes.columns]
    free, limited = (
        _run("z_torque", values | {"T_max": limit}, 0.002) for limit in (math.inf, 1e9)
    )
    assert free.keys() == limited.keys()
    for name in free:
        np.testing.assert_array_equal(free[name], limited[name], err_msg=name, strict=True)


def test_a_limited_soft_speed_clips_its_whole_command_as_the_reference_does():
    """The soft speed's limit clips its whole command, ``v = (J u - J_c (c_r w_0 + S_1)) / (J -
    J_c)`` with ``u = k_p e + k_i I``: in the reference (``kernels/chain.py``, its own
    right-hand side) ``v`` is inside the limit while free, beyond it while clipped, and held at
    it, the integral moving, from 10.014 to 10.040 s (a held mode needs the rate of ``S_1``,
    the string's, which the kernel gives this top: ``Modes.string_rate``). The kernel follows
    it through every switch: the bit's speed within the bound at the benchmark's step and half
    of it, the motor torque at the limit exactly while clipped or held, and its error after the
    start-up falling at least 8x."""
    L, J, J_c, k_p, k_i = 15000.0, 930.0, 500.0, 20000.0, 5000.0
    gains = {"speed": 5.0, "k_p": k_p, "k_i": k_i, "J_c": J_c, "limit": L}
    ref = _reference({"kind": "soft_speed"} | gains, 12.0, 1e-12)
    kinds = [e["kind"] for e in ref["events"]]
    assert kinds == ["free", "breakaway", "hold", "clip", "free"], kinds
    w_0, w_1 = ref["speeds"][0], ref["speeds"][1]
    S_1 = NL4["c"][0] * (w_0 - w_1) + NL4["k"][0] * ref["twists"][0]
    u = k_p * (5.0 - w_0) + k_i * ref["integral"]
    q = (J * u - J_c * (425.0 * w_0 + S_1)) / (J - J_c)
    # each output time's mode: the last event's at or before it (outputs are right-continuous)
    times = [0.0] + [e["time"] for e in ref["events"] if e["kind"] != "breakaway"]
    modes = np.array(["clip", "free", "hold", "clip", "free"])
    mode = modes[np.searchsorted(times, ref["time"], side="right") - 1]
    T_m = ref["motor_torque"]
    held = mode == "hold"
    assert held.sum() >= 2 and np.ptp(ref["integral"][held]) > 0.0  # the integral moves
    np.testing.assert_allclose(q[held], L, rtol=1e-7)
    assert (q[mode == "clip"] > L).all() and (np.abs(q[mode == "free"]) < L).all()
    np.testing.assert_allclose(T_m[mode == "free"], q[mode == "free"], rtol=1e-12)
    assert (T_m[mode != "free"] == L).all()
    values = {"Omega": 5.0, "k_p": k_p, "k_i": k_i, "J_c": J_c, "T_max": L}
    after = ref["time"] >= 1.0
    errors = []
    for step in (0.01, 0.005):
        out = _run("soft_speed", values, step, t_end=12.0)
        w = out["bit_speed"][0]
        agree = (w == 0.0) == (ref["bit_speed"] == 0.0)
        assert agree.mean() > 0.995
        assert np.abs(w - ref["bit_speed"])[agree].max() <= BOUND
        T_k = out["motor_torque"][0]
        assert np.abs(T_k).max() <= L
        assert (T_k[held & agree] == L).all() and (T_k[(mode == "clip") & agree] == L).all()
        errors.append(np.abs(T_k - T_m)[agree & after].max())
    assert errors[0] <= 1e-5 * L, errors
    assert errors[0] / errors[1] >= 8.0, errors


@pytest.mark.parametrize(
    "overrides, key, message",
    [
        (['top.kind="soft_speed"', "top.J_c=930.0"], "top.J_c", "J_c >= J_0"),
        (['top.kind="soft_speed"', "top.limit=0.0"], "top.limit", "must be > 0"),
        (['top.kind="z_torque"', "top.lp=0.0"], "top.lp", "must be > 0"),
        (['top.kind="z_torque"', "top.limit=0.0"], "top.limit", "must be > 0"),
        (['top.kind="z_torque"'], "simulation.dt", "tau_lp"),
    ],
)
def test_a_controller_s_bad_setting_is_named(overrides, key, message):
    with pytest.raises(ConfigError) as caught:
        drillmc.load_config(ROOT / "configs" / "navarro_lopez_4dof.toml", overrides=overrides)
    assert caught.value.key == key and message in caught.value.message, str(caught.value)


#: The 12 kN m case with the release margin taken out, in a process of its own with an empty
#: kernel cache (the margin is compiled in): the mode switches back and forth at one instant.
CHATTER = """
import sys
import drillmc.tops.z_torque as z
z.RELEASE = 0.0
sys.path.insert(0, {tests!r})
from test_controllers import CONTROLLERS, _run
reference_top, values, dt = CONTROLLERS["z_torque"]
out = _run("z_torque", values | {{"T_max": 12000.0}}, dt, t_end=13.0)
print(out["summary"][0][0])
"""


def test_a_top_that_switches_without_end_fails_its_sample_instead_of_hanging(tmp_path):
    """0.10.0's chain kernel counted a top's switches without checking them, so a top whose
    mode switches back and forth at one instant (the z_torque above without its release
    margin) hung the run. The sample now fails after 64 events in a step: flagged non-finite,
    its NaN outputs, and the run goes on (the timeout is a hang's guard, far above the 30 s
    the case takes cold)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    code = CHATTER.format(tests=str(Path(__file__).parent))
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stderr
    assert float(done.stdout.split()[-1]) == 1.0  # nonfinite: failed, not stalled

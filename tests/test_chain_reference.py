"""The event-driven chain reference (kernels/chain.py) checked on its own.

Against the 1-DOF reference (kernels/reference.py) at N = 1, against closed forms and hand-written
equations, by steady states, the energy balance, the PI's anti-windup and the event instants.
Each test runs in about a second or less.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp
from scipy.linalg import expm
from scipy.optimize import brentq

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kernels import chain, reference  # noqa: E402

P = reference.PAPER
KARNOPP = {"name": "karnopp_exp", "gamma_b": P["gamma_b"]}
#: docs/spec.md section 7's benchmark string (below the rotary table) and its rock.
BENCH = {
    "J": (2782.25, 750.0, 471.9698),
    "k": (698.063, 1080.0, 907.48),
    "c": (139.6126, 190.0, 181.49),
    "c_b": 50.0,
}
BENCH_ROCK = {
    "T_sb1": 12115.80762,
    "T_sb2": 13690.6,
    "T_cb1": 7572.3797625,
    "T_cb2": 8556.625,
    "t1": 50.0,
    "t2": 50.0,
    "shape": "step",
}
TABLE = {"J": 930.0, "c_r": 425.0}


def paper_rock(p: dict, shape: str = "step", step_at: str = "midpoint") -> dict:
    keys = ("T_cb1", "T_cb2", "T_sb1", "T_sb2", "t1", "t2")
    return {**{key: p[key] for key in keys}, "shape": shape, "step_at": step_at}


def one_dof(p: dict, t_end: float, shape: str = "step", step_at: str = "midpoint", **kw):
    return chain.simulate_chain(
        [p["J_b"]],
        [p["k"]],
        [p["c"]],
        c_b=p["c_b"],
        law=KARNOPP,
        rock=paper_rock(p, shape, step_at),
        top={"kind": "speed", "Omega": p["Omega"]},
        t_end=t_end,
        output_dt=0.01,
        **kw,
    )


# -- N = 1 is the paper's model: kernels/reference.py -------------------------------------------


@pytest.mark.parametrize(
    ("p", "shape", "step_at", "t_end", "n_sticks"),
    [
        (P, "step", "midpoint", 100.0, 1),
        (P, "linear", "midpoint", 100.0, 0),
        ({**P, "c_b": 0.003}, "step", "midpoint", 40.0, 6),  # re-sticks every 7 s
        ({**P, "c_b": 0.01, "T_sb1": 6.5, "t1": 20.0, "t2": 30.0}, "step", "t1", 40.0, 6),
    ],
    ids=["step", "linear", "resticking-low-damping", "resticking-step-at-t1"],
)
def test_one_inertia_is_the_1dof_reference(p, shape, step_at, t_end, n_sticks):
    ref = reference.simulate(p, shape=shape, step_at=step_at, t_end=t_end)
    got = one_dof(p, t_end, shape, step_at)
    assert len(ref["stick_times"]) == len(got["stick_starts"]) == n_sticks
    # at the chain's default tolerances (1e-10): ~1e-8 rad/s
    assert np.abs(got["bit_speed"] - ref["bit_speed"]).max() < 1e-7
    assert np.abs(got["torque_on_bit"] - ref["torque_on_bit"]).max() < 1e-6
    np.testing.assert_allclose(got["stick_starts"], ref["stick_times"], rtol=0, atol=1e-8)
    np.testing.assert_allclose(got["breakaways"], ref["breakaway_times"], rtol=0, atol=1e-8)
    # the bit is exactly at rest while stuck, the top turns at Omega, and S_1 = T_eb in stick
    stuck = got["bit_speed"] == 0.0
    assert np.array_equal(stuck, ref["bit_speed"] == 0.0)
    assert np.all(got["speeds"][0] == p["Omega"])
    np.testing.assert_allclose(got["motor_torque"][stuck], got["torque_on_bit"][stuck], atol=1e-9)


def test_one_inertia_at_the_reference_tolerances():
    p = {**P, "c_b": 0.003}
    ref = reference.simulate(p, shape="step", t_end=30.0)
    got = one_dof(p, 30.0, rtol=1e-12, atol=1e-12)
    assert np.abs(got["bit_speed"] - ref["bit_speed"]).max() < 1e-10
    np.testing.assert_allclose(got["stick_starts"], ref["stick_times"], rtol=0, atol=1e-12)


def test_one_inertia_under_a_measured_drive_from_a_turning_start():
    knots = np.linspace(0.0, 20.0, 41)
    speeds = 15.0 + 6.0 * np.sin(knots) - np.where((knots > 8) & (knots < 10), 25.0, 0.0)
    p = {**P, "t1": 5.0, "t2": 12.0}
    ref = reference.simulate(
        p, shape="linear", t_end=20.0, drive=(knots, speeds), initial=(3.0, 40.0)
    )
    got = chain.simulate_chain(
        [p["J_b"]],
        [p["k"]],
        [p["c"]],
        c_b=p["c_b"],
        law=KARNOPP,
        rock=paper_rock(p, "linear"),
        top={"kind": "speed", "drive": (knots, speeds)},
        t_end=20.0,
        output_dt=0.01,
        initial={"speeds": [3.0], "twists": [40.0]},
    )
    assert len(ref["stick_times"]) >= 1
    assert np.abs(got["bit_speed"] - ref["bit_speed"]).max() < 1e-7
    np.testing.assert_allclose(got["speeds"][0], np.interp(got["time"], knots, speeds))


def test_stribeck_with_delta_one_is_karnopp_exp():
    p = {**P, "c_b": 0.01}
    a = one_dof(p, 30.0)
    law = {"name": "stribeck", "w_s": 1.0 / P["gamma_b"], "delta": 1.0}
    b = chain.simulate_chain(
        [p["J_b"]],
        [p["k"]],
        [p["c"]],
        c_b=p["c_b"],
        law=law,
        rock=paper_rock(p),
        top={"kind": "speed", "Omega": p["Omega"]},
        t_end=30.0,
        output_dt=0.01,
    )
    assert len(a["stick_starts"]) >= 2
    assert np.abs(a["bit_speed"] - b["bit_speed"]).max() < 1e-7


# -- steady sliding: torque balance ---------------------------------------------------------------


def _steady(T_m: float, d: np.ndarray, T_cb: float) -> tuple[float, np.ndarray]:
    """Coulomb law, torque top: the common speed and the twists that carry the torque down."""
    w = (T_m - T_cb) / (TABLE["c_r"] + BENCH["c_b"] + d.sum())
    S = T_m - TABLE["c_r"] * w - np.concatenate([[0.0], np.cumsum(d[:-1])]) * w
    return w, S / np.asarray(BENCH["k"])


def test_steady_sliding_under_a_torque_top_stays_put():
    d = np.array([20.0, 5.0, 0.0])
    T_cb = 8000.0
    rock = {
        "T_cb1": T_cb,
        "T_cb2": T_cb,
        "T_sb1": 12000.0,
        "T_sb2": 12000.0,
        "t1": 5.0,
        "t2": 8.0,
        "shape": "linear",
    }
    w, phi = _steady(12500.0, d, T_cb)
    r = chain.simulate_chain(
        BENCH["J"],
        BENCH["k"],
        BENCH["c"],
        d=d,
        c_b=BENCH["c_b"],
        law={"name": "coulomb"},
        rock=rock,
        top={"kind": "torque", **TABLE, "torque": 12500.0},
        t_end=20.0,
        output_dt=0.1,
        initial={"speeds": np.full(4, w), "twists": phi},
    )
    assert r["events"] == []
    np.testing.assert_allclose(r["speeds"], w, rtol=1e-10)
    np.testing.assert_allclose(
        r["twists"], phi[:, None] * np.ones((1, r["time"].size)), rtol=1e-10
    )
    np.testing.assert_allclose(r["torque_on_bit"], T_cb, rtol=1e-12)


def test_torque_top_from_rest_settles_into_the_torque_balance():
    # 100 s of the benchmark string (~0.4 s wall): its slowest damped mode decays as ~exp(-0.1 t)
    T_cb, T_m = 7572.3797625, 12500.0
    rock = {
        "T_cb1": T_cb,
        "T_cb2": T_cb,
        "T_sb1": 12115.8,
        "T_sb2": 12115.8,
        "t1": 50.0,
        "t2": 50.0,
    }
    r = chain.simulate_chain(
        BENCH["J"],
        BENCH["k"],
        BENCH["c"],
        c_b=BENCH["c_b"],
        law={"name": "coulomb"},
        rock=rock,
        top={"kind": "torque", **TABLE, "torque": T_m},
        t_end=100.0,
        output_dt=0.1,
    )
    w = r["speeds"][:, -1]
    assert r["stick_starts"] == [] and len(r["breakaways"]) == 1
    assert np.ptp(w) < 1e-4  # everything turns at the top's speed
    assert abs((TABLE["c_r"] + BENCH["c_b"]) * w[0] + T_cb - T_m) < 0.5  # N m, of 12,500


def test_prescribed_top_steady_state_motor_torque():
    # constant speed, coulomb law, started turning at Omega with the twists that hold it
    d = np.array([3.0, 1.0])
    Omega, T_cb, c_b = 4.0, 500.0, 10.0
    S = np.array([T_cb + (c_b + d.sum()) * Omega, T_cb + (c_b + d[1]) * Omega])
    k = np.array([200.0, 300.0])
    r = chain.simulate_chain(
        [10.0, 5.0],
        k,
        [2.0, 1.0],
        d=d,
        c_b=c_b,
        law={"name": "coulomb"},
        rock={"T_cb1": T_cb, "T_cb2": T_cb, "T_sb1": 800.0, "T_sb2": 800.0, "t1": 1, "t2": 2},
        top={"kind": "speed", "Omega": Omega},
        t_end=10.0,
        output_dt=0.5,
        initial={"speeds": [Omega, Omega], "twists": S / k},
    )
    np.testing.assert_allclose(r["speeds"], Omega, rtol=1e-11)
    np.testing.assert_allclose(r["motor_torque"], S[0], rtol=1e-11)


# -- the energy balance ---------------------------------------------------------------------------


def _energy_residual(r: dict, J: np.ndarray, k, c, d, c_b: float, J0: float, c_r: float):
    """``E(T) - E(0) - int (power in - dissipated)``, and ``int |power|`` for scale."""
    w, phi = r["speeds"], r["twists"]
    rel = w[:-1] - w[1:]
    E = 0.5 * (J0 * w[0] ** 2 + J @ w[1:] ** 2 + np.asarray(k) @ phi**2)
    power_in = r["motor_torque"] * w[0]
    lost = (
        c_r * w[0] ** 2
        + np.asarray(c) @ rel**2
        + d @ w[1:] ** 2
        + c_b * w[-1] ** 2
        + r["torque_on_bit"] * w[-1]
    )
    balance = E[-1] - E[0] - simpson(power_in - lost, x=r["time"])
    return balance, simpson(np.abs(power_in) + np.abs(lost), x=r["time"])


def test_energy_balance_field_law_under_a_stiff_pi():
    J, d = np.asarray(BENCH["J"]), np.array([10.0, 0.0, 0.0])
    r = chain.simulate_chain(
        J,
        BENCH["k"],
        BENCH["c"],
        d=d,
        c_b=BENCH["c_b"],
        law={"name": "field", "a": (0.1, 1.91, 8.5, 5.47)},
        rock={"WOB1": 9.7e4, "WOB2": 1.1e5, "t1": 5.0, "t2": 10.0, "shape": "linear"},
        top={"kind": "pi", **TABLE, "speed": 5.0, "k_p": 20000.0, "k_i": 5000.0},
        t_end=20.0,
        output_dt=0.002,
    )
    assert r["events"] == [] and r["stick_starts"] == [] and r["breakaways"] == []
    res, scale = _energy_residual(r, J, BENCH["k"], BENCH["c"], d, BENCH["c_b"], *TABLE.values())
    assert abs(res) < 1e-8 * scale, (res, scale)


def test_energy_balance_through_stick_slip():
    # the benchmark under the stiff PI: two stick phases before 40 s; the integrand has kinks at
    # the events, so the quadrature is looser
    J = np.asarray(BENCH["J"])
    r = chain.simulate_chain(
        J,
        BENCH["k"],
        BENCH["c"],
        c_b=BENCH["c_b"],
        law={"name": "karnopp_exp", "gamma_b": 0.9},
        rock=BENCH_ROCK,
        top={"kind": "pi", **TABLE, "speed": 5.0, "k_p": 2e4, "k_i": 5e3},
        t_end=40.0,
        output_dt=0.002,
    )
    assert len(r["stick_starts"]) == 2
    res, scale = _energy_residual(
        r, J, BENCH["k"], BENCH["c"], np.zeros(3), BENCH["c_b"], *TABLE.values()
    )
    assert abs(res) < 1e-6 * scale, (res, scale)


# -- the field law: smooth, no events -------------------------------------------------------------


def test_field_law_is_the_smooth_ode():
    # two inertias, prescribed speed, a WOB record: the same equations written out by hand
    a0, a1, a2, a3 = 0.003, 1.91, 8.5, 5.47
    J, k, c, c_b, Omega = (0.05, 0.0318), (0.4, 0.5), (1e-3, 1e-4), 0.005, 10.0
    knots, wob = np.array([0.0, 4.0, 6.0, 15.0]), np.array([500.0, 500.0, 900.0, 700.0])
    r = chain.simulate_chain(
        J,
        k,
        c,
        c_b=c_b,
        law={"name": "field", "a": (a0, a1, a2, a3)},
        rock={"wob": (knots, wob)},
        top={"kind": "speed", "Omega": Omega},
        t_end=10.0,
        output_dt=0.01,
        rtol=1e-12,
        atol=1e-12,
    )

    def rhs(t, y):
        p1, p2, w1, w2 = y
        S1, S2 = c[0] * (Omega - w1) + k[0] * p1, c[1] * (w1 - w2) + k[1] * p2
        T = np.interp(t, knots, wob) * a0 * (np.tanh(a1 * w2) + a2 * w2 / (1 + a3 * w2**2))
        return [Omega - w1, w1 - w2, (S1 - S2) / J[0], (S2 - c_b * w2 - T) / J[1]]

    # (at 1e-12 both: at 1e-10 DOP853's own error is ~5e-8 here, the field law's slope at
    # w = 0 being a fast damping, ~500 1/s)
    ref = solve_ivp(
        rhs, (0, 10), [0, 0, 0, 0], method="DOP853", rtol=1e-12, atol=1e-12, t_eval=r["time"]
    )
    assert r["events"] == []
    assert np.abs(r["speeds"][1:] - ref.y[2:]).max() < 1e-7  # of 40 rad/s
    assert np.abs(r["twists"] - ref.y[:2]).max() < 1e-7
    # slip-stick-like cycles (up to ~40 rad/s), the bit turning back through zero with no stick
    assert r["bit_speed"].min() < -0.01 and r["bit_speed"].max() > 30.0
    assert not np.any(r["bit_speed"][1:] == 0.0)


def test_field_wob_record_is_the_linear_transition():
    law = {"name": "field", "a": (0.003, 1.91, 8.5, 5.47)}
    common = dict(
        c_b=0.005, law=law, top={"kind": "speed", "Omega": 10.0}, t_end=12.0, output_dt=0.05
    )
    a = chain.simulate_chain(
        [0.0318],
        [0.073],
        [1e-4],
        **common,
        rock={"WOB1": 500.0, "WOB2": 800.0, "t1": 3.0, "t2": 7.0, "shape": "linear"},
    )
    b = chain.simulate_chain(
        [0.0318], [0.073], [1e-4], **common, rock={"wob": ([3.0, 7.0], [500.0, 800.0])}
    )
    assert np.abs(a["bit_speed"] - b["bit_speed"]).max() < 1e-12


# -- stick and break-away in a string -------------------------------------------------------------

TWO = {"J": (0.02, 0.0318), "k": (0.5, 0.073), "c": (1e-3, 1e-4), "c_b": 0.01}
TWO_ROCK = {"T_cb1": 3.0, "T_cb2": 5.0, "T_sb1": 6.0, "T_sb2": 8.0, "t1": 30.0, "t2": 70.0}


@pytest.fixture(scope="module")
def two_inertias():
    return chain.simulate_chain(
        TWO["J"],
        TWO["k"],
        TWO["c"],
        c_b=TWO["c_b"],
        law=KARNOPP,
        rock=TWO_ROCK,
        top={"kind": "speed", "Omega": 20.0},
        t_end=40.0,
        output_dt=0.01,
    )


def test_two_inertias_first_breakaway_is_the_closed_form(two_inertias):
    # stuck from rest, the rest of the string is linear: x = (phi1, phi2, w1), x' = A x + b
    (J1, _), (k1, k2), (c1, c2), Omega = TWO["J"], TWO["k"], TWO["c"], 20.0
    M = np.zeros((4, 4))
    M[0, 2], M[0, 3] = -1.0, Omega
    M[1, 2] = 1.0
    M[2] = [k1 / J1, -k2 / J1, -(c1 + c2) / J1, c1 * Omega / J1]

    def excess(t):
        p1, p2, w1, _ = expm(M * t) @ [0.0, 0.0, 0.0, 1.0]
        return c2 * w1 + k2 * p2 - TWO_ROCK["T_sb1"]

    t0 = brentq(excess, 1.0, 10.0, xtol=1e-14, rtol=1e-15)
    assert abs(two_inertias["breakaways"][0] - t0) < 1e-9
    time, w_bit = two_inertias["time"], two_inertias["bit_speed"]
    assert np.all(w_bit[time < t0] == 0.0) and np.all(w_bit[(time > t0) & (time < t0 + 1)] > 0)


def test_two_inertias_stick_and_break_away_consistently(two_inertias):
    r = two_inertias
    kinds = [e["kind"] for e in r["events"]]
    assert kinds[:2] == ["breakaway", "stick"] and len(r["stick_starts"]) >= 4
    assert set(kinds) == {"breakaway", "stick"}
    # they alternate, starting with the start-up stick's break-away
    assert all(a != b for a, b in zip(kinds, kinds[1:], strict=False))
    c2, k2 = TWO["c"][1], TWO["k"][1]
    for e in r["events"]:
        t = e["time"]
        f = 1.0 if t >= 0.5 * (TWO_ROCK["t1"] + TWO_ROCK["t2"]) else 0.0  # the step (midpoint)
        T_sb = TWO_ROCK["T_sb1"] + f * (TWO_ROCK["T_sb2"] - TWO_ROCK["T_sb1"])
        w1, w_bit = e["speeds"][1:]
        assert w_bit == 0.0
        T_eb = c2 * w1 + k2 * e["twists"][1]  # by hand, from the event's state
        if e["kind"] == "breakaway":
            assert abs(abs(T_eb) - T_sb) < 1e-8 * T_sb, (t, T_eb, T_sb)
        else:
            assert abs(T_eb) <= T_sb
    # between a stick and the next break-away the bit is exactly at rest; in slip it is not
    time, w_bit = r["time"], r["bit_speed"]
    for t_s, t_b in zip(r["stick_starts"], r["breakaways"][1:], strict=False):
        inside = (time > t_s) & (time < t_b)
        assert inside.any() and np.all(w_bit[inside] == 0.0)
        assert np.all(r["torque_on_bit"][inside] <= TWO_ROCK["T_sb1"])
    for t_b, t_s in zip(r["breakaways"], [*r["stick_starts"], 40.0], strict=False):
        inside = (time > t_b + 1e-3) & (time < t_s - 1e-3)
        assert np.all(w_bit[inside] > 0.0)


# -- the PI controller's torque limit (anti-windup) -----------------------------------------------


@pytest.fixture(scope="module")
def limited_pi():
    top = {"kind": "pi", **TABLE, "speed": 5.0, "k_p": 20000.0, "k_i": 5000.0, "limit": 15000.0}
    return chain.simulate_chain(
        BENCH["J"],
        BENCH["k"],
        BENCH["c"],
        c_b=BENCH["c_b"],
        law={"name": "karnopp_exp", "gamma_b": 0.9},
        rock=BENCH_ROCK,
        top=top,
        t_end=20.0,
        output_dt=0.001,
    )


def test_pi_integral_is_held_while_the_limit_clips(limited_pi):
    r, L = limited_pi, 15000.0
    time, Tm, integ = r["time"], r["motor_torque"], r["integral"]
    pi_events = [e for e in r["events"] if e["kind"] in ("clip", "free", "hold")]
    # from rest the error is 5 rad/s: k_p * 5 = 100 kN m, clipped from t = 0 until the top is
    # near its set speed; later the limit clips again around the first break-away's rebound
    assert pi_events[0]["kind"] == "free" and 0.1 < pi_events[0]["time"] < 0.5
    assert {"clip", "hold", "free"} <= {e["kind"] for e in pi_events}
    edges = [(0.0, "clip")] + [(e["time"], e["kind"]) for e in pi_events] + [(20.0, None)]
    for (t_a, mode), (t_b, _) in zip(edges, edges[1:], strict=False):
        inside = (time > t_a) & (time < t_b)
        if mode == "clip":
            assert np.all(np.abs(Tm[inside]) == L)
            assert np.all(integ[inside] == integ[np.flatnonzero(inside)[0]])  # held exactly
        elif mode == "hold":  # the integral moves just enough to keep u at the limit
            u = 20000.0 * (5.0 - r["speeds"][0, inside]) + 5000.0 * integ[inside]
            assert np.all(np.abs(Tm[inside]) == L)
            np.testing.assert_allclose(np.abs(u), L, rtol=1e-8)
        elif mode == "free":
            u = 20000.0 * (5.0 - r["speeds"][0, inside]) + 5000.0 * integ[inside]
            np.testing.assert_allclose(Tm[inside], u, rtol=1e-12)
            assert np.all(np.abs(Tm[inside]) <= L * (1 + 1e-12))
    assert np.all(integ[time < pi_events[0]["time"]] == 0.0)
    # the motor torque is continuous through every switch: u = +-L there
    for e in pi_events:
        u = 20000.0 * (5.0 - e["speeds"][0]) + 5000.0 * e["integral"]
        assert abs(abs(u) - L) < 1e-8 * L
        assert abs(abs(e["motor_torque"]) - L) < 1e-8 * L


def test_pi_limit_changes_only_what_clips(limited_pi):
    # an unlimited controller winds its integral up far more in the same start-up
    top = {"kind": "pi", **TABLE, "speed": 5.0, "k_p": 20000.0, "k_i": 5000.0}
    free = chain.simulate_chain(
        BENCH["J"],
        BENCH["k"],
        BENCH["c"],
        c_b=BENCH["c_b"],
        law={"name": "karnopp_exp", "gamma_b": 0.9},
        rock=BENCH_ROCK,
        top=top,
        t_end=20.0,
        output_dt=0.001,
    )
    assert np.abs(free["motor_torque"]).max() > 15000.0 * 5
    assert limited_pi["integral"][-1] != free["integral"][-1]


# -- bad input ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"law": {"name": "nope"}}, "law"),
        ({"top": {"kind": "nope"}}, "top"),
        ({"k": [0.073, 0.1]}, "k:"),
        ({"rock": {"T_cb1": 3.0}}, "missing"),
    ],
)
def test_bad_input_is_named(change, message):
    args = {
        "J": [0.0318],
        "k": [0.073],
        "c": [1e-4],
        "c_b": 0.03,
        "law": KARNOPP,
        "rock": paper_rock(P),
        "top": {"kind": "speed", "Omega": 20.0},
        "t_end": 1.0,
        "output_dt": 0.1,
    }
    args.update(change)
    J, k, c = args.pop("J"), args.pop("k"), args.pop("c")
    with pytest.raises(ValueError, match=message):
        chain.simulate_chain(J, k, c, **args)

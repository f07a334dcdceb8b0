"""A PI controller's torque limit in the chain kernel (issue 20, points 3 and 4): the controller's
mode (free, clipped at +-L, held at +-L) is a discrete state of the sample, its switches are
located inside the step as the bit's are, and the held mode is the reference's Filippov solution
(kernels/chain.py). docs/spec.md section 7's 4-DOF benchmark under its stiff PI with a limit."""

from __future__ import annotations

import math

import numpy as np
import pytest

import drillmc
from drillmc.kernel import blocks
from drillmc.kernel.bookkeeping import numerics_for
from drillmc.kernel.chain_run import integrate_chain, model_columns
from drillmc.laws import LAWS
from drillmc.models.chain import Chain
from drillmc.tops import TOPS
from tests.test_chain_kernel import BOUND, NL4, _nl4_reference, _values

MODEL = Chain(n=3, law=LAWS["karnopp_exp"], top=TOPS["pi"])
PI = {"kind": "pi", "J": 930.0, "c_r": 425.0, "speed": 5.0, "k_p": 20000.0, "k_i": 5000.0}
NL4_CONFIG = (
    __import__("pathlib").Path(__file__).resolve().parents[1]
    / "configs"
    / "navarro_lopez_4dof.toml"
)


def _reference(limit: float, t_end: float, output_dt: float = 0.01, tol: float = 1e-10) -> dict:
    return _nl4_reference(PI | {"limit": limit}, t_end, tol, output_dt)


def _kernel(limit: float, t_end: float, dt: float = 0.01, output_dt: float = 0.01) -> dict:
    run = numerics_for(
        MODEL, dt=dt, output_dt=output_dt, t_end=t_end, step_at="t1", refine=1, all_speeds=True
    )
    values = NL4 | {"Omega": 5.0, "k_p": 20000.0, "k_i": 5000.0, "T_max": limit}
    return integrate_chain(MODEL, _values(MODEL, values), run)


def _bit_error(out: dict, ref: dict) -> float:
    w = out["bit_speed"][0]
    agree = (w == 0.0) == (ref["bit_speed"] == 0.0)  # stick phases counted alike
    assert agree.mean() > 0.995, "stick phases differ from the reference's"
    return float(np.abs(w - ref["bit_speed"])[agree].max())


@pytest.mark.parametrize(
    "limit, modes", [(15000.0, {"clip", "hold", "free"}), (13000.0, {"clip", "free"})]
)
def test_4dof_benchmark_under_a_limited_pi_matches_the_reference(limit, modes):
    ref = _reference(limit, 100.0)
    kinds = {e["kind"] for e in ref["events"]}
    assert modes <= kinds, kinds  # the limit clips (and, at 15 kN m, holds) in the window
    out = _kernel(limit, 100.0)
    assert _bit_error(out, ref) <= BOUND
    T_m = out["motor_torque"][0]
    assert np.abs(T_m).max() <= limit  # never beyond the limit, not even by rounding
    assert (T_m == limit).any()  # clipped: exactly at the limit
    assert np.abs(T_m - ref["motor_torque"]).max() <= 1e-4 * limit


def test_the_error_falls_as_dt_to_the_fourth_through_the_clip_events():
    """The benchmark's start-up under the 15 kN m limit (clipped from t = 0, free at 0.29 s, the
    bit's break-away at 7.4 s, held at 10.016 s, clipped at 10.017 s, free at 11.7 s), at dt and
    dt/2 without refinement: the error falls by about 2^4 (>= 8 asserted)."""
    ref = _reference(15000.0, 16.0, output_dt=0.02, tol=1e-12)
    assert [e["kind"] for e in ref["events"]] == ["free", "breakaway", "hold", "clip", "free"]
    errors = []
    for dt in (0.02, 0.01):
        out = _kernel(15000.0, 16.0, dt=dt, output_dt=0.02)
        errors.append(np.abs(out["speed"][0] - ref["speeds"]).max())
    assert errors[0] / errors[1] >= 8.0, errors


def test_a_limit_that_never_clips_is_no_limit_bit_for_bit():
    values = NL4 | {"Omega": 5.0, "k_p": 500.0, "k_i": 100.0}
    rows = [_values(MODEL, values | {"T_max": limit}) for limit in (math.inf, 1e9)]
    tops = [model_columns(MODEL, P)[3] for P in rows]
    assert type(tops[0]) is not type(tops[1])  # a finite limit compiles the switching top
    run = numerics_for(
        MODEL, dt=0.01, output_dt=0.01, t_end=40.0, step_at="t1", refine=1, all_speeds=True
    )
    free, limited = (integrate_chain(MODEL, P, run) for P in rows)
    for name in free:
        assert np.array_equal(free[name], limited[name], equal_nan=True), name


def test_a_run_in_windows_is_one_run():
    """The controller's mode is carried from window to window: a window boundary inside a clip
    episode (10-11.7 s) changes nothing, bit for bit (chunked runs, --resume)."""
    config = drillmc.load_config(
        NL4_CONFIG, overrides=["top.limit=15000.0", "simulation.t_end=20.0"]
    )
    P = drillmc.parameter_matrix(config)
    done = blocks.integrate(config, P)
    whole, summary = done.outputs, done.summary
    n_times = config.n_times
    parts = blocks.allocate(config, 1, n_times)
    part_summary = np.empty_like(summary)
    state = blocks.start(config, 1)
    edges = [0, 1, 1005, 1007, 1100, n_times]
    for k0, k1 in zip(edges[:-1], edges[1:], strict=False):
        window = blocks.allocate(config, 1, k1 - k0)
        blocks.advance(config, P, state, (k0, k1), window, part_summary)
        for name, array in window.items():
            parts[name][..., k0:k1] = array
    for name in whole:
        assert np.array_equal(whole[name], parts[name], equal_nan=True), name
    assert np.array_equal(summary, part_summary, equal_nan=True)


def test_a_limited_pi_under_a_measured_set_speed_matches_the_reference(tmp_path):
    """A set speed from a record (5 +- 1.5 rad/s, period 20 s) under the 15 kN m limit: the
    bit sticks and the controller clips while it is stuck, the bit breaks away clipped and the
    controller frees itself in slip, three times in 60 s; the record's knots end steps."""
    t = np.arange(0.0, 60.01, 0.5)
    speed = 5.0 + 1.5 * np.sin(2 * np.pi * t / 20.0)
    record = tmp_path / "set.csv"
    np.savetxt(record, np.c_[t, speed], delimiter=",", header="time,top_speed", comments="")
    config = drillmc.load_config(
        NL4_CONFIG,
        overrides=[
            f"drive.top_speed={record}",
            "simulation.t_end=60.0",
            "output.dtype='float64'",
            "top.limit=15000.0",
        ],
    )
    outputs = blocks.integrate(config, drillmc.parameter_matrix(config)).outputs
    ref = _nl4_reference(PI | {"speed": (t, speed), "limit": 15000.0}, 60.0)
    kinds = [e["kind"] for e in ref["events"]]
    assert "".join(k[0] for k in kinds[1:]) == "b" + "scbf" * 2 + "sc", kinds
    assert _bit_error(outputs, ref) <= BOUND

"""The chain kernel (drillmc.kernel.chain) against the event-driven chain reference
(kernels/chain.py), model by model: docs/spec.md section 7's 4-DOF benchmark under a stiff and a
soft PI and a constant torque, strings of two inertias under each law, the paper's model through
the chain kernel, a measured drive; and the exact mode switches (w_N exactly 0 in stick, |T_eb| =
T_sb at break-away)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import drillmc
from drillmc import schema
from drillmc.kernel.bookkeeping import numerics, numerics_for
from drillmc.kernel.chain_run import integrate_chain
from drillmc.laws import LAWS
from drillmc.models.chain import Chain
from drillmc.tops import TOPS
from kernels import reference
from kernels.chain import simulate_chain as reference_chain

ROOT = Path(__file__).resolve().parents[1]
#: The accuracy goal of every model at the step it is run with (docs/spec.md section 5) [rad/s].
BOUND = 5e-4

NL4 = {  # docs/spec.md section 7, Navarro-Lopez and Cortes (2007)
    "J": [2782.25, 750.0, 471.9698],
    "k": [698.063, 1080.0, 907.48],
    "c": [139.6126, 190.0, 181.49],
    "c_b": 50.0,
    "gamma_b": 0.9,
    "D_v": 1e-6,
    "T_cb1": 7572.3797625,
    "T_cb2": 8556.625,
    "T_sb1": 12115.80762,
    "T_sb2": 13690.6,
    "t1": 50.0,
    "t2": 50.0,
    "J_0": 930.0,
    "c_r": 425.0,
}


def _values(model: Chain, values: dict) -> np.ndarray:
    """One parameter row of ``model`` from the lists and numbers of ``values``."""
    names = model.string_names
    row = dict(values)
    for kind in ("J", "k", "c", "d"):
        for name, v in zip(names[kind], values.get(kind, [0.0] * len(names[kind])), strict=True):
            row[name] = v
    return np.array([[float(row[name]) for name in model.names]])


def _compare(
    model,
    values,
    ref,
    *,
    t_end=100.0,
    output_dt=0.01,
    dt=0.01,
    refine=16,
    step_at="t1",
    shape="step",
    drive=None,
):
    run = numerics_for(
        model,
        dt=dt,
        output_dt=output_dt,
        t_end=t_end,
        shape=shape,
        step_at=step_at,
        refine=refine,
        all_speeds=True,
        drive_mean=None if drive is None else float(np.mean(drive[1])),
    )
    table = None if drive is None else np.ascontiguousarray(np.stack(drive))
    out = integrate_chain(model, _values(model, values), run, table)
    w, T = out["bit_speed"][0], out["torque_on_bit"][0]
    agree = (w == 0.0) == (ref["bit_speed"] == 0.0)  # stick phases counted alike
    assert agree.mean() > 0.995, "stick phases differ from the reference's"
    error = np.abs(w - ref["bit_speed"])[agree].max()
    return out, error, np.abs(T - ref["torque_on_bit"])[agree].max()


#: The benchmark's rock: the WOB's step at t1 (docs/spec.md section 7).
NL4_ROCK = {key: NL4[key] for key in ("T_cb1", "T_cb2", "T_sb1", "T_sb2", "t1", "t2")} | {
    "shape": "step",
    "step_at": "t1",
}


def _nl4_reference(
    top: dict, t_end: float = 100.0, tol: float | None = None, output_dt: float = 0.01
) -> dict:
    """The benchmark under the reference's ``top`` to ``t_end``, to ``tol`` (relative and
    absolute; ``None``: the reference's default)."""
    v = NL4
    return reference_chain(
        v["J"],
        v["k"],
        v["c"],
        c_b=v["c_b"],
        law={"name": "karnopp_exp", "gamma_b": 0.9},
        rock=NL4_ROCK,
        top=top,
        t_end=t_end,
        output_dt=output_dt,
        **({} if tol is None else {"rtol": tol, "atol": tol}),
    )


@pytest.mark.parametrize("gains, sticks", [((20000.0, 5000.0), True), ((500.0, 100.0), False)])
def test_4dof_benchmark_under_a_pi_matches_the_reference(gains, sticks):
    k_p, k_i = gains
    model = Chain(n=3, law=LAWS["karnopp_exp"], top=TOPS["pi"])
    ref = _nl4_reference(
        {"kind": "pi", "J": 930.0, "c_r": 425.0, "speed": 5.0, "k_p": k_p, "k_i": k_i}
    )
    values = NL4 | {"Omega": 5.0, "k_p": k_p, "k_i": k_i, "T_max": math.inf}
    out, dw, dT = _compare(model, values, ref)
    assert dw <= BOUND
    assert dT <= 1e-6 * NL4["T_sb2"] * 100  # 1e-4 relative to the static torque
    after = out["bit_speed"][0][5001:]  # after the WOB step at 50 s
    assert (after == 0.0).any() == sticks  # the stiff PI sticks again, the soft one does not
    summary = out["summary"][0]
    assert summary[0] == 0.0  # finite


def test_4dof_benchmark_under_a_constant_torque_matches_the_reference():
    model = Chain(n=3, law=LAWS["karnopp_exp"], top=TOPS["torque"])
    ref = _nl4_reference({"kind": "torque", "J": 930.0, "c_r": 425.0, "torque": 11500.0})
    _, dw, _ = _compare(model, NL4 | {"T_m": 11500.0}, ref)
    assert dw <= BOUND


TWO = {
    "J": [0.02, 0.0318],
    "k": [0.2, 0.073],
    "c": [1e-3, 1e-4],
    "d": [0.002],
    "c_b": 0.03,
    "D_v": 1e-6,
    "T_cb1": 3.0,
    "T_cb2": 5.0,
    "T_sb1": 6.0,
    "T_sb2": 8.0,
    "t1": 20.0,
    "t2": 30.0,
    "Omega": 10.0,
}


@pytest.mark.parametrize(
    "law, extra",
    [
        ("karnopp_exp", {"gamma_b": 0.9}),
        ("stribeck", {"w_s": 1.5, "delta": 2.0}),
        ("coulomb", {}),
    ],
)
def test_two_inertias_under_each_sticking_law_match_the_reference(law, extra):
    model = Chain(n=2, law=LAWS[law], top=TOPS["speed"])
    v = TWO | extra
    ref = reference_chain(
        v["J"],
        v["k"],
        v["c"],
        d=v["d"] + [0.0],
        c_b=v["c_b"],
        law={"name": law} | extra,
        rock={key: v[key] for key in ("T_cb1", "T_cb2", "T_sb1", "T_sb2", "t1", "t2")}
        | {"shape": "linear"},
        top={"kind": "speed", "Omega": v["Omega"]},
        t_end=40.0,
        output_dt=0.01,
    )
    out, dw, _ = _compare(model, v, ref, t_end=40.0, shape="linear", dt=0.005)
    assert dw <= BOUND
    assert len(ref["stick_starts"]) >= 3  # re-sticking: the events are exercised


def test_the_field_law_has_no_events_and_matches_the_reference():
    model = Chain(n=2, law=LAWS["field"], top=TOPS["speed"])
    v = TWO | {"a_0": 0.003, "a_1": 1.91, "a_2": 8.5, "a_3": 5.47, "WOB1": 500.0, "WOB2": 800.0}
    ref = reference_chain(
        v["J"],
        v["k"],
        v["c"],
        d=v["d"] + [0.0],
        c_b=v["c_b"],
        law={"name": "field", "a": (0.003, 1.91, 8.5, 5.47)},
        rock={"WOB1": 500.0, "WOB2": 800.0, "t1": 20.0, "t2": 30.0, "shape": "step"},
        top={"kind": "speed", "Omega": v["Omega"]},
        t_end=40.0,
        output_dt=0.01,
    )
    out, dw, _ = _compare(model, v, ref, t_end=40.0, step_at="midpoint", dt=0.002)
    assert dw <= BOUND
    assert out["summary"][0][3] == 0.0  # no stick phase


def test_the_paper_model_through_the_chain_kernel_matches_the_paper_reference():
    """N = 1 under a prescribed speed through the chain kernel (stick phases integrated, not in
    closed form) against kernels/reference.py, a re-sticking sample included."""
    assert Chain(n=1).paper and not Chain(n=1, top=TOPS["pi"]).paper
    for sample in (reference.PAPER, reference.PAPER | {"T_sb1": 7.1, "T_cb1": 2.5}):
        ref = reference.simulate(sample, shape="step", t_end=100.0, output_dt=0.01)
        names = (
            "J_b",
            "c",
            "k",
            "c_b",
            "D_v",
            "gamma_b",
            "T_cb1",
            "T_cb2",
            "T_sb1",
            "T_sb2",
            "t1",
            "t2",
            "Omega",
        )
        chain = _NamedChain(names)
        run = numerics_for(chain, dt=0.01, output_dt=0.01, t_end=100.0, step_at="midpoint")
        out = integrate_chain(chain, np.array([[sample[n] for n in names]]), run)
        w = out["bit_speed"][0]
        agree = (w == 0.0) == (ref["bit_speed"] == 0.0)
        assert agree.mean() > 0.995
        assert np.abs(w - ref["bit_speed"])[agree].max() <= BOUND


class _NamedChain(Chain):
    """The paper's model with the chain kernel's columns (a chain that is not routed to the
    1-DOF kernel), for the test above."""

    def __init__(self, names):
        object.__setattr__(self, "n", 1)
        object.__setattr__(self, "law", LAWS["karnopp_exp"])
        object.__setattr__(self, "top", TOPS["speed"])
        object.__setattr__(self, "_names", names)

    @property
    def index(self):
        return {name: j for j, name in enumerate(self._names)}


def test_stick_is_exact_and_breakaway_is_where_the_string_torque_reaches_the_static_torque():
    model = Chain(n=2, law=LAWS["karnopp_exp"], top=TOPS["speed"])
    v = TWO | {"gamma_b": 0.9}
    run = numerics_for(
        model, dt=0.005, output_dt=0.005, t_end=40.0, shape="linear", all_speeds=True
    )
    out = integrate_chain(model, _values(model, v), run)
    w, T, S = out["bit_speed"][0], out["torque_on_bit"][0], out["string_torque"][0]
    stuck = w == 0.0
    assert stuck.any() and (~stuck).any()
    assert np.array_equal(out["speed"][0, -1][stuck], w[stuck])  # exactly 0.0 in stick
    # in stick the torque on bit is the string's torque, within the static torque
    t = np.arange(w.size) * 0.005
    T_sb = np.interp(t, [0, 20, 30, 40], [6.0, 6.0, 8.0, 8.0])
    assert np.allclose(T[stuck], S[stuck])
    assert np.all(np.abs(S[stuck]) <= T_sb[stuck] * (1 + 1e-9))


def test_the_error_falls_as_dt_to_the_fourth_through_the_events():
    """A 2-inertia string that re-sticks, at dt and dt/2 without refinement: every event lies
    inside a step, and the error against the reference falls by about 2^4 (>= 8 asserted)."""
    model = Chain(n=2, law=LAWS["karnopp_exp"], top=TOPS["speed"])
    v = TWO | {"gamma_b": 0.9}
    ref = reference_chain(
        v["J"],
        v["k"],
        v["c"],
        d=v["d"] + [0.0],
        c_b=v["c_b"],
        law={"name": "karnopp_exp", "gamma_b": 0.9},
        rock={key: v[key] for key in ("T_cb1", "T_cb2", "T_sb1", "T_sb2", "t1", "t2")}
        | {"shape": "linear"},
        top={"kind": "speed", "Omega": v["Omega"]},
        t_end=40.0,
        output_dt=0.02,
        rtol=1e-12,
        atol=1e-12,
    )
    assert len(ref["stick_starts"]) >= 3
    errors = []
    for dt in (0.004, 0.002):
        _, dw, _ = _compare(
            model, v, ref, t_end=40.0, output_dt=0.02, dt=dt, refine=1, shape="linear"
        )
        errors.append(dw)
    assert errors[0] / errors[1] >= 8.0, errors


def test_a_pi_set_speed_from_a_record_matches_the_reference(tmp_path):
    """[top] kind = "pi" follows [drive] top_speed as its set speed, the knots ending steps."""
    import drillmc  # noqa: PLC0415
    from drillmc.kernel import blocks  # noqa: PLC0415

    t = np.arange(0.0, 60.01, 0.5)
    speed = 5.0 + 1.5 * np.sin(2 * np.pi * t / 20.0)
    record = tmp_path / "set.csv"
    np.savetxt(record, np.c_[t, speed], delimiter=",", header="time,top_speed", comments="")
    nl4 = (
        __import__("pathlib").Path(__file__).resolve().parents[1]
        / "configs"
        / "navarro_lopez_4dof.toml"
    )
    config = drillmc.load_config(
        nl4,
        overrides=[f"drive.top_speed={record}", "simulation.t_end=60.0", "output.dtype='float64'"],
    )
    outputs = blocks.integrate(config, drillmc.parameter_matrix(config)).outputs
    ref = reference_chain(
        NL4["J"],
        NL4["k"],
        NL4["c"],
        c_b=NL4["c_b"],
        law={"name": "karnopp_exp", "gamma_b": 0.9},
        rock={key: NL4[key] for key in ("T_cb1", "T_cb2", "T_sb1", "T_sb2", "t1", "t2")}
        | {"shape": "step", "step_at": "t1"},
        top={
            "kind": "pi",
            "J": 930.0,
            "c_r": 425.0,
            "speed": (t, speed),
            "k_p": 20000.0,
            "k_i": 5000.0,
        },
        t_end=60.0,
        output_dt=0.01,
    )
    w = outputs["bit_speed"][0]
    agree = (w == 0.0) == (ref["bit_speed"] == 0.0)
    assert agree.mean() > 0.995
    assert np.abs(w - ref["bit_speed"])[agree].max() <= BOUND
    assert (w == 0.0).any()  # it sticks: the events are exercised under the varying set speed


def test_both_kernels_give_the_paper_model_the_same_summaries():
    """Every summary of the schema, computed once for both kernels
    (:mod:`drillmc.kernel.bookkeeping`), agrees between the paper model's driver and the chain
    driver on the same samples: the counts and flags exactly, the rest to round-off (the two
    integrate the same equations by different arithmetic)."""
    config = drillmc.load_config(ROOT / "configs" / "paper_step.toml", samples=16)
    P = drillmc.parameter_matrix(config)
    resticking = P[:2].copy()  # slower, on stickier rock: stick-slip before the transition too
    for name, value in (("T_sb1", 7.1), ("T_cb1", 2.5), ("Omega", 4.0)):
        resticking[:, schema.PARAMETER_INDEX[name]] = value
    P = np.vstack([P, resticking])
    _, _, paper = drillmc.integrate(config, P, dtype="float64")
    run = numerics(config, "float64")._replace(n=1, n_y=2)
    chain = integrate_chain(_NamedChain(schema.PARAMETER_NAMES), P, run)["summary"]
    assert chain.shape == (18, len(schema.SUMMARIES) + 1)  # and the chain's motor torque swing
    for j, field in enumerate(schema.SUMMARIES):
        if field.dtype.startswith("int"):
            np.testing.assert_array_equal(chain[:, j], paper[:, j], err_msg=field.name)
        else:
            np.testing.assert_allclose(
                chain[:, j], paper[:, j], rtol=1e-9, atol=1e-12, err_msg=field.name
            )
    column = schema.SUMMARY_INDEX
    # the samples exercise every window: stick-slip before t1 and after t2, and none at all
    assert (
        paper[:, column["stick_slip_after"]].any()
        and not paper[:, column["stick_slip_after"]].all()
    )
    assert paper[:, column["stick_slip_before"]].any()
    assert (paper[:, column["stick_slip_period"]] > 0).any()

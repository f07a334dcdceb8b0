"""The rig's candidate models (issue 21 point 4): each ``configs/rig_*.toml`` calibrated on the
rig's excerpt through ``drillmc calibrate --model`` with a tiny budget (a 1 s window, two
generations, a short polish), and what a calibration of any model of the layer may and does fit
(issue 21 point 1)."""

from __future__ import annotations

import tomllib
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest

import drillmc
from benchmarks.rig_inertia import BIT_INERTIA_LOW
from drillmc import calibration as cal
from drillmc.cli import main
from drillmc.config import load_config
from drillmc.laws import LAWS
from drillmc.measurement import read_measurement
from drillmc.models.chain import Chain

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "tests" / "data" / "rig_175_window.csv"
CONFIGS = ROOT / "configs"
CANDIDATES = (
    "rig_1dof",
    "rig_1dof_stribeck",
    "rig_2dof",
    "rig_2dof_stribeck",
    "rig_2dof_coulomb",
    "rig_3dof",
    "rig_field_1dof",
    "rig_field_2dof",
    "rig_best",
)
WINDOW = ("37", "38")


@pytest.fixture
def tiny(monkeypatch):
    """A tiny search budget: two generations, two polish iterations."""
    monkeypatch.setattr(cal.search, "GENERATIONS", 2)
    monkeypatch.setattr(cal.search, "POLISH_ITERATIONS", 2)


def test_every_rig_candidate_is_a_config_with_a_header_saying_what_and_why():
    found = sorted(p.stem for p in CONFIGS.glob("rig_*.toml"))
    assert set(CANDIDATES) <= set(found)
    for name in CANDIDATES:
        text = (CONFIGS / f"{name}.toml").read_text()
        header = [line for line in text.splitlines() if line.startswith("#")]
        assert text.startswith("# ") and len(header) >= 5, name
        assert f"--model configs/{name}.toml" in text, name  # how it is calibrated
        load_config(CONFIGS / f"{name}.toml")  # and it loads


#: Calibrated end to end through the command (the rest share its code from the problem on, and
#: are checked below through the problem and its cost; test_wob.py calibrates a field fit).
END_TO_END = ("rig_1dof", "rig_2dof")


@pytest.mark.parametrize("name", CANDIDATES)
def test_each_candidate_s_problem_and_cost_at_its_start_values(name):
    base = load_config(CONFIGS / f"{name}.toml")
    fitted = cal.default_names(base)
    prob = cal.problem(read_measurement(RIG), (37.0, 38.0), base=base)
    assert prob.names == fitted  # --fit defaults to what the model declares, and its sensors
    assert fitted == cal.default_fit(base.model) + base.sensors.names
    assert prob.config.model.n == base.model.n and prob.config.model.law == base.model.law
    field = base.model.law.name == "field"
    assert (prob.config.drive.wob is not None) == field  # the field law follows the record's WOB
    values = dict(zip(base.model.names, drillmc.parameter_matrix(base)[0], strict=True))
    values |= base.sensors.values
    x = np.array([cal._to_search(n, np.float64(values[n])) for n in fitted])
    for n, (lo, hi) in zip(fitted, prob.bounds, strict=True):
        assert lo <= values[n] <= hi, n  # the start lies in the search's bounds
    # a finite cost, unless the start is past the model's own step limits at the record's step
    # (then it is no candidate: the search starts from a Sobol population over the bounds)
    accurate = bool(cal.accurate(prob, cal.parameter_rows(prob, x[None]))[0])
    assert np.isfinite(cal.cost(prob, x[None])[0]) == accurate
    assert accurate or base.model.n > 1


@pytest.mark.parametrize("name", END_TO_END)
def test_a_candidate_calibrates_on_the_excerpt(name, tiny, tmp_path):
    model_file = CONFIGS / f"{name}.toml"
    out = tmp_path / f"{name}.fit.h5"
    assert (
        main(
            [
                "calibrate",
                str(RIG),
                "-o",
                str(out),
                "--window",
                *WINDOW,
                "--model",
                str(model_file),
                "--quiet",
            ]
        )
        == 0
    )
    base = load_config(model_file)
    with h5py.File(out) as fit:
        fitted = tuple(fit.attrs["fitted"].split(","))
        best = {n: float(fit["best"][n][()]) for n in fitted}
        cost = float(fit.attrs["cost"])
        config = drillmc.config_from_dict(tomllib.loads(fit.attrs["config"]))
    assert fitted == cal.default_fit(base.model)  # --fit defaults to what the model declares
    assert np.isfinite(cost)
    assert config.model.n == base.model.n and config.model.law == base.model.law
    field = base.model.law.name == "field"
    assert (config.drive.wob is not None) == field  # the field law follows the record's WOB
    # the file's cost is the cost of its best values, recomputed through the same problem
    prob = cal.problem(read_measurement(RIG), (37.0, 38.0), fitted, base=base)
    x = np.array([cal._to_search(n, np.float64(best[n])) for n in fitted])
    assert cal.cost(prob, x[None])[0] == pytest.approx(cost, rel=1e-12)
    for n, (lo, hi) in zip(fitted, prob.bounds, strict=True):
        assert lo <= best[n] <= hi


def test_rig_1dof_is_today_s_default_calibration():
    rig = read_measurement(RIG)
    a = cal.problem(rig, (37.0, 38.0))
    b = cal.problem(rig, (37.0, 38.0), base=load_config(CONFIGS / "rig_1dof.toml"))
    assert a.names == b.names == cal.DEFAULT_FIT
    X = np.array(
        [
            cal._to_search(n, np.float64(v))
            for n, v in zip(
                a.names, (2.11e-4, 1.18, 0.105, 1.1e-5, 0.041, 2.96, 5e-5), strict=True
            )
        ]
    )[None]
    assert np.array_equal(cal.cost(a, X), cal.cost(b, X))


@pytest.mark.parametrize(
    ("law", "own"),
    [
        ("karnopp_exp", ("gamma_b", "T_sb1", "T_cb1")),
        ("stribeck", ("w_s", "delta", "T_sb1", "T_cb1")),
        ("coulomb", ("T_sb1", "T_cb1")),
        ("field", ("a_0", "a_1", "a_2", "a_3")),
    ],
)
def test_each_law_declares_what_a_calibration_fits(law, own):
    model = Chain(n=2, law=LAWS[law])
    fit = cal.default_fit(model)
    assert fit == ("J_1", "J_2", "k_1", "k_2", "c_1", "c_2", "c_b", *own)
    assert set(fit) <= set(cal.fittable(model))
    if law == "field":  # WOB1 and a_0 are one scale; a measured WOB is the record's
        assert "WOB1" in cal.fittable(model) and "WOB1" not in cal.fittable(model, wob=True)


@pytest.mark.parametrize(
    ("name", "flat"),
    [
        ("rig_2dof", ("T_cb1",)),
        ("rig_2dof_stribeck", ("T_cb1",)),
        ("rig_2dof_coulomb", ("T_cb1",)),
        ("rig_field_2dof", ("a_0", "a_1")),
    ],
)
def test_each_law_s_constant_friction_yardstick_fits_only_what_acts_in_it(name, flat):
    base = load_config(CONFIGS / f"{name}.toml")
    model = base.model
    prob = cal.problem(read_measurement(RIG), (37.0, 38.0), base=base)
    string = ("J_1", "J_2", "k_1", "k_2", "c_1", "c_2", "c_b")
    assert cal.coulomb_names(prob) == (*string, *flat)
    # the member's slip torque does not move with the speed: its constants hold in every row
    bounds = cal.default_bounds(model, base)
    names = cal.coulomb_names(prob)
    flat_prob = replace(
        prob, names=names, bounds=tuple(bounds[n] for n in names), coulomb_only=True
    )
    P = cal.parameter_rows(flat_prob, np.array(flat_prob.search_bounds).mean(axis=1)[None])[0]
    index = model.index
    for name, value in model.law.constant:
        assert P[index[name]] == value
    layer = ("WOB1", "WOB1") if model.law.layer == ("WOB",) else ("T_cb1", "T_sb1")
    A, B = (P[index[n]] for n in layer)
    torques = [
        model.law.slip_torque(model.law.column_tuple(index), P, w, A, B) for w in (5.0, 10.0, 20.0)
    ]
    assert max(torques) - min(torques) <= 1e-9 * max(abs(t) for t in torques)


def test_the_field_law_s_yardstick_is_fitted_in_its_own_space(tiny, tmp_path):
    """``cost_coulomb`` of a field fit is the regularised Coulomb torque's (``a_2 = 0``), fitted
    over the string and ``a_0``, ``a_1``: the model itself was refitted before."""
    base = load_config(CONFIGS / "rig_field_1dof.toml")
    prob = cal.problem(read_measurement(RIG), (37.0, 38.0), base=base)
    baseline = cal.coulomb(prob, seed=0)
    assert tuple(baseline.values) == ("J_b", "k", "c", "c_b", "a_0", "a_1")
    flat = replace(prob, names=tuple(baseline.values), coulomb_only=True, bounds=prob.bounds[:6])
    assert baseline.cost == pytest.approx(float(cal.cost(flat, baseline.x[None])[0]), rel=1e-12)


@pytest.mark.parametrize("kind", ["torque", "pi"])
def test_a_driven_top_is_run_at_the_record_s_top_speed(kind, tiny, tmp_path, capsys):
    text = (CONFIGS / "rig_2dof.toml").read_text()
    top = {
        "torque": 'kind = "torque"\nJ = 5e-3\nc_r = 1e-3\ntorque = 1.0',
        "pi": 'kind = "pi"\nJ = 5e-3\nc_r = 1e-3\nk_p = 0.5\nk_i = 2.0\nspeed = 5.0',
    }[kind]
    model = tmp_path / "driven.toml"
    model.write_text(text.replace('kind = "speed"\nspeed = 5.0         # rad/s', top))
    assert load_config(model).model.top.kind == kind
    out = tmp_path / "driven.fit.h5"
    assert (
        main(
            [
                "calibrate",
                str(RIG),
                "-o",
                str(out),
                "--window",
                *WINDOW,
                "--model",
                str(model),
                "--fit",
                "k_2,T_sb1",
                "--quiet",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no motor side" in err and "prescribed-speed" in err
    with h5py.File(out) as fit:
        config = drillmc.config_from_dict(tomllib.loads(fit.attrs["config"]))
    assert config.model.top.kind == "speed" and config.model.n == 2
    # the same fit as the prescribed-speed model's
    rig = read_measurement(RIG)
    a = cal.problem(rig, (37.0, 38.0), ("k_2", "T_sb1"), base=load_config(model))
    b = cal.problem(
        rig, (37.0, 38.0), ("k_2", "T_sb1"), base=load_config(CONFIGS / "rig_2dof.toml")
    )
    X = np.array([[0.2, 2.9]])
    assert np.array_equal(cal.cost(a, X), cal.cost(b, X))


def test_rig_best_is_the_comparison_s_winner_at_its_documented_fit():
    """configs/rig_best.toml holds the comparison's winner, the single-disc Stribeck model read
    on the bit through a lag, at its best fit on 37-41 s (docs: "Which model is the rig?"): its
    values give the documented cost there, from the excerpt, and it is that candidate's model
    and sensors."""
    best = load_config(CONFIGS / "rig_best.toml")
    stribeck = load_config(CONFIGS / "rig_1dof_stribeck.toml")
    assert best.model.n == stribeck.model.n and best.model.law == stribeck.model.law
    fitted = cal.default_fit(best.model)
    values = dict(zip(best.model.names, drillmc.parameter_matrix(best)[0], strict=True))
    prob = cal.problem(read_measurement(RIG), (37.0, 41.0), fitted, base=best)
    x = np.array([cal._to_search(n, np.float64(values[n])) for n in fitted])
    assert cal.cost(prob, x[None])[0] == pytest.approx(0.05790, abs=5e-6)
    # its bit inside the comparison's bound, the record's lowest estimate of it and up
    assert values[best.model.string_names["J"][-1]] >= BIT_INERTIA_LOW
    # the winner's sensors: the torque on the bit through its fitted lag
    assert best.sensors.torque.name == "bit" and best.sensors.instrument.name == "lag"
    assert best.sensors.values["tau_torque"] == pytest.approx(0.0101, abs=5e-5)

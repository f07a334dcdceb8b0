"""Calibration of any model of the layer (issue 20 point 7, issue 21 point 1): ``drillmc
calibrate ... --model MODEL.toml`` with ``--fit`` naming chain parameters, on a short window and
a few generations; the paper's path is tests/test_calibration.py's."""

from __future__ import annotations

import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import rerun_fit

import drillmc
from drillmc import calibration as cal
from drillmc.cli import CALIBRATION_FIT, main
from drillmc.config import load_config
from drillmc.measurement import read_measurement

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "tests" / "data" / "rig_175_window.csv"
RIG_2DOF = ROOT / "configs" / "rig_2dof.toml"
WINDOW = ("37", "38")
FIT = ("k_2", "J_2", "T_sb1")


@pytest.fixture(scope="module")
def chain_fit(tmp_path_factory):
    """The 2-inertia rig string fitted on a 1 s window in a few generations."""
    out = tmp_path_factory.mktemp("chain") / "rig2.fit.h5"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cal, "GENERATIONS", 4)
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
                    str(RIG_2DOF),
                    "--fit",
                    ",".join(FIT),
                    "--quiet",
                ]
            )
            == 0
        )
    return out


def test_a_chain_calibration_writes_its_parameters_with_the_model_s_units(chain_fit):
    model = load_config(RIG_2DOF).model
    specs = {p.name: p for p in model.parameters}
    with h5py.File(chain_fit) as fit:
        assert sorted(fit["best"]) == sorted(FIT)
        for name in FIT:
            assert fit[f"best/{name}"].shape == ()
            assert fit[f"best/{name}"].attrs["units"] == specs[name].units
            assert specs[name].long_name in fit[f"best/{name}"].attrs["long_name"]
        assert fit.attrs["fitted"] == ",".join(FIT)
        # the same budget rule for every chain: exactly 15 Halton candidates a parameter
        assert fit.attrs["start_design"] == "halton"
        assert fit.attrs["population"] == cal.POPULATION * len(FIT)
        assert np.isfinite(fit.attrs["cost"]) and np.isfinite(fit["fit/bit_speed"][:]).all()
        config = drillmc.config_from_dict(tomllib.loads(fit.attrs["config"]))
        assert config.model.n == 2 and config.model.top.kind == "speed"
        for name in FIT:  # plain numbers, the fit's
            assert config.parameters[name].to_toml_value() == pytest.approx(
                float(fit["best"][name][()])
            )
        assert (
            config.parameters["T_sb2"].to_toml_value()
            == config.parameters["T_sb1"].to_toml_value()
        )  # one rock layer
        assert len(config.initial_state) == config.model.n_state


def test_drillmc_run_reproduces_the_chain_fit(chain_fit, tmp_path):
    fitted, rerun, _ = rerun_fit(
        chain_fit, tmp_path, {"bit_speed": "bit_speed", "torque_on_bit": "string_torque"}
    )
    for name in fitted:  # bit for bit
        assert np.array_equal(rerun[name], fitted[name]), name


def test_the_chain_start_is_a_quasi_static_break_away():
    base = load_config(RIG_2DOF)
    rig = read_measurement(RIG)
    prob = cal.problem(rig, (37.0, 38.0), FIT, base=base)
    P = cal.parameter_rows(prob, np.array([[np.log(1.5), np.log(3e-4), 2.5]]))
    phi_1, phi_2, w_1, w_2 = cal.chain_state(prob, P)[0]
    index, omega = prob.config.model.index, prob.data.top_speed[0]
    assert w_2 == 0.0 and w_1 == omega
    assert P[0, index["k_1"]] * phi_1 == pytest.approx(2.5)  # every spring carries T_sb
    assert P[0, index["k_2"]] * phi_2 + P[0, index["c_2"]] * w_1 == pytest.approx(2.5)
    assert P[0, index["T_sb2"]] == P[0, index["T_sb1"]]  # one rock layer
    signals = cal.signals(prob, np.array([[np.log(1.5), np.log(3e-4), 2.5]]))
    assert signals.string_torque[0, 0] == pytest.approx(2.5)  # the kernel's, from T_sb


def test_the_chain_default_fit_and_its_bounds():
    model = load_config(RIG_2DOF).model
    assert cal.default_fit(model) == (
        "J_1",
        "J_2",
        "k_1",
        "k_2",
        "c_1",
        "c_2",
        "c_b",
        "gamma_b",
        "T_sb1",
        "T_cb1",
    )
    assert set(cal.default_fit(model)) <= set(cal.fittable(model))
    assert "T_sb2" not in cal.fittable(model) and "Omega" not in cal.fittable(model)
    assert cal.default_fit(drillmc.config.PAPER) == cal.DEFAULT_FIT == CALIBRATION_FIT


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--model", str(RIG_2DOF), "--fit", "k_2,J_b"], "'J_b' cannot be fitted"),
        (["--model", str(RIG_2DOF), "--fit", "k_2,T_sb2"], "'T_sb2' cannot be fitted"),
        (["--model", str(RIG_2DOF), "--fit", "k_2", "--bounds", "k_2=0:1"], "0 < lo"),
    ],
)
def test_bad_chain_calibrations_are_refused_in_one_line(args, words, tmp_path, capsys):
    argv = [
        "calibrate",
        str(RIG),
        "-o",
        str(tmp_path / "f.h5"),
        "--window",
        *WINDOW,
        "--quiet",
        *args,
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1
    assert not (tmp_path / "f.h5").exists()


def test_the_paper_model_through_model_is_today_s_path(tmp_path):
    """``--model`` naming the paper's model fits exactly what no ``--model`` fits."""
    rig = read_measurement(RIG)
    paper = tmp_path / "paper.toml"
    paper.write_text("[simulation]\nt_end = 1.0\n")
    a = cal.problem(rig, (37.0, 38.0), ("k", "T_sb1"))
    b = cal.problem(rig, (37.0, 38.0), ("k", "T_sb1"), base=load_config(paper))
    X = np.array([[0.1, 2.9], [0.2, 3.1]])
    assert np.array_equal(cal.parameter_rows(a, X), cal.parameter_rows(b, X))
    assert np.array_equal(cal.cost(a, X), cal.cost(b, X))


def test_the_rig_2dof_configuration_runs(tmp_path):
    out = tmp_path / "rig2.h5"
    assert (
        main(["run", str(RIG_2DOF), "-o", str(out), "--quiet", "--set", "simulation.t_end=3.0"])
        == 0
    )
    with h5py.File(out) as run:
        w = run["bit_speed"][0]
        assert np.isfinite(w).all() and (w == 0.0).any() and w.max() > 5.0  # stick-slip


def test_info_verify_and_plot_read_a_chain_fit(chain_fit, tmp_path, capsys):
    assert main(["info", str(chain_fit)]) == 0
    assert "best/k_2" in capsys.readouterr().out
    assert main(["verify", str(chain_fit), "--quiet"]) == 0
    assert main(["plot", str(chain_fit), "-o", str(tmp_path), "--quiet"]) == 0
    assert len(list(tmp_path.iterdir())) == 2

"""The record's weight on bit (issue 21 point 4): a record's ``wob`` channel [N], and the field
law driven by it (``[drive] wob``): in the chain kernel the law's WOB follows the record,
piecewise linear between its knots, which end the steps, against ``kernels/chain.py`` given the
same piecewise-linear WOB."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import rerun_fit

import drillmc
from drillmc.cli import main
from drillmc.errors import ConfigError
from drillmc.kernel import blocks
from drillmc.measurement import RIG_COLUMNS, read_measurement
from kernels.chain import simulate_chain as reference_chain

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "tests" / "data" / "rig_175_window.csv"
MAT = ROOT / "tests" / "data" / "175_completo_1.mat"
#: The accuracy goal of the chain kernel at its step (docs/spec.md section 5) [rad/s].
BOUND = 5e-4
#: A 2-inertia rig-scale string under the field law (configs/rig_field_2dof.toml's scale).
LAW = (0.0023, 1.0, 1.28, 0.25)
STRING = {"J": [1.0e-3, 2.0e-3], "k": [20.0, 1.18], "c": [0.01, 0.105]}


def _record(path: Path, wob: np.ndarray, t: np.ndarray) -> Path:
    speed = 5.0 + 2.0 * np.sin(2.0 * np.pi * t / 1.7)
    np.savetxt(
        path,
        np.c_[t, speed, wob],
        delimiter=",",
        header="time,top_speed,wob",
        comments="",
        fmt="%.10g",
    )
    return path


def _config(tmp_path: Path, record: Path | None, t_end: float, *, wob: bool = True):
    raw = {
        "string": STRING,
        "top": {"kind": "speed", "speed": 5.0},
        "bit": {"law": "field", **{f"a_{i}": v for i, v in enumerate(LAW)}},
        "parameters": {"c_b": 1e-3, "WOB1": 550.0, "WOB2": 550.0, "t1": 100.0, "t2": 100.0},
        "simulation": {"t_end": t_end, "dt": 2e-4, "output_dt": 1e-3, "n_samples": 1, "refine": 1},
        "output": {"dtype": "float64"},
    }
    if record is not None:
        raw["drive"] = {"top_speed": str(record), "wob": wob}
    return drillmc.config_from_dict(raw)


def test_the_rig_record_s_wob_is_read_in_newtons_from_the_mat_file_and_the_excerpt():
    excerpt = read_measurement(RIG)
    assert excerpt.wob is not None and len(excerpt.wob) == len(excerpt.time) == 5001
    assert 400.0 < excerpt.wob.min() < excerpt.wob.max() < 700.0  # N (the rig's ~550 N)
    whole = read_measurement(MAT, columns=RIG_COLUMNS, speed_unit="rpm")
    window = whole.window(36.5, 41.5)

    def ten_digits(values):  # the excerpt's precision
        return np.array([float(f"{v:.10g}") for v in values])

    assert np.array_equal(ten_digits(window.wob), excerpt.wob)
    assert np.array_equal(ten_digits(window.time), excerpt.time)


def test_the_excerpt_s_other_columns_are_unchanged():
    lines = RIG.read_text().splitlines()
    assert lines[0] == "time,top_speed,bit_speed,torque_on_bit,wob"
    assert lines[1] == "36.5,5.005373178,0.8622798471,2.697372,547.291671"
    assert len(lines) == 5002


def test_a_wob_column_that_the_record_lacks_is_named(tmp_path, capsys):
    argv = [
        "calibrate",
        str(RIG),
        "-o",
        str(tmp_path / "f.h5"),
        "--window",
        "37",
        "38",
        "--columns",
        "wob=WOB_x",
        "--quiet",
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--columns" in err and "'WOB_x'" in err and err.count("\n") == 1


def test_the_field_law_follows_a_measured_wob_as_the_reference_does(tmp_path):
    """Within the bound at the rig's step, and 4th order: the WOB's knots (every 10 ms, 20 and
    40 steps apart) end the steps, so the law sees a WOB linear on each."""
    t = np.arange(0.0, 6.0005, 0.01)
    wob = 550.0 + 120.0 * np.sin(2.0 * np.pi * t / 0.9) + 40.0 * np.cos(2.0 * np.pi * t / 0.23)
    record = _record(tmp_path / "rec.csv", wob, t)
    config = _config(tmp_path, record, 6.0)
    assert np.array_equal(config.drive.wob, np.array([float(f"{v:.10g}") for v in wob]))
    ref = reference_chain(
        STRING["J"],
        STRING["k"],
        STRING["c"],
        c_b=1e-3,
        law={"name": "field", "a": LAW},
        rock={"wob": (config.drive.time, config.drive.wob)},
        top={"kind": "speed", "Omega": 5.0, "drive": (config.drive.time, config.drive.top_speed)},
        t_end=6.0,
        output_dt=1e-3,
        rtol=1e-12,
        atol=1e-12,
    )
    errors = []
    for dt in (5e-4, 2.5e-4):
        run = config.replace(dt=dt)
        outputs = blocks.integrate(run, drillmc.parameter_matrix(run)).outputs
        errors.append(np.abs(outputs["bit_speed"][0] - ref["bit_speed"]).max())
    assert errors[0] <= BOUND and errors[1] <= BOUND
    assert errors[0] / errors[1] >= 10.0, errors  # 2^4 = 16: fourth order
    # the WOB matters: the same run at the constant WOB1 is far off the reference
    constant = reference_chain(
        STRING["J"],
        STRING["k"],
        STRING["c"],
        c_b=1e-3,
        law={"name": "field", "a": LAW},
        rock={"WOB1": 550.0, "WOB2": 550.0, "t1": 100.0, "t2": 100.0},
        top={"kind": "speed", "Omega": 5.0, "drive": (config.drive.time, config.drive.top_speed)},
        t_end=6.0,
        output_dt=1e-3,
    )
    assert np.abs(constant["bit_speed"] - ref["bit_speed"]).max() > 100 * BOUND


def test_a_constant_wob_record_is_the_constant_wob_run_bit_for_bit(tmp_path):
    t = np.arange(0.0, 2.0005, 0.01)
    record = _record(tmp_path / "rec.csv", np.full(t.shape, 550.0), t)
    measured = _config(tmp_path, record, 2.0)
    constant = _config(tmp_path, record, 2.0, wob=False)
    a = blocks.integrate(measured, drillmc.parameter_matrix(measured)).outputs
    b = blocks.integrate(constant, drillmc.parameter_matrix(constant)).outputs
    for name in ("bit_speed", "torque_on_bit", "string_torque"):
        assert np.array_equal(a[name], b[name])


def test_a_run_stores_its_wob_and_reads_it_back(tmp_path):
    t = np.arange(0.0, 1.0005, 0.01)
    record = _record(tmp_path / "rec.csv", 500.0 + 100.0 * t, t)
    config = _config(tmp_path, record, 1.0)
    (tmp_path / "run.toml").write_text(config.to_toml())
    assert (
        main(["run", str(tmp_path / "run.toml"), "-o", str(tmp_path / "run.h5"), "--quiet"]) == 0
    )
    with h5py.File(tmp_path / "run.h5") as f:
        assert np.array_equal(f["drive/wob"][:], config.drive.wob)
        assert f["drive/wob"].attrs["units"] == "N"
    with drillmc.open_result(tmp_path / "run.h5") as result:
        assert result.config.drive == config.drive
    record.write_text(record.read_text().replace("\n500,", "\n501,"))  # the record changes
    assert main(["verify", str(tmp_path / "run.h5"), "--quiet"]) == 0  # stands on its own


@pytest.mark.parametrize(
    ("law", "record", "words"),
    [
        ("karnopp_exp", True, "has no weight on bit"),
        ("field", False, "drive.top_speed names no record"),
    ],
)
def test_a_measured_wob_is_refused_where_it_has_no_meaning(tmp_path, law, record, words):
    t = np.arange(0.0, 1.0005, 0.01)
    path = _record(tmp_path / "rec.csv", np.full(t.shape, 550.0), t)
    law_values = {f"a_{i}": v for i, v in enumerate(LAW)} if law == "field" else {}
    raw = {
        "bit": {"law": law} | law_values,
        "string": STRING,
        "parameters": {"WOB1": 550.0, "WOB2": 550.0} if law == "field" else {},
        "drive": {"wob": True} | ({"top_speed": str(path)} if record else {}),
        "simulation": {"t_end": 1.0, "dt": 2e-4, "output_dt": 1e-3},
    }
    with pytest.raises(ConfigError, match=words) as info:
        drillmc.config_from_dict(raw)
    assert info.value.key == "drive.wob"


def test_a_negative_wob_is_refused(tmp_path):
    t = np.arange(0.0, 1.0005, 0.01)
    path = _record(tmp_path / "rec.csv", 550.0 - 1000.0 * t, t)
    with pytest.raises(ConfigError, match="must be >= 0"):
        _config(tmp_path, path, 1.0)


def test_a_field_fit_follows_the_record_s_wob_and_drillmc_run_reproduces_it(tmp_path, monkeypatch):
    from drillmc import calibration as cal  # noqa: PLC0415

    monkeypatch.setattr(cal.search, "GENERATIONS", 1)
    monkeypatch.setattr(cal.search, "POLISH_ITERATIONS", 1)
    out = tmp_path / "field.fit.h5"
    assert (
        main(
            [
                "calibrate",
                str(RIG),
                "-o",
                str(out),
                "--window",
                "37",
                "38",
                "--model",
                str(ROOT / "configs" / "rig_field_1dof.toml"),
                "--fit",
                "a_0,a_2",
                "--quiet",
            ]
        )
        == 0
    )
    fitted, rerun, rerun_file = rerun_fit(out, tmp_path)
    assert np.array_equal(rerun["bit_speed"], fitted["bit_speed"])  # bit for bit
    with h5py.File(out) as fit:
        start = float(fit.attrs["start"])
    config = drillmc.load_config(tmp_path / "fitted.toml")
    rig = read_measurement(RIG)
    on_run = (rig.time >= start - 5e-4) & (rig.time <= 38.0 + 5e-4)
    assert np.array_equal(config.drive.wob, rig.wob[on_run])  # the record's, sample for sample
    assert config.parameters["WOB1"].centre() == rig.wob[on_run].max()  # the step checks'
    with h5py.File(rerun_file) as run:
        assert np.array_equal(run["drive/wob"][:], config.drive.wob)


@pytest.mark.parametrize("where", ["record", "model"])
def test_a_field_fit_whose_wob_is_zero_throughout_is_refused_before_fitting(
    where, tmp_path, monkeypatch, capsys
):
    from drillmc import calibration as cal  # noqa: PLC0415

    def unreached(*args, **kwargs):
        raise AssertionError("fitted a law whose torque is 0 whatever its parameters")

    monkeypatch.setattr(cal, "fit", unreached)
    rig = np.genfromtxt(RIG, delimiter=",", names=True)
    model = ROOT / "configs" / "rig_field_1dof.toml"
    if where == "record":  # the record's wob channel is 0 N throughout
        names = rig.dtype.names
        columns = [np.zeros(len(rig)) if n == "wob" else rig[n] for n in names]
    else:  # no wob channel, and the model's WOB1 is 0 N and not fitted
        names = ("time", "top_speed", "bit_speed", "torque_on_bit")
        columns = [rig[n] for n in names]
        model = tmp_path / "zero.toml"
        text = (ROOT / "configs" / "rig_field_1dof.toml").read_text()
        model.write_text(
            text.replace("WOB1 = 565.0", "WOB1 = 0.0").replace("WOB2 = 565.0", "WOB2 = 0.0")
        )
    data = tmp_path / "record.csv"
    np.savetxt(
        data,
        np.column_stack(columns),
        delimiter=",",
        header=",".join(names),
        comments="",
        fmt="%.10g",
    )
    out = tmp_path / "f.fit.h5"
    assert (
        main(
            [
                "calibrate",
                str(data),
                "-o",
                str(out),
                "--window",
                "37",
                "41",
                "--model",
                str(model),
                "--quiet",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    law = "the field law's torque is WOB a_0 (...), 0 whatever its parameters"
    if where == "record":
        assert "--window: the record's wob is 0 N throughout the run [36.946, 41] s" in err
    else:
        assert "--model: parameters.WOB1 is 0 N and the record has no wob channel" in err
    assert law in err and not out.exists()

"""``drillmc calibrate ... --validate T0 T1`` (issue 21 point 2): the best fit, not refitted, run
on a window the fit never saw, stored as /validate laid out as /data and /fit; on the excerpt,
fit window 37-39 s, validation 39-41 s, a search of two generations (the search's quality is
tests/test_calibration.py's)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from drillmc import calibration as cal
from drillmc.cli import main
from drillmc.measurement import low_pass, read_measurement
from drillmc.merit import hysteresis

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "tests" / "data" / "rig_175_window.csv"
RIG_2DOF = ROOT / "configs" / "rig_2dof.toml"
FIT_WINDOW = ("37", "39")
VALIDATE = ("39", "41")


def calibrate(out: Path, *args: str) -> int:
    """A calibration of the excerpt on the fit window with a tiny search budget."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cal, "GENERATIONS", 2)
        mp.setattr(cal, "POLISH_ITERATIONS", 2)
        return main(
            ["calibrate", str(RIG), "-o", str(out), "--window", *FIT_WINDOW, "--quiet", *args]
        )


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    """The paper's model and a 2-inertia chain, validated; the paper's also without."""
    where = tmp_path_factory.mktemp("validate")
    out = {
        "paper": where / "paper.fit.h5",
        "chain": where / "chain.fit.h5",
        "plain": where / "plain.fit.h5",
    }
    assert calibrate(out["paper"], "--fit", "k,T_sb1", "--validate", *VALIDATE) == 0
    assert calibrate(out["plain"], "--fit", "k,T_sb1") == 0
    assert (
        calibrate(
            out["chain"],
            "--model",
            str(RIG_2DOF),
            "--fit",
            "k_2,J_2,T_sb1",
            "--validate",
            *VALIDATE,
        )
        == 0
    )
    return out


@pytest.mark.parametrize("which", ["paper", "chain"])
def test_validate_is_laid_out_as_data_and_fit(fits, which):
    with h5py.File(fits[which]) as f:
        own = sorted(f"{g}/{n}" for g in ("data", "fit") for n in f[g])
        assert sorted(f"{g}/{n}" for g in ("data", "fit") for n in f["validate"][g]) == own
        for name in own:
            mine, theirs = f[f"validate/{name}"], f[name]
            assert mine.dtype == theirs.dtype and mine.ndim == 1
            for key in ("units", "long_name"):
                assert mine.attrs[key] == theirs.attrs[key], (name, key)
        time = f["validate/data/time"][:]
        assert np.array_equal(time, f["validate/fit/time"][:])
        assert time[0] == pytest.approx(39.0) and time[-1] == pytest.approx(41.0)
        rig = np.genfromtxt(RIG, delimiter=",", names=True)
        keep = (rig["time"] >= 39.0 - 1e-9) & (rig["time"] <= 41.0 + 1e-9)
        for name in ("bit_speed", "torque_on_bit", "top_speed"):
            assert np.array_equal(f[f"validate/data/{name}"][:], rig[name][keep])
        assert np.isfinite(f["validate/fit/bit_speed"][:]).all()
        record = read_measurement(RIG)
        assert f.attrs["validate_start"] == cal._start_time(record, 39.0, 41.0) < 39.0
        assert list(f.attrs["validate_window"]) == [39.0, 41.0]


def test_the_validation_cost_recomputes_from_the_stored_arrays(fits):
    """The calibration's cost, written out here from its definition, over /validate alone."""
    with h5py.File(fits["paper"]) as f:
        d = {
            name: f[f"validate/{name}"][:]
            for name in (
                "data/time",
                "data/bit_speed",
                "data/torque_on_bit",
                "fit/bit_speed",
                "fit/torque_on_bit",
            )
        }
        stored, n_stored = f.attrs["validate_cost"], f.attrs["validate_residuals_n"]
        speed_term, cycle_term = f.attrs["validate_cost_speed"], f.attrs["validate_cost_cycle"]
        rest_term, hold_term = f.attrs["validate_cost_rest"], f.attrs["validate_cost_hold"]
    dt = float(f"{(d['data/time'][-1] - d['data/time'][0]) / (len(d['data/time']) - 1):.12g}")
    wm, Tm = low_pass(d["data/bit_speed"], dt), low_pass(d["data/torque_on_bit"], dt)
    wf, Tf = low_pass(d["fit/bit_speed"], dt), low_pass(d["fit/torque_on_bit"], dt)
    speed = np.mean(((wf - wm) / np.std(wm)) ** 2)
    edges = np.linspace(wm.min(), wm.max(), cal.CYCLE_BINS + 1)
    measured = hysteresis(wm[None], Tm[None], edges, dt)[0]
    fitted = hysteresis(wf[None], Tf[None], edges, dt)[0]
    seen = np.isfinite(measured)
    off = np.where(np.isfinite(fitted[seen]), fitted[seen] - measured[seen], np.ptp(Tm))
    cycle = np.mean((off / np.std(Tm)) ** 2)
    # the stuck spells at 50 Hz: the rest depth, and the torque while the record's bit rests
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, 50.0, fs=1.0 / dt, output="sos")
    rm = np.clip(1.0 - sosfiltfilt(sos, d["data/bit_speed"]) / 3.0, 0.0, 1.0)
    rf = np.clip(1.0 - sosfiltfilt(sos, d["fit/bit_speed"]) / 3.0, 0.0, 1.0)
    rest = np.mean(((rf - rm) / np.std(rm)) ** 2)
    held = sosfiltfilt(sos, d["fit/torque_on_bit"]) - sosfiltfilt(sos, d["data/torque_on_bit"])
    hold = np.mean(rm / rm.mean() * (held / np.std(Tm)) ** 2)
    assert speed == pytest.approx(speed_term, rel=1e-12)
    assert cycle == pytest.approx(cycle_term, rel=1e-12)
    assert rest == pytest.approx(rest_term, rel=1e-12)
    assert hold == pytest.approx(hold_term, rel=1e-12)
    assert 0.5 * speed + 0.25 * cycle + 0.125 * rest + 0.125 * hold == pytest.approx(
        stored, rel=1e-12
    )
    every = round(cal.LIKELIHOOD_SPACING / dt)
    assert n_stored == len(range(0, len(wm), every)) + seen.sum()


def test_the_validation_does_not_refit(fits):
    """The same search with and without --validate: the same best fit, bit for bit."""
    with h5py.File(fits["paper"]) as a, h5py.File(fits["plain"]) as b:
        for name in ("best/k", "best/T_sb1", "fit/bit_speed", "fit/torque_on_bit"):
            assert np.array_equal(a[name][()], b[name][()]), name
        assert a.attrs["cost"] == b.attrs["cost"]
        assert "validate" not in b and "validate_cost" not in b.attrs


def test_the_validation_s_figures_of_merit_are_stored(fits):
    from drillmc import merit  # noqa: PLC0415

    with h5py.File(fits["chain"]) as f:
        time = f["validate/data/time"][:]
        dt = float(f"{(time[-1] - time[0]) / (len(time) - 1):.12g}")
        for who, group in (("measured", "data"), ("fitted", "fit")):
            got = merit.figures(
                f[f"validate/{group}/bit_speed"][:], f[f"validate/{group}/torque_on_bit"][:], dt
            )
            for name, value in got.as_dict().items():
                assert f.attrs[f"validate_{who}_{name}"] == pytest.approx(value, nan_ok=True)
        assert f.attrs["validate_measured_stuck_torque_change"] < 0  # the rig's falls


def test_info_verify_and_plot_show_the_validation(fits, tmp_path, capsys):
    assert main(["info", str(fits["chain"])]) == 0
    out = capsys.readouterr().out
    assert "validation: [39, 41] s" in out and "cycle_width: record" in out
    assert main(["verify", str(fits["chain"]), "--quiet"]) == 0
    assert main(["plot", str(fits["paper"]), "-o", str(tmp_path), "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "paper.fit_cycles.png",
        "paper.fit_signals.png",
        "paper.fit_validate_cycles.png",
        "paper.fit_validate_signals.png",
    ]


def test_verify_recomputes_the_validation_cost(fits, tmp_path, capsys):
    copy = tmp_path / "tampered.fit.h5"
    copy.write_bytes(fits["paper"].read_bytes())
    with h5py.File(copy, "r+") as f:  # an attribute: not under the datasets' CRC32
        f.attrs["validate_cost"] = 0.5 * f.attrs["validate_cost"]
    assert main(["verify", str(copy), "--quiet"]) == 2  # under its own (checksums)
    assert "the attribute 'validate_cost' does not match its CRC32" in capsys.readouterr().err
    with h5py.File(copy, "r+") as f:  # as a fit of 0.9.0, without checksums: recomputed
        del f.attrs["checksums"]
    assert main(["verify", str(copy), "--quiet"]) == 2
    assert "validation cost recomputed from /validate" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("window", "words"),
    [
        (("39", "39.2"), "--validate: [39, 39.2] s holds 1 start(s) of a stuck spell"),
        (("38.5", "40.5"), "overlaps the fit window (--window) [37, 39] s"),
        (("36", "38"), "--validate: [36.0, 38.0] s is not inside the record"),
        (("40", "39"), "--validate: [40.0, 39.0] is empty"),
        (("39.5", "nan"), "--validate: T1 = nan is not a number"),
        (("inf", "41"), "--validate: T0 = inf is not a finite time"),
    ],
)
def test_a_bad_validation_window_is_refused_before_any_fitting(
    window, words, tmp_path, capsys, monkeypatch
):
    def no_fit(*args, **kwargs):
        raise AssertionError("fitted before the validation window was checked")

    monkeypatch.setattr(cal, "fit", no_fit)
    out = tmp_path / "f.h5"
    assert (
        main(
            [
                "calibrate",
                str(RIG),
                "-o",
                str(out),
                "--window",
                *FIT_WINDOW,
                "--validate",
                *window,
                "--quiet",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1, err
    assert not out.exists()

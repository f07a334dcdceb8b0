"""Calibration against a measured record (issue 14): recovery of known parameters from
synthetic data under the rig's measured drive, the fit file, the command and its refusals."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import rerun_fit

import drillmc
from drillmc import calibration as cal
from drillmc.cli import CALIBRATION_FIT, main
from drillmc.measurement import Measurement, read_measurement

RIG = Path(__file__).parent / "data" / "rig_175_window.csv"
WINDOW = (37.0, 41.0)
#: A rig-scale string in stick-slip under the rig's drive: the truth the synthetic record has.
TRUTH = {
    "J_b": 0.002,
    "k": 1.0,
    "c": 0.01,
    "c_b": 0.005,
    "gamma_b": 0.3,
    "T_sb1": 3.0,
    "T_cb1": 1.5,
}


def synthetic_record(truth: dict[str, float], *, seed: int = 1) -> Measurement:
    """The rig's drive with a simulated bit: ``truth`` from a break-away at the record's start,
    measured with white noise (0.2 rad/s, 0.05 N m at 1 kHz)."""
    rig = read_measurement(RIG)
    prob = cal.problem(rig, (rig.time[0] + 0.6, rig.time[-1]), tuple(truth))
    prob = replace(
        prob,
        data=Measurement(
            *(getattr(rig, s) for s in ("time", "top_speed", "bit_speed", "torque_on_bit")),
            source=rig.source,
        ),
        in_window=np.ones(len(rig.time), bool),
    )
    prob = replace(prob, config=cal._run_config(None, prob.data, RIG, None, "rad/s"))
    x = np.array([cal._to_search(n, np.array(v)) for n, v in truth.items()])
    w, T = cal.simulate(prob, x[None])
    rng = np.random.default_rng(seed)
    noisy_w = w[0] + 0.2 * rng.standard_normal(w.shape[1])
    noisy_T = T[0] + 0.05 * rng.standard_normal(w.shape[1])
    return Measurement(rig.time, rig.top_speed, noisy_w, noisy_T, source="synthetic")


@pytest.fixture(scope="module")
def recovered():
    record = synthetic_record(TRUTH)
    prob = cal.problem(record, WINDOW)
    # two searches, the rig comparison's budget: one search from seed 3 ends with c_b 24 % low
    # (seeds 0 and 1: -7 % and +7 %), two within 10 %
    return prob, cal.fit(prob, seed=3, restarts=2)


def test_known_parameters_are_recovered_from_noisy_synthetic_data(recovered):
    _, best = recovered
    for name in ("J_b", "k", "T_sb1", "T_cb1"):
        assert best.values[name] == pytest.approx(TRUTH[name], rel=0.05), name
    for name in ("gamma_b", "c_b"):
        assert best.values[name] == pytest.approx(TRUTH[name], rel=0.20), name


def test_the_posterior_is_about_the_fit_and_its_envelope_holds_the_data(recovered):
    prob, best = recovered
    steps: list[int] = []
    post = cal.sample_posterior(prob, best, seed=2, steps=45, thin=1, progress=steps.append)
    assert steps == [1] * 45  # one report a step, emcee's own bar off
    assert post.samples.shape == (post.walkers * 30, len(prob.names))
    assert np.isfinite(post.log_probability).all()
    J_b = post.samples[:, prob.names.index("J_b")]
    assert np.median(J_b) == pytest.approx(best.values["J_b"], rel=0.05)
    low, high = cal.predictive(prob, post, seed=2)
    inside = (prob.speed >= low) & (prob.speed <= high)
    assert inside.mean() > 0.95  # the record the truth made lies in the 99 % envelope


def test_the_cli_default_fit_is_the_modules():
    assert CALIBRATION_FIT == cal.DEFAULT_FIT


def _statistics(fit: h5py.File, group: str):
    from drillmc.measurement import low_pass, statistics  # noqa: PLC0415

    time = fit[f"{group}/time"][:]
    dt = float(np.median(np.diff(time)))
    return statistics(low_pass(fit[f"{group}/bit_speed"][:], dt), dt, filtered=True)


@pytest.fixture(scope="module")
def rig_fit(tmp_path_factory):
    """The rig's calibration as the docs document it, on the fixture's window."""
    out = tmp_path_factory.mktemp("fit") / "rig.fit.h5"
    assert (
        main(["calibrate", str(RIG), "-o", str(out), "--window", *map(str, WINDOW), "--quiet"])
        == 0
    )
    return out


def test_the_rig_s_fit_meets_the_quality_goals(rig_fit):
    with h5py.File(rig_fit) as fit:
        measured, fitted = _statistics(fit, "data"), _statistics(fit, "fit")
        assert abs(fitted.stuck_fraction - measured.stuck_fraction) <= 0.05
        assert fitted.stick_slip_period == pytest.approx(measured.stick_slip_period, rel=0.10)
        assert fitted.peak_speed == pytest.approx(measured.peak_speed, rel=0.15)
        assert fit.attrs["cost"] < fit.attrs["cost_coulomb"]  # beats Coulomb-only friction
        assert fit.attrs["fitted_stuck_fraction"] == pytest.approx(fitted.stuck_fraction)
        # the paper model's search is 0.6.0's: Sobol' points, 15 a parameter rounded up to 2**m
        assert fit.attrs["start_design"] == "sobol" and fit.attrs["population"] == 128


def test_the_fit_file_holds_the_issue_s_layout(rig_fit):
    with h5py.File(rig_fit) as fit:
        n = len(fit["data/time"])
        assert fit["data/time"][0] == pytest.approx(WINDOW[0]) and fit["data/time"][
            -1
        ] == pytest.approx(WINDOW[1])
        for name, units in (
            ("data/time", "s"),
            ("data/bit_speed", "rad/s"),
            ("data/torque_on_bit", "N m"),
            ("data/top_speed", "rad/s"),
            ("fit/time", "s"),
            ("fit/bit_speed", "rad/s"),
            ("fit/torque_on_bit", "N m"),
        ):
            assert fit[name].shape == (n,) and fit[name].attrs["units"] == units, name
        assert np.array_equal(fit["data/time"][:], fit["fit/time"][:])
        for name in cal.DEFAULT_FIT:
            assert fit[f"best/{name}"].shape == ()
        rig = np.genfromtxt(RIG, delimiter=",", names=True)
        keep = (rig["time"] >= WINDOW[0] - 1e-9) & (rig["time"] <= WINDOW[1] + 1e-9)
        assert np.array_equal(fit["data/bit_speed"][:], rig["bit_speed"][keep])
        config_text = fit.attrs["config"]
    config = drillmc.config_from_dict(tomllib.loads(config_text))
    with h5py.File(rig_fit) as fit:
        for name in cal.DEFAULT_FIT:  # plain numbers
            assert config.parameters[name].to_toml_value() == pytest.approx(
                float(fit["best"][name][()])
            )


def test_drillmc_run_accepts_the_fitted_configuration(rig_fit, tmp_path):
    fitted, rerun, _ = rerun_fit(rig_fit, tmp_path)
    assert np.array_equal(rerun["bit_speed"], fitted["bit_speed"])  # bit for bit


def test_info_verify_and_plot_read_the_fit(rig_fit, tmp_path, capsys):
    assert main(["info", str(rig_fit)]) == 0
    assert "is the one it was fitted to" in capsys.readouterr().out
    assert main(["verify", str(rig_fit), "--quiet"]) == 0
    assert main(["plot", str(rig_fit), "-o", str(tmp_path), "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "rig.fit_cycles.png",
        "rig.fit_signals.png",
    ]


def test_a_changed_record_makes_the_fit_stale(rig_fit, tmp_path, capsys):
    record = tmp_path / "record.csv"
    record.write_bytes(RIG.read_bytes())
    fit = tmp_path / "f.h5"
    fit.write_bytes(rig_fit.read_bytes())
    with h5py.File(rig_fit) as f:
        digest = f.attrs["source_digest"]
    import drillmc.files  # noqa: PLC0415

    assert drillmc.files.sha256(record) == digest
    text = record.read_text().splitlines()
    text[100] = text[100].replace(",", ",1", 1)
    record.write_text("\n".join(text) + "\n")
    from drillmc import checksums  # noqa: PLC0415

    with h5py.File(fit, "r+") as f:  # the copy names the changed record (its CRC32s redone)
        f.attrs["source_path"] = str(record)
        checksums.seal(f, checksums.items(f))
    assert main(["verify", str(fit), "--quiet"]) == 2
    assert "fitted to another" in capsys.readouterr().err


@pytest.fixture(scope="module")
def synthetic_csv(tmp_path_factory) -> Path:
    record = synthetic_record(TRUTH)
    path = tmp_path_factory.mktemp("synthetic") / "synthetic.csv"
    columns = np.c_[record.time, record.top_speed, record.bit_speed, record.torque_on_bit]
    np.savetxt(
        path,
        columns,
        delimiter=",",
        header="time,top_speed,bit_speed,torque_on_bit",
        comments="",
        fmt="%.10g",
    )
    return path


def test_the_cli_posterior_and_its_figures(synthetic_csv, tmp_path):
    out = tmp_path / "s.fit.h5"
    assert (
        main(
            [
                "calibrate",
                str(synthetic_csv),
                "-o",
                str(out),
                "--window",
                "37",
                "41",
                "--fit",
                "J_b,k,T_sb1,T_cb1",
                "--posterior",
                "--steps",
                "30",
                "--seed",
                "4",
                "--quiet",
            ]
        )
        == 0
    )
    with h5py.File(out) as fit:
        draws = len(fit["posterior/draw"])
        assert draws == fit.attrs["walkers"] * (30 - 10) // 10
        for name in ("J_b", "k", "T_sb1", "T_cb1", "log_probability"):
            assert fit[f"posterior/{name}"].shape == (draws,)
        n = len(fit["fit/time"])
        low, high = fit["predictive/bit_speed_low"][:], fit["predictive/bit_speed_high"][:]
        assert low.shape == high.shape == (n,) and (low <= high).all()
        assert fit.attrs["fitted"] == "J_b,k,T_sb1,T_cb1"
    assert main(["plot", str(out), "-o", str(tmp_path / "figs"), "--quiet"]) == 0
    assert len(list((tmp_path / "figs").iterdir())) == 4


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--window", "30", "41"], "not inside the record"),
        (["--window", "39", "38"], "is empty"),
        (["--window", "nan", "39"], "--window: T0 = nan is not a number"),
        (["--window", "37", "inf"], "--window: T1 = inf is not a finite time"),
        (["--fit", "J_b,Omega"], "'Omega' cannot be fitted"),
        (["--fit", "J_b,J_b"], "once"),
        (["--bounds", "k=1"], "NAME=LO:HI"),
        (["--fit", "k", "--bounds", "c=0.1:1"], "not among the fitted"),
        (["--fit", "k", "--bounds", "k=-1:2"], "0 < lo"),
        (["--columns", "time"], "SIGNAL=NAME"),
        (["--columns", "time=t"], "no variable 't'"),
        (["--steps", "5", "--posterior"], "--steps"),
        (["--threads", "0"], "--threads"),
    ],
)
def test_bad_calibrations_are_refused_in_one_line(args, words, tmp_path, capsys):
    argv = ["calibrate", str(RIG), "-o", str(tmp_path / "f.h5"), "--window", "37", "41", "--quiet"]
    assert main(argv + args) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1
    assert not (tmp_path / "f.h5").exists()


@pytest.mark.parametrize("kind", ["missing", "fifo", "hdf5", "empty"])
def test_a_record_that_is_not_one_is_refused(kind, tmp_path, capsys):
    data = tmp_path / "data.csv"
    if kind == "fifo":
        import os  # noqa: PLC0415

        os.mkfifo(data)
    elif kind == "hdf5":
        with h5py.File(data, "w") as f:
            f["x"] = np.arange(3.0)
    elif kind == "empty":
        data.write_text("")
    argv = ["calibrate", str(data), "-o", str(tmp_path / "f.h5"), "--window", "0", "1", "--quiet"]
    assert main(argv) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_an_existing_fit_needs_force(rig_fit, tmp_path, capsys):
    target = tmp_path / "f.h5"
    target.write_bytes(b"mine")
    assert main(["calibrate", str(RIG), "-o", str(target), "--window", "37", "41", "--quiet"]) == 2
    assert "--force" in capsys.readouterr().err and target.read_bytes() == b"mine"


@pytest.mark.skipif(shutil.which("strace") is None, reason="needs strace")
def test_a_calibration_killed_at_any_write_leaves_no_fit_or_a_whole_one(synthetic_csv, tmp_path):
    out = tmp_path / "k.fit.h5"
    argv = [
        sys.executable,
        "-m",
        "drillmc",
        "calibrate",
        str(synthetic_csv),
        "-o",
        str(out),
        "--window",
        "37",
        "38",
        "--fit",
        "k",
        "--quiet",
        "--force",
    ]
    trace = tmp_path / "trace"
    subprocess.run(
        ["strace", "-f", "-qq", "-e", "trace=write,pwrite64", "-o", str(trace), *argv], check=True
    )
    writes = sum(
        1 for line in trace.read_text().splitlines() if " write(" in line or "pwrite64(" in line
    )
    assert writes >= 1
    with h5py.File(out) as fit:
        cost = fit.attrs["cost"]
    out.unlink()
    for k in range(1, writes + 1):
        subprocess.run(
            [
                "strace",
                "-f",
                "-qq",
                "-o",
                "/dev/null",
                "-e",
                f"inject=write,pwrite64:signal=KILL:when={k}",
                *argv,
            ]
        )
        if out.exists():  # never half a fit under its name
            assert main(["verify", str(out), "--quiet"]) == 0, k
            out.unlink()
    subprocess.run(argv, check=True)  # and the next calibration completes
    with h5py.File(out) as fit:
        assert fit.attrs["cost"] == cost


def test_two_racing_calibrations_without_force_leave_one_fit(synthetic_csv, tmp_path):
    out = tmp_path / "race.fit.h5"
    argv = [
        sys.executable,
        "-m",
        "drillmc",
        "calibrate",
        str(synthetic_csv),
        "-o",
        str(out),
        "--window",
        "37",
        "38",
        "--fit",
        "k",
        "--quiet",
    ]
    procs = [subprocess.Popen(argv, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = sorted((p.wait(), p.stderr.read()) for p in procs)
    assert [rc for rc, _ in results] == [0, 2]  # the existence is checked again under the lock
    assert "exists; give --force" in results[1][1]
    assert main(["verify", str(out), "--quiet"]) == 0


# --------------------------------------------------------------------------------------------
# Issue 27: records the cost cannot use are refused in one line, before any fitting


def _record_csv(
    path: Path,
    *,
    every: int = 1,
    rows: slice = slice(None),
    since: float = -1.0,
    names: dict[str, str] | None = None,
    **channels: float,
) -> Path:
    """The rig's excerpt (every ``every``-th of its ``rows``) with ``channels`` constants from
    time ``since`` on, its columns renamed by ``names``."""
    rig = np.genfromtxt(RIG, delimiter=",", names=True)[rows][::every]
    later = rig["time"] >= since
    columns = [
        np.where(later, channels[n], rig[n]) if n in channels else rig[n] for n in rig.dtype.names
    ]
    header = ",".join((names or {}).get(n, n) for n in rig.dtype.names)
    np.savetxt(
        path, np.column_stack(columns), delimiter=",", header=header, comments="", fmt="%.10g"
    )
    return path


def _refused(argv: list[str], monkeypatch, capsys) -> str:
    """``drillmc calibrate ARGV --quiet``'s one line, asserting it exits 2 before any fit."""

    def unreached(*args, **kwargs):
        raise AssertionError("fitted a record the cost cannot use")

    monkeypatch.setattr(cal, "fit", unreached)
    assert main(["calibrate", *argv, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("drillmc: error: "), err
    return err


@pytest.mark.parametrize("every", [100, 50])  # 10 Hz, 20 Hz: the cut-off at or above Nyquist
def test_a_record_sampled_too_slowly_for_the_filter_is_refused(
    every, tmp_path, monkeypatch, capsys
):
    data = _record_csv(tmp_path / "slow.csv", every=every)
    rate = 1000 / every
    err = _refused(
        [str(data), "-o", str(tmp_path / "f.h5"), "--window", "37", "41"], monkeypatch, capsys
    )
    assert f"DATA: slow.csv is sampled at {rate:g} Hz" in err
    assert "low-passes the bit speed and the torque at 10 Hz" in err
    assert "needs a sampling rate above 20 Hz" in err
    assert not (tmp_path / "f.h5").exists()


def test_a_record_too_short_for_the_filter_is_refused(tmp_path, monkeypatch, capsys):
    data = _record_csv(tmp_path / "short.csv", rows=slice(500, 512))
    err = _refused(
        [str(data), "-o", str(tmp_path / "f.h5"), "--window", "37", "37.011"], monkeypatch, capsys
    )
    assert "DATA: short.csv has 12 samples; the cost's 10 Hz filter needs at least 16" in err


@pytest.mark.parametrize(
    ("channels", "extra", "words"),
    [
        (
            {"torque_on_bit": 0.0},
            [],
            "--window: the record's torque_on_bit is 0 N m throughout "
            "[37, 41] s: a constant channel carries no information",
        ),  # the cost was NaN
        ({"torque_on_bit": 2.5}, [], "torque_on_bit is 2.5 N m throughout [37, 41] s"),
        (
            {"bit_speed": 3.0},
            [],
            "--window: the record's bit_speed is 3 rad/s throughout "
            "[37, 41] s: a constant channel",
        ),
        (
            {"top_speed": 0.0},
            [],
            "--window: the record's top_speed is 0 throughout the run [36.946, 41] s",
        ),
        (
            {"torque_on_bit": 2.5, "since": 39.2},
            ["--validate", "39.5", "41.5"],
            "--validate: the record's torque_on_bit is 2.5 N m throughout [39.5, 41.5] s",
        ),
        (
            {"torque_on_bit": 2.5, "names": {"torque_on_bit": "T"}},
            ["--columns", "torque_on_bit=T"],
            "the record's torque_on_bit ('T') is 2.5 N m",
        ),
    ],
)
def test_a_channel_that_carries_no_information_is_refused(
    channels, extra, words, tmp_path, monkeypatch, capsys
):
    data = _record_csv(tmp_path / "flat.csv", **channels)
    window = ["37", "39"] if extra and extra[0] == "--validate" else ["37", "41"]
    err = _refused(
        [str(data), "-o", str(tmp_path / "f.h5"), "--window", *window, *extra], monkeypatch, capsys
    )
    assert words in err, err
    assert not (tmp_path / "f.h5").exists()


def test_a_constant_top_speed_still_drives_a_calibration(tmp_path):
    data = _record_csv(tmp_path / "steady.csv", top_speed=5.0)  # the paper's kind of drive
    prob = cal.problem(read_measurement(data), WINDOW)
    assert np.all(prob.data.top_speed == 5.0) and len(prob.speed) == 4001


# --------------------------------------------------------------------------------------------
# Issue 27 point 31: the progress bar's count never passes its total, and ends at it


class _Bar:
    """A stand-in for tqdm: the count and the total at every update, refresh and the close."""

    bars: list[_Bar] = []

    def __init__(self, *, total: int, disable: bool = False, **kwargs) -> None:
        self.total, self.n, self.disable, self.seen = total, 0, disable, [("open", 0, total)]
        _Bar.bars.append(self)

    def __enter__(self) -> _Bar:
        return self

    def __exit__(self, *exc) -> None:
        self.seen.append(("close", self.n, self.total))

    def update(self, k: int = 1) -> None:
        self.n += k
        self.seen.append(("update", self.n, self.total))

    def refresh(self) -> None:
        self.seen.append(("refresh", self.n, self.total))


def test_the_progress_count_never_passes_its_total_and_ends_at_it(tmp_path, monkeypatch):
    monkeypatch.setattr(cal.search, "GENERATIONS", 2)
    monkeypatch.setattr(cal.search, "POLISH_ITERATIONS", 2)
    monkeypatch.setattr("tqdm.tqdm", _Bar)
    _Bar.bars.clear()
    out = tmp_path / "f.fit.h5"
    assert main(["calibrate", str(RIG), "-o", str(out), "--window", "37", "39"]) == 0
    (bar,) = _Bar.bars
    assert not bar.disable and [kind for kind, *_ in bar.seen].count("update") > 6
    assert all(n <= total for _, n, total in bar.seen), bar.seen  # 0.9.0: 640 of 465 and on
    assert bar.seen[-1] == ("close", bar.n, bar.n) and bar.n > 0
    prob = cal.problem(read_measurement(RIG), (37.0, 39.0))
    assert bar.seen[0][2] == cal.budget(prob) + cal.coulomb_budget(prob)
    assert bar.seen[1][1] == 128 == cal.generation_size(prob)  # Sobol' rounds 7 * 15 up


def test_a_fit_evaluates_at_most_its_budget_the_polish_included(monkeypatch):
    prob = cal.problem(read_measurement(RIG), (37.0, 39.0), ("k", "T_cb1"))
    size = cal.generation_size(prob)
    free: list[int] = []
    cal.fit(prob, generations=1, progress=free.append)
    assert size == 32 and free[:2] == [size, size]  # Sobol': 2 * 15 rounded up
    assert len(free) - 2 > 2  # this polish takes more than two ensembles of its own accord
    monkeypatch.setattr(cal.search, "POLISH_EVALUATIONS", 2)
    counts: list[int] = []
    best = cal.fit(prob, generations=1, progress=counts.append)
    assert counts == [size, size, 5, 5]  # the polish's ensembles of 2 d + 1, two at most
    assert sum(counts) == best.evaluations == cal.budget(prob, generations=1)
    assert np.isfinite(best.cost)


def test_the_search_strategy_is_scipys_and_best1bin_by_default(monkeypatch):
    """``strategy`` reaches differential evolution: the default is :data:`STRATEGY`'s stream,
    another strategy from the same seed searches differently (benchmarks.rig_search)."""
    monkeypatch.setattr(cal.search, "POLISH_EVALUATIONS", 2)
    prob = cal.problem(read_measurement(RIG), (37.0, 39.0), ("k", "T_cb1"))
    default = cal.fit(prob, generations=2, seed=3)
    assert cal.STRATEGY == "best1bin"
    assert cal.fit(prob, generations=2, seed=3, strategy="best1bin").searches == default.searches
    other = cal.fit(prob, generations=2, seed=3, strategy="rand1bin")
    assert other.searches != default.searches


def test_restarts_keep_the_best_search_and_the_first_is_the_single_search(monkeypatch, tmp_path):
    """``restarts`` independent searches: the first is the one-search fit's own (its stream, its
    cost), the best of them is polished, and every candidate is within the budget."""
    monkeypatch.setattr(cal.search, "POLISH_EVALUATIONS", 2)
    prob = cal.problem(read_measurement(RIG), (37.0, 39.0), ("k", "T_cb1"))
    one = cal.fit(prob, generations=2, seed=3)
    counts: list[int] = []
    three = cal.fit(prob, generations=2, seed=3, restarts=3, progress=counts.append)
    assert len(one.searches) == 1 and len(three.searches) == 3
    assert three.searches[0] == one.searches[0]  # the first search is the seed's own
    assert len(set(three.searches)) == 3  # the others are streams of their own
    assert three.cost <= min(three.searches) + 1e-12
    assert sum(counts) == three.evaluations <= cal.budget(prob, generations=2, restarts=3)
    assert cal.budget(prob, generations=2, restarts=3) - cal.budget(
        prob, generations=2
    ) == 2 * 3 * cal.generation_size(prob)
    with pytest.raises(drillmc.ConfigError, match="^restarts: "):
        cal.fit(prob, generations=1, restarts=0)
    code = main(
        [
            "calibrate",
            str(RIG),
            "-o",
            str(tmp_path / "f.h5"),
            "--window",
            "37",
            "39",
            "--restarts",
            "17",
        ]
    )
    assert code == 2 and not (tmp_path / "f.h5").exists()

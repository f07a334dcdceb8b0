"""Studies as one ensemble: sweeps (stability maps) and Sobol sensitivity (issue 12)."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from waiting import DEADLINE, wait_for_blocks

import drillmc
from drillmc import design, sensitivity, sweep
from drillmc.cli import main
from drillmc.config import with_study
from drillmc.errors import ConfigError, StoreError
from drillmc.post import wilson_interval
from drillmc.sampling import saltelli_stack, saltelli_uniforms

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"
SHORT = ["--set", "simulation.t_end=40.0", "--quiet"]
DRILLMC = [sys.executable, "-m", "drillmc"]


# ---------------------------------------------------------------------------- the grid's specs


@pytest.mark.parametrize(
    ("spec", "values"),
    [
        ("parameters.Omega=5:25:5", (5.0, 10.0, 15.0, 20.0, 25.0)),
        ("parameters.c_b=log:0.001:0.1:3", (0.001, 0.01, 0.1)),
        ("simulation.refine=1,2,4", (1, 2, 4)),
        ("parameters.T_sb1.mean=5.5, 6.5", (5.5, 6.5)),
    ],
)
def test_grid_specs(spec, values):
    key, parsed = design.parse_grid(spec)
    assert key == spec.split("=")[0]
    assert np.allclose(parsed, values, rtol=1e-12) and len(parsed) == len(values)


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("parameters.Omega", "KEY=SPEC"),
        ("parameters.Omega=5:25", "START:STOP:N"),
        ("parameters.Omega=5:25:0", "N = '0'"),
        ("parameters.Omega=5:x:3", "'x' is not a number"),
        ("parameters.c_b=log:0:1:3", "START and STOP > 0"),
        ("parameters.Omega=5,5", "repeat"),
        ("simulation.seed=1,2", "common random numbers"),
        ("simulation.n_samples=1,2", "samples per cell"),
        ("output.dtype=1,2", "not the model's"),
        ("parameters.Omega=nan,1", "finite"),
    ],
)
def test_bad_grid_specs_say_what_is_wrong(spec, words, tmp_path, capsys):
    with pytest.raises(ConfigError, match="^grid: ") as err:
        design.parse_grid(spec)
    assert words in str(err.value)
    args = ["sweep", str(PAPER), "-o", str(tmp_path / "m.h5"), "--grid", spec, *SHORT]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--grid" in err
    assert not list(tmp_path.iterdir())


def test_a_key_twice_and_a_bad_cell_are_refused(tmp_path, capsys):
    out = str(tmp_path / "m.h5")
    assert (
        main(
            [
                "sweep",
                str(PAPER),
                "-o",
                out,
                "--grid",
                "parameters.Omega=1,2",
                "--grid",
                "parameters.Omega=3,4",
                *SHORT,
            ]
        )
        == 2
    )
    assert "given twice" in capsys.readouterr().err
    assert main(["sweep", str(PAPER), "-o", out, "--grid", "parameters.J_b=0.03,-1", *SHORT]) == 2
    err = capsys.readouterr().err
    assert "parameters.J_b" in err and "grid cell parameters.J_b=-1" in err
    assert main(["sweep", str(PAPER), "-o", out, "--grid", "parameters.Omegaa=1,2", *SHORT]) == 2
    assert "unknown parameter" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_the_grid_is_c_ordered():
    grid = design.grid(
        [design.parse_grid("parameters.Omega=1,2,3"), design.parse_grid("parameters.c_b=0.1,0.2")]
    )
    assert grid.shape == (3, 2) and grid.dims == ("Omega", "c_b")
    assert [grid.cell(c) for c in range(6)] == [
        (1, 0.1),
        (1, 0.2),
        (2, 0.1),
        (2, 0.2),
        (3, 0.1),
        (3, 0.2),
    ]


# --------------------------------------------------------------------------------- the sweep


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("map") / "map.h5"
    args = [
        "sweep",
        str(PAPER),
        "-o",
        str(out),
        "--grid",
        "parameters.Omega=8:24:5",
        "--grid",
        "parameters.T_sb1.mean=5.4,6.0,6.6",
        "--samples",
        "24",
        *SHORT,
    ]
    assert main(args) == 0
    return out


def test_a_cell_equals_the_plain_run_sample_for_sample(swept, tmp_path):
    # cell (3, 2): Omega = 20, T_sb1.mean = 6.6
    plain = tmp_path / "cell.h5"
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(plain),
                "--samples",
                "24",
                "--set",
                "parameters.Omega=20.0",
                "--set",
                "parameters.T_sb1.mean=6.6",
                "--set",
                "output.trajectories=false",
                *SHORT,
            ]
        )
        == 0
    )
    c = 3 * 3 + 2
    with drillmc.open_result(swept) as m, drillmc.open_result(plain) as p:
        rows = slice(c * 24, (c + 1) * 24)
        for name in drillmc.SUMMARY_NAMES:
            assert np.array_equal(m.summary[name][rows], p.summary[name], equal_nan=True), name
        for name in drillmc.PARAMETER_NAMES:
            assert np.array_equal(m.parameters[name][rows], p.parameters[name]), name
        assert not m.has_trajectories


def test_the_map_s_layout_and_statistics(swept):
    with h5py.File(sweep.analysis_path(swept), "r") as f:
        assert f.attrs["source"] == swept.name and f.attrs["drillmc_kind"] == "sweep"
        assert f["Omega"][:].tolist() == [8.0, 12.0, 16.0, 20.0, 24.0]
        assert np.allclose(f["T_sb1_mean"][:], [5.4, 6.0, 6.6])
        for name in (
            "stick_slip_before_fraction",
            "stick_slip_after_fraction_low",
            "stuck_fraction_mean",
            "n_valid",
        ):
            assert f[name].shape == (5, 3), name
            assert [
                d.label or f[name].dims[i][0].name.lstrip("/") for i, d in enumerate(f[name].dims)
            ] == ["Omega", "T_sb1_mean"]
        assert f["peak_speed_quantiles"].shape == (5, 3, 3)
        data = {k: f[k][()] for k in f}
    with drillmc.open_result(swept) as m:
        before = m.summary["stick_slip_before"].reshape(5, 3, 24)
        stuck = m.summary["stuck_fraction"].reshape(5, 3, 24)
        peak = m.summary["peak_speed"].reshape(5, 3, 24)
    assert np.array_equal(data["stick_slip_before_fraction"], before.mean(axis=-1))
    low, high = wilson_interval(before[1, 2].sum(), 24)
    assert data["stick_slip_before_fraction_low"][1, 2] == low
    assert data["stick_slip_before_fraction_high"][1, 2] == high
    assert np.allclose(data["stuck_fraction_mean"], stuck.mean(axis=-1))
    assert np.allclose(data["peak_speed_quantiles"][..., 1], np.median(peak, axis=-1))
    frac = data["stick_slip_before_fraction"]
    assert np.all(
        (data["stick_slip_before_fraction_low"] <= frac)
        & (frac <= data["stick_slip_before_fraction_high"])
    )
    # the physics: slow top speeds stick-slip before t1, fast ones settle into sliding
    assert frac[0].min() == 1.0 and frac[-1].max() < frac[0].min()


def test_the_map_opens_in_xarray(swept):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    with xr.open_dataset(sweep.analysis_path(swept), engine="h5netcdf") as ds:
        p = ds["stick_slip_before_fraction"].sel(Omega=8.0, T_sb1_mean=6.0)
        assert float(p) == 1.0
        assert ds["peak_speed_quantiles"].dims == ("Omega", "T_sb1_mean", "quantile")


def test_a_sweep_of_the_integration_step_runs_each_cell_under_its_own(tmp_path):
    base = drillmc.load_config(PAPER, samples=20, overrides=["simulation.t_end=20.0"])
    grid = design.grid([design.parse_grid("simulation.dt=0.005,0.0025")])
    result = drillmc.run(with_study(base, grid))
    fine = drillmc.run(base.replace(dt=0.0025, trajectories=False))
    coarse = drillmc.run(base.replace(dt=0.005, trajectories=False))
    for name in drillmc.SUMMARY_NAMES:
        assert np.array_equal(result.summary[name][20:], fine.summary[name], equal_nan=True)
        assert np.array_equal(result.summary[name][:20], coarse.summary[name], equal_nan=True)
    assert not np.array_equal(result.summary["int_w2"][:20], result.summary["int_w2"][20:])


def test_a_sweep_with_trajectories_of_a_numerics_key_is_refused():
    base = drillmc.load_config(PAPER, samples=4)
    raw = with_study(base, design.grid([design.parse_grid("simulation.dt=0.005,0.0025")]))
    text = raw.to_toml().replace("trajectories = false", "trajectories = true")
    import tomllib

    with pytest.raises(ConfigError, match="summary-only"):
        drillmc.config_from_dict(tomllib.loads(text))


def test_a_stored_study_that_does_not_fit_its_rows_is_refused():
    base = drillmc.load_config(PAPER, samples=4)
    config = with_study(base, design.grid([design.parse_grid("parameters.Omega=1,2,3")]))
    assert config.n_samples == 12 and config.samples_per_cell == 4
    raw = config.to_dict()
    raw["simulation"]["n_samples"] = 13
    with pytest.raises(ConfigError, match="simulation.n_samples"):
        drillmc.config_from_dict(raw)
    raw["simulation"]["n_samples"] = 12
    raw["study"]["colour"] = "red"
    with pytest.raises(ConfigError, match="study.colour"):
        drillmc.config_from_dict(raw)


def test_an_interrupted_sweep_resumes_to_the_same_map(swept, tmp_path):
    out = tmp_path / "map.h5"
    args = [
        *DRILLMC,
        "sweep",
        str(PAPER),
        "-o",
        str(out),
        "--grid",
        "parameters.Omega=8:24:5",
        "--grid",
        "parameters.T_sb1.mean=5.4,6.0,6.6",
        "--samples",
        "24",
        *SHORT,
        "--set",
        "output.chunk_samples=8",
    ]
    proc = subprocess.Popen(args, stderr=subprocess.PIPE, text=True)
    wait_for_blocks(out, 2, proc)  # of 45: mid-sweep
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=DEADLINE)
    assert proc.returncode == 130 and "--resume" in err and "drillmc sweep" in err, err
    assert not out.exists() and not sweep.analysis_path(out).exists()
    subprocess.run([*args, "--resume"], check=True)
    with drillmc.open_result(out) as a, drillmc.open_result(swept) as b:
        for name in drillmc.SUMMARY_NAMES:
            assert np.array_equal(a.summary[name], b.summary[name], equal_nan=True), name
    with h5py.File(sweep.analysis_path(out)) as x, h5py.File(sweep.analysis_path(swept)) as y:
        assert x.attrs["content_crc32"] == y.attrs["content_crc32"]


def test_the_map_is_refused_once_its_source_changes(swept, tmp_path):
    import shutil

    out = tmp_path / "map.h5"
    shutil.copy(swept, out)
    shutil.copy(sweep.analysis_path(swept), sweep.analysis_path(out))
    sidecar, config = sweep.load(out)
    assert config.study.keys == ("parameters.Omega", "parameters.T_sb1.mean")
    with h5py.File(out, "r+") as f:
        f["summary/peak_speed"][0] = 1.0  # the result no longer matches its CRC32 or the map
        f["progress/block_crc32"][0] ^= 1
    with pytest.raises(StoreError, match="another"):
        sweep.load(out)


def test_the_stability_boundary_of_the_paper_s_means():
    p = {"gamma_b": 0.9, "c": 1e-4, "c_b": 0.03, "T_sb1": 6.0, "T_cb1": 3.0, "Omega": 0.0}
    omega = sweep.critical_speed(p, 1)
    assert omega == pytest.approx(np.log(0.9 * 3.0 / 0.0301) / 0.9) and 4.9 < omega < 5.1
    assert sweep.stability_margin({**p, "Omega": omega - 0.1}, 1) > 0
    assert sweep.stability_margin({**p, "Omega": omega + 0.1}, 1) < 0
    assert sweep.stability_parameter("parameters.T_sb1.mean") == "T_sb1"
    assert sweep.stability_parameter("parameters.T_sb1.std") is None
    assert sweep.stability_parameter("simulation.dt") is None


def test_the_map_s_figures(swept, tmp_path):
    assert main(["plot", str(swept), "-o", str(tmp_path), "--quiet"]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "map_stick_slip_map.png" in names, names
    one = tmp_path / "one.h5"
    assert (
        main(
            [
                "sweep",
                str(PAPER),
                "-o",
                str(one),
                "--grid",
                "parameters.Omega=4,8,16",
                "--samples",
                "4",
                *SHORT,
            ]
        )
        == 0
    )
    assert main(["plot", str(one), "-o", str(tmp_path), "--quiet"]) == 0
    assert (tmp_path / "one_stick_slip_map.png").stat().st_size > 10_000


# --------------------------------------------------------------------------- the Sobol indices


def _ishigami(X: np.ndarray) -> np.ndarray:
    return np.sin(X[:, 0]) + 7 * np.sin(X[:, 1]) ** 2 + 0.1 * X[:, 2] ** 4 * np.sin(X[:, 0])


ISHIGAMI_S1 = (0.3139, 0.4424, 0.0)
ISHIGAMI_ST = (0.5576, 0.4424, 0.2437)


def test_ishigami_through_the_same_rows_and_estimator():
    n, d = 2048, 3
    X = -np.pi + 2 * np.pi * saltelli_stack(*saltelli_uniforms(n, d, 7))
    found = sensitivity.indices(_ishigami(X), n, d, seed=7)
    assert np.allclose(found.S1[0], ISHIGAMI_S1, atol=0.03)
    assert np.allclose(found.ST[0], ISHIGAMI_ST, atol=0.03)
    for name, truth in (("S1", ISHIGAMI_S1), ("ST", ISHIGAMI_ST)):
        low, high = getattr(found, f"{name}_low")[0], getattr(found, f"{name}_high")[0]
        assert np.all(low <= high) and np.all(high - low < 0.15)
        assert np.all((low - 0.01 <= truth) & (truth <= high + 0.01)), name
    again = sensitivity.indices(_ishigami(X), n, d, seed=7)
    assert np.array_equal(found.ST_low, again.ST_low)  # the bootstrap is seeded


def test_saltelli_rows_pair_a_b_and_ab():
    A, B = saltelli_uniforms(8, 3, 1)
    rows = saltelli_stack(A, B)
    assert rows.shape == (8 * 5, 3)
    AB_1 = rows[3 * 8 : 4 * 8]
    assert np.array_equal(AB_1[:, 1], B[:, 1]) and np.array_equal(AB_1[:, [0, 2]], A[:, [0, 2]])


@pytest.fixture(scope="module")
def indexed(tmp_path_factory) -> Path:
    # t_end = 35 s: the step ((t1 + t2)/2 >= 40 s) and t2 (>= 56 s) lie beyond the run's end,
    # so the lower layer's T_sb2, T_cb2 and t2 enter no summary
    out = tmp_path_factory.mktemp("sobol") / "s.h5"
    assert (
        main(
            [
                "sensitivity",
                str(PAPER),
                "-o",
                str(out),
                "--samples",
                "64",
                "--set",
                "simulation.t_end=35.0",
                "--quiet",
            ]
        )
        == 0
    )
    return out


def test_the_study_s_layout(indexed):
    with h5py.File(sensitivity.analysis_path(indexed), "r") as f:
        parameters = [p.decode() if isinstance(p, bytes) else p for p in f["parameter"][:]]
        summaries = [s.decode() if isinstance(s, bytes) else s for s in f["summary"][:]]
        assert parameters == ["T_cb1", "T_cb2", "T_sb1", "T_sb2", "t1", "t2"]
        assert summaries == list(sensitivity.SUMMARIES)
        for name in ("S1", "S1_low", "S1_high", "ST", "ST_low", "ST_high"):
            assert f[name].shape == (len(summaries), 6)
    with drillmc.open_result(indexed) as r:
        assert r.n_samples == 64 * 8 and not r.has_trajectories


def test_a_parameter_that_enters_no_summary_has_index_zero(indexed):
    data = sensitivity.load(indexed).data
    names = [str(p) for p in data["parameter"]]
    for name in ("T_sb2", "T_cb2", "t2"):
        j = names.index(name)
        assert np.all(data["ST"][:, j] == 0.0), name  # AB_j's rows equal A's bit for bit
        for index in ("S1", "ST"):
            low, high = data[f"{index}_low"][:, j], data[f"{index}_high"][:, j]
            inside = (low <= data[index][:, j]) & (data[index][:, j] <= high)
            assert np.all(inside | np.isnan(low)), (name, index)
            assert np.all((low <= 0) & (0 <= high) | np.isnan(low)), (name, index)
    peak = [str(s) for s in data["summary"]].index("peak_speed")
    assert data["ST"][peak, names.index("T_sb1")] > 0.2  # the upper layer's static friction


def test_sensitivity_needs_a_power_of_two(tmp_path, capsys):
    args = ["sensitivity", str(PAPER), "-o", str(tmp_path / "s.h5"), "--samples", "100", "--quiet"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "power of 2" in err and "64 or 128" in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())


def test_the_table_says_an_index_outside_0_1_is_sampling_error(indexed):
    """Issue 27 point 35: ``drillmc sensitivity`` printed a total index of 1.063 with no word
    that it is the estimator's sampling error at that n (report.md says so)."""
    found = sensitivity.load(indexed)
    st = found.data["ST"]
    rows = [str(x) for x in found.data["summary"]]
    shown = [rows.index(n) for n in sensitivity.TABLE_SUMMARIES if n in rows]
    outside = [
        (i, j)
        for i in shown
        for j in range(st.shape[1])
        if np.isfinite(st[i, j]) and not 0 <= st[i, j] <= 1
    ]
    assert outside  # at n = 64 peak_speed's ST of T_sb1 is 1.01
    note = sensitivity.table(found).splitlines()[-1]
    assert note.startswith(
        "note: an index outside [0, 1] is the estimator's sampling error at n = 64"
    ), note
    names = [str(x) for x in found.data["parameter"]]
    for i, j in outside:
        assert f"{rows[i]}/{names[j]} {st[i, j]:.3f}" in note
    found.data["ST"] = np.clip(st, 0.0, 1.0)
    assert "note" not in sensitivity.table(found)


def test_the_indices_figure(indexed, tmp_path):
    assert main(["plot", str(indexed), "-o", str(tmp_path), "--quiet"]) == 0
    assert (tmp_path / "s_sobol_indices.png").stat().st_size > 10_000


def test_verify_rebuilds_a_study_s_rows_from_its_seed(indexed, swept, capsys):
    assert main(["verify", str(indexed), "--quiet"]) == 0
    assert main(["verify", str(swept), "--quiet"]) == 0


def test_resume_of_a_complete_study_says_no_sample_was_run(swept, indexed, tmp_path, capsys):
    """Issue 27 point 30: a study's ``--resume`` of its complete file writes only its analysis
    again; the closing line said "wrote MAP.h5 ... (N samples/s)" as if it had run it."""
    import shutil

    out, s = tmp_path / "map.h5", tmp_path / "s.h5"
    shutil.copy(swept, out)
    shutil.copy(indexed, s)
    assert (
        main(
            [
                "sweep",
                str(PAPER),
                "-o",
                str(out),
                "--grid",
                "parameters.Omega=8:24:5",
                "--grid",
                "parameters.T_sb1.mean=5.4,6.0,6.6",
                "--samples",
                "24",
                "--set",
                "simulation.t_end=40.0",
                "--resume",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "was already complete: no sample was run" in err and "samples/s" not in err, err
    assert f"wrote its analysis {sweep.analysis_path(out)} again" in err
    assert (
        main(
            [
                "sensitivity",
                str(PAPER),
                "-o",
                str(s),
                "--samples",
                "64",
                "--set",
                "simulation.t_end=35.0",
                "--resume",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "was already complete: no sample was run" in err, err
    assert f"wrote its indices {sensitivity.analysis_path(s)} again" in err


def test_resume_refuses_another_grid_and_force_is_needed_to_replace(swept, tmp_path, capsys):
    import shutil

    out = tmp_path / "map.h5"
    shutil.copy(swept, out)
    args = [
        "sweep",
        str(PAPER),
        "-o",
        str(out),
        "--grid",
        "parameters.Omega=8:24:5",
        "--grid",
        "parameters.T_sb1.mean=5.4,6.0,6.7",
        "--samples",
        "24",
        *SHORT,
    ]
    assert main([*args, "--resume"]) == 2
    err = capsys.readouterr().err
    assert "study.values" in err and "different run" in err
    assert main(args) == 2
    assert "--force" in capsys.readouterr().err


def test_a_sweep_on_a_cluster_equals_the_local_one(tmp_path):
    pytest.importorskip("distributed")
    args = [
        "--grid",
        "simulation.dt=0.005,0.0025",
        "--grid",
        "parameters.Omega=10,20",
        "--samples",
        "12",
        *SHORT,
        "--set",
        "output.chunk_samples=8",
    ]
    local, remote = tmp_path / "local.h5", tmp_path / "remote.h5"
    assert main(["sweep", str(PAPER), "-o", str(local), *args]) == 0
    assert main(["sweep", str(PAPER), "-o", str(remote), *args, "--scheduler", "local:1"]) == 0
    with drillmc.open_result(local) as a, drillmc.open_result(remote) as b:
        for name in drillmc.SUMMARY_NAMES:
            assert np.array_equal(a.summary[name], b.summary[name], equal_nan=True), name
    with h5py.File(sweep.analysis_path(local)) as x, h5py.File(sweep.analysis_path(remote)) as y:
        assert x.attrs["content_crc32"] == y.attrs["content_crc32"]


def test_compare_over_studies_alone_draws_each_map(swept, tmp_path):
    one = tmp_path / "one.h5"
    assert (
        main(
            [
                "sweep",
                str(PAPER),
                "-o",
                str(one),
                "--grid",
                "parameters.Omega=4,16",
                "--samples",
                "4",
                *SHORT,
            ]
        )
        == 0
    )
    assert main(["plot", str(swept), str(one), "-o", str(tmp_path), "--compare", "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.png")) == [
        "map_stick_slip_map.png",
        "one_stick_slip_map.png",
    ]


def test_a_cell_without_a_valid_sample_is_nan_and_counted(recwarn):
    base = drillmc.load_config(PAPER, samples=3, overrides=["simulation.t_end=10.0"])
    grid = design.grid([design.parse_grid("parameters.Omega=10,20")])
    result = drillmc.run(with_study(base, grid))
    result.summary["nonfinite"][:3] = 1  # every sample of the first cell left the finite range
    variables = sweep.analyse(result)
    assert variables["n_valid"].data.tolist() == [0, 3]
    for name in ("stick_slip_after_fraction", "stuck_fraction_mean"):
        assert np.isnan(variables[name].data[0]) and np.isfinite(variables[name].data[1])
    assert np.isnan(variables["peak_speed_quantiles"].data[0]).all()
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]

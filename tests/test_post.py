"""Post-processing, figures and the reproduction (docs/spec.md section 6)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import paper_config, reference_runs

import drillmc
from drillmc import drawing, plots, post, sweep
from drillmc.cli import main
from drillmc.store import open_run

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"


@pytest.fixture(scope="module")
def small():
    """40 step samples over 12 s, a few of them re-sticking; in memory and in a file."""
    config = paper_config(c_b=0.02, t_end=12.0, output_dt=0.02).replace(n_samples=40)
    return config, drillmc.run(config)


@pytest.fixture(scope="module")
def small_file(tmp_path_factory, small):
    config, _ = small
    path = tmp_path_factory.mktemp("post") / "small.h5"
    drillmc.run(config.replace(chunk_times=128), path).close()
    return path


@pytest.mark.parametrize("block", [None, 1, 7, 100, 601])  # 601 times: 7 divides it, 100 not
def test_envelopes_equal_numpy_quantile_exactly(small, block):
    config, result = small
    assert config.n_times == 601
    a = post.analyse(result, levels=(0.5, 5.0, 50.0, 95.0, 99.5), time_block=block)
    for name in post.TRAJECTORIES:
        full = getattr(result, name)
        expected = np.quantile(full, np.array(a.levels) / 100, axis=0)
        assert np.array_equal(getattr(a, f"{name}_quantiles"), expected)
        np.testing.assert_allclose(
            getattr(a, f"{name}_mean"), full.mean(axis=0, dtype=float), rtol=1e-12
        )
        np.testing.assert_allclose(
            getattr(a, f"{name}_std"), full.std(axis=0, dtype=float), rtol=1e-10, atol=1e-12
        )
    assert np.array_equal(a.stuck_probability, (result.bit_speed == 0).mean(axis=0))


def test_file_and_memory_analyses_agree(small, small_file):
    _, result = small
    with drillmc.open_result(small_file) as stored:
        a, b = post.analyse(stored), post.analyse(result)
    for name in ("bit_speed_quantiles", "torque_on_bit_quantiles", "convergence_bit_speed"):
        assert np.array_equal(getattr(a, name), getattr(b, name))


def test_convergence_is_the_formula_on_the_stored_grid(small_file):
    with drillmc.open_result(small_file) as r:
        t = r.time
        w = r.bit_speed[:].astype(np.float64)
        T = r.torque_on_bit[:].astype(np.float64)
        a = post.analyse(r)
    n = np.arange(1, len(w) + 1)
    for x, conv in ((w, a.convergence_bit_speed), (T, a.convergence_torque_on_bit)):
        direct = np.sqrt(np.cumsum(np.trapezoid(x**2, t, axis=1)) / n)
        np.testing.assert_allclose(conv, direct, rtol=1e-6)


def test_wilson_interval():
    low, high = post.wilson_interval(np.array([0, 5, 100]), 100)
    # textbook values for z = 1.96
    np.testing.assert_allclose(low, [0.0, 0.02154, 0.96301], atol=1e-5)
    np.testing.assert_allclose(high, [0.03699, 0.11175, 1.0], atol=1e-5)


@pytest.fixture(scope="module")
def flat_profile():
    """One layer only (layer 2 = layer 1): t1 and t2 then only mark the windows."""
    config = paper_config(c_b=0.01, T_cb1=3.0, T_cb2=3.0, T_sb1=6.0, T_sb2=6.0, t_end=60.0)
    row = drillmc.parameter_matrix(config.replace(n_samples=1))
    ref = reference_runs(config, row)[0]
    return config, row, ref["stick_times"]


def _flags(config, row, t1, t2):
    row = row.copy()
    row[0, 11], row[0, 12] = t1, t2
    _, _, S = drillmc.integrate(config, row, dtype="float64")
    names = drillmc.SUMMARY_NAMES
    return {n: S[0, names.index(n)] for n in ("stick_slip_before", "stick_slip_after", "n_stick")}


def test_stick_slip_windows_at_their_edges(flat_profile):
    config, row, sticks = flat_profile
    assert len(sticks) >= 5
    first, last = sticks[0], sticks[-1]
    eps = 1e-6
    # before: a stick phase that begins in (first break-away, t1), open at t1
    assert _flags(config, row, first + eps, 59.0)["stick_slip_before"] == 1
    assert _flags(config, row, first - eps, 59.0)["stick_slip_before"] == 0
    # after: a stick phase that begins in [t2, t_end], closed at t2
    assert _flags(config, row, 1.0, last - eps)["stick_slip_after"] == 1
    assert _flags(config, row, 1.0, last + eps)["stick_slip_after"] == 0
    assert _flags(config, row, 1.0, 2.0)["n_stick"] == len(sticks)


def test_startup_stick_is_not_stick_slip(paper_step):
    # The paper's means never re-stick: stuck only at start-up, which does not count.
    config = drillmc.load_config(PAPER, deterministic=True).replace(t_end=40.0)
    _, _, S = drillmc.integrate(config, drillmc.parameter_matrix(config))
    s = dict(zip(drillmc.SUMMARY_NAMES, S[0], strict=True))
    assert s["stick_slip_before"] == 0 and s["n_stick"] == 0
    assert s["stuck_fraction"] == pytest.approx(s["t_breakaway"] / 40.0, rel=1e-12)


def test_severity_and_peak_follow_their_definitions(small):
    config, result = small
    t = result.time
    t1 = result.parameters["t1"]
    w = drillmc.integrate(config, drillmc.parameter_matrix(config), dtype="float64")[0]
    for i in range(len(w)):
        before = w[i, (t >= t1[i] - 5.0) & (t < t1[i])]
        after = w[i, t >= t[-1] - 10.0]
        if before.size:
            assert result.summary["severity_before"][i] == (before.max() - before.min()) / 40.0
        assert result.summary["severity_after"][i] == (after.max() - after.min()) / 40.0
        assert result.summary["peak_speed"][i] == w[i].max()


def test_post_command_writes_and_replaces(small_file):
    assert main(["post", str(small_file), "--quiet"]) == 0
    assert main(["post", str(small_file), "--quiet", "--levels", "1", "50", "99"]) == 0
    side = post.analysis_path(small_file)
    assert side.name == "small.post.h5"
    with h5py.File(side, "r") as g:
        assert g["level"][:].tolist() == [1.0, 50.0, 99.0]
        assert g["bit_speed_quantiles"].shape == (3, 601)
        assert g["bit_speed_quantiles"].attrs["units"] == "rad/s"
        assert g.attrs["quantile_method"] == "linear"
        assert g["convergence_bit_speed"].shape == (40,)
    xr = pytest.importorskip("xarray")
    with xr.open_dataset(side, engine="h5netcdf") as ds:
        assert ds["bit_speed_quantiles"].dims == ("level", "time")
        assert ds["stick_slip_fraction"].dims == ("window",)
    with drillmc.open_result(small_file) as result:
        loaded = post.load(result)
    assert np.array_equal(loaded.levels, [1.0, 50.0, 99.0])


@pytest.fixture
def incomplete(tmp_path):
    config = drillmc.load_config(PAPER, samples=3)
    path = tmp_path / "incomplete.h5"
    open_run(config, path, drillmc.parameter_matrix).store.close()
    return path


@pytest.mark.parametrize("command", ["post", "plot"])
def test_incomplete_or_missing_file_is_refused(command, incomplete, tmp_path, capsys):
    assert main([command, str(incomplete)]) == 2
    assert "incomplete" in capsys.readouterr().err
    assert main([command, str(tmp_path / "none.h5")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_plots_are_written_with_their_axes(small_file, tmp_path):
    written = drawing.plot_files([small_file], tmp_path / "figs", fmt="svg")
    assert len(written) == len(plots.FIGURES)
    assert all(p.stat().st_size > 1000 and p.suffix == ".svg" for p in written)
    run = plots.Run.from_file(small_file)
    fig = plots.envelope([run], "bit_speed")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "time t [s]" and ax.get_ylabel() == "bit speed [rad/s]"
    assert len(ax.lines) >= 2 + plots.N_TRAJECTORIES  # mean, Omega and a few samples
    fig = plots.convergence([run])
    assert [a.get_xlabel() for a in fig.axes] == ["number of samples n"] * 2


def test_compare_overlays_two_runs(small_file, tmp_path, capsys):
    other = tmp_path / "linear.h5"
    config = drillmc.load_config(
        PAPER, samples=10, overrides=["transition.shape=linear", "simulation.t_end=12.0"]
    )
    drillmc.run(config, other).close()
    assert (
        main(
            [
                "plot",
                str(small_file),
                str(other),
                "--compare",
                "-o",
                str(tmp_path),
                "--format",
                "pdf",
            ]
        )
        == 0
    )
    files = sorted(p.name for p in tmp_path.glob("compare_*.pdf"))
    assert len(files) == len(plots.FIGURES)
    fig = plots.stuck_probability([plots.Run.from_file(small_file), plots.Run.from_file(other)])
    assert len(fig.axes[0].lines) == 2
    assert main(["plot", str(small_file), "--format", "gif"]) == 2


def test_reproduce_end_to_end(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["reproduce", "-o", str(out), "--samples", "500", "--quiet"]) == 0
    report = (out / "report.md").read_text()
    assert "stick-slip after t2" in report and "samples/s" in report
    for shape in ("step", "linear"):
        with h5py.File(out / f"{shape}.h5", "r") as f:
            assert f.attrs["complete"] == 1 and f.attrs["n_samples"] == 500
        assert (out / f"{shape}.post.h5").exists()
    figures = list(out.glob("*.png"))
    # step, linear, compare; the map, the indices, the controllers
    assert len(figures) == 3 * len(plots.FIGURES) + 3
    for figure in figures:
        assert f"({figure.name})" in report
    # beyond the paper: the stability map and the Sobol indices, stated in the report
    assert "## Beyond the paper" in report and "Omega* = 5.00 rad/s" in report
    with h5py.File(out / "map.sweep.h5", "r") as f:
        assert f["stick_slip_before_fraction"].shape == (13, 5)
    with h5py.File(out / "sobol.sensitivity.h5", "r") as f:
        assert f["ST"].shape[1] == 6
    # the paper's question with a driven top: each controller against the constant speed
    assert "### The paper's question with a driven top" in report
    sidecar, config = sweep.load(out / "controllers.h5")
    kinds = [str(k) for k in sidecar.data["kind"]]
    assert kinds[0] == "speed" and len(kinds) == 4 and config.samples_per_cell == 1000
    for k, kind in enumerate(kinds):
        p = sidecar.data["stick_slip_after_fraction"][k]
        assert f"| {kind} | {p:.3f} |" in report
    # existing runs are kept unless --force
    assert main(["reproduce", "-o", str(out), "--samples", "5", "--quiet"]) == 2


def test_reproduce_paper_only(tmp_path):
    out = tmp_path / "paper"
    assert main(["reproduce", "-o", str(out), "--samples", "64", "--quiet", "--paper-only"]) == 0
    assert not (out / "map.h5").exists() and not (out / "sobol.h5").exists()
    assert "Beyond the paper" not in (out / "report.md").read_text()


def test_paper_findings_with_2000_samples():
    analyses = {}
    for shape in ("step", "linear"):
        config = drillmc.load_config(None, samples=2000, overrides=[f"transition.shape={shape}"])
        analyses[shape] = post.analyse(drillmc.run(config))
    step, linear = analyses["step"], analyses["linear"]
    # some samples stick-slip before the transition (high T_sb/T_cb), in both shapes
    assert step.stick_slip_count[0] > 0 and linear.stick_slip_count[0] > 0
    # after it, stick-slip persists in part of the step samples, and dies out for the linear
    assert step.stick_slip_low[1] > linear.stick_slip_high[1]
    for a in analyses.values():
        late = a.time > 5.0
        assert a.bit_speed_quantiles[0, late].min() == 0.0  # the envelope's minimum is 0
        assert a.bit_speed_quantiles[-1].max() > 3 * 20.0  # its maximum exceeds 3 Omega
        # converged: conv(n) changes little over the last 10 % of the samples
        assert a.convergence_change("bit_speed") < 0.01
    # the torque envelope narrows to the spread of T_cb2 after a ramp, stays wide after a step
    end = step.time > 90.0
    width = {
        k: (a.torque_on_bit_quantiles[-1] - a.torque_on_bit_quantiles[0])[end].mean()
        for k, a in analyses.items()
    }
    assert width["linear"] < 1.5 < width["step"]


def test_plot_reads_the_stored_analysis(small_file, monkeypatch):
    assert main(["post", str(small_file), "--quiet"]) == 0

    def refuse(*args, **kwargs):
        raise AssertionError("plot recomputed the analysis instead of reading OUT.post.h5")

    monkeypatch.setattr(post, "analyse", refuse)
    run = plots.Run.from_file(small_file)
    assert run.analysis.n_valid == 40

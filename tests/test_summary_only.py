"""Summary-only runs (``output.trajectories = false``): the same summaries, a small file, the
same store, resume and Dask paths, and an analysis of what needs no trajectories."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

import drillmc
from drillmc import drawing, post
from drillmc.cli import main
from drillmc.store import partial_path

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"
ARGS = [
    "--samples",
    "600",
    "--set",
    "simulation.t_end=40.0",
    "--set",
    "output.chunk_samples=64",
    "--quiet",
]
SUMMARY_ONLY = ["--set", "output.trajectories=false"]


@pytest.fixture(scope="module")
def pair(tmp_path_factory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("summary_only")
    full, only = d / "full.h5", d / "only.h5"
    assert main(["run", str(PAPER), "-o", str(full), *ARGS]) == 0
    assert main(["run", str(PAPER), "-o", str(only), *ARGS, *SUMMARY_ONLY]) == 0
    return full, only


def _summaries(path: Path) -> dict[str, np.ndarray]:
    with drillmc.open_result(path) as r:
        return {**r.summary, **{f"p_{k}": v for k, v in r.parameters.items()}}


def test_the_summaries_equal_the_trajectory_runs_bit_for_bit(pair):
    full, only = (_summaries(p) for p in pair)
    assert full.keys() == only.keys()
    for name in full:
        assert full[name].dtype == only[name].dtype
        assert np.array_equal(full[name], only[name], equal_nan=True), name
    config = drillmc.load_config(
        PAPER, samples=50, overrides=["simulation.t_end=20.0", "output.trajectories=false"]
    )
    in_memory = drillmc.run(config)
    assert in_memory.bit_speed is None and not in_memory.has_trajectories
    reference = drillmc.run(config.replace(trajectories=True))
    for name in reference.summary:
        assert np.array_equal(in_memory.summary[name], reference.summary[name], equal_nan=True)


def test_the_file_holds_no_trajectories_and_under_300_bytes_a_sample(tmp_path, pair):
    _, only = pair
    with h5py.File(only, "r") as f:
        assert "bit_speed" not in f and "torque_on_bit" not in f
        assert f["time"].shape == (4001,)
    out = tmp_path / "many.h5"
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--samples",
                "20000",
                "--set",
                "simulation.t_end=10.0",
                *SUMMARY_ONLY,
                "--quiet",
            ]
        )
        == 0
    )
    assert os.path.getsize(out) / 20000 < 300


def test_a_summary_only_run_resumes_and_verifies(pair, tmp_path):
    _, only = pair
    out = tmp_path / "again.h5"
    partial = partial_path(out)
    shutil.copyfile(only, partial)
    with h5py.File(partial, "r+") as f:
        f.attrs["complete"] = 0
        f["progress/block_done"][[1, 4, 7]] = 0
        f["summary/peak_speed"][64:128] = -1.0  # block 1 damaged: recomputed
    assert main(["run", str(PAPER), "-o", str(out), *ARGS, *SUMMARY_ONLY, "--resume"]) == 0
    assert main(["verify", str(out), "--quiet"]) == 0
    only_s, again = _summaries(only), _summaries(out)
    assert all(np.array_equal(only_s[k], again[k], equal_nan=True) for k in only_s)


def test_the_analysis_gives_what_needs_no_trajectories(pair, tmp_path, capsys):
    full, only = pair
    for path in pair:
        assert main(["post", str(path)]) == 0
    assert "summary-only" in capsys.readouterr().err
    with drillmc.open_result(full) as r:
        a = post.load(r)
    with drillmc.open_result(only) as r:
        b = post.load(r)
    assert np.array_equal(a.convergence_bit_speed, b.convergence_bit_speed)
    assert np.array_equal(a.stick_slip_fraction, b.stick_slip_fraction)
    assert np.array_equal(a.stick_slip_low, b.stick_slip_low)
    assert np.array_equal(a.peak_speed, b.peak_speed)
    assert b.bit_speed_quantiles is None and b.stuck_probability is None
    with h5py.File(post.analysis_path(only), "r") as f:
        assert "bit_speed_quantiles" not in f and "convergence_bit_speed" in f
        assert "stuck_probability" in f.attrs["needs_trajectories"]
    written = drawing.plot_files([only], tmp_path / "figs")
    assert sorted(p.name for p in written) == [
        "only_distributions.png",
        "only_fig4_convergence.png",
    ]


def test_a_summary_only_run_on_dask_gives_the_same_file(pair, tmp_path):
    pytest.importorskip("distributed")
    _, only = pair
    out = tmp_path / "dask.h5"
    assert (
        main(["run", str(PAPER), "-o", str(out), *ARGS, *SUMMARY_ONLY, "--scheduler", "local:2"])
        == 0
    )
    a, b = _summaries(only), _summaries(out)
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)

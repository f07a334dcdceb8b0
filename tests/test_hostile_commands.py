"""Issue 19, the commands' options as a hostile user gives them: seeds at and past the ends of
their one range (point 7), a calibration's output and window (8, 17), `reproduce -o` (9), a grid's
count (10), a scheduler's address (12), `sensitivity --samples 1` and a complete study (19).

Every refusal is one line, exit 2, made before any work: the work itself is replaced by a stub
that fails the test if it is reached, so no test waits for a fit or a run that should not start.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import tmpfs

import drillmc
from drillmc import calibration, design, ensemble, sensitivity, sweep
from drillmc.cli import main
from drillmc.errors import ConfigError
from drillmc.measurement import read_measurement
from drillmc.store import open_run, partial_path

RIG = Path(__file__).parent / "data" / "rig_175_window.csv"
#: The largest seed of every seeded command (drillmc.config.MAX_SEED).
MAX_SEED = 2**64 - 1
TINY = "[simulation]\nt_end = 2.0\nn_samples = 4\n\n[output]\ntrajectories = false\n"
QUIET = ["--quiet"]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drillmc: error: "), err
    return lines[0]


@pytest.fixture
def tiny(tmp_path) -> Path:
    """A summary-only configuration of four samples over 2 s, in a directory of its own."""
    folder = tmp_path / "config"
    folder.mkdir()
    path = folder / "tiny.toml"
    path.write_text(TINY)
    return path


def _unreached(*args: object, **kwargs: object) -> None:
    raise AssertionError("the work started before the refusal")


@pytest.fixture
def read_only(tmp_path):
    """A read-only mount (refused to root too), or skip where none can be made."""
    with tmpfs(tmp_path / "ro", "ro,size=1m") as ro:
        yield ro


@pytest.fixture
def tiny_disk(tmp_path):
    """A file system of 256 kB, or skip where none can be mounted."""
    with tmpfs(tmp_path / "disk", "size=256k") as disk:
        yield disk


# --- 7. seeds: 0 to 2**64 - 1 for every seeded command, stored and reproduced exactly ------


@pytest.mark.parametrize("seed", [0, MAX_SEED], ids=["0", "2**64-1"])
def test_a_boundary_seed_round_trips_through_the_file_and_resume(seed, tiny, tmp_path, capsys):
    out = tmp_path / "a.h5"
    # an interrupted run of the seed (its partial file, no block written yet), resumed
    open_run(drillmc.load_config(tiny, seed=seed), out, drillmc.parameter_matrix).store.close()
    assert partial_path(out).exists()
    assert main(["run", str(tiny), "-o", str(out), "--seed", str(seed), "--resume", *QUIET]) == 0
    with h5py.File(out) as f:
        assert int(f.attrs["seed"]) == seed
        assert f"seed = {seed}\n" in str(f.attrs["config"])
    with drillmc.open_result(out) as result:
        assert result.config.seed == seed and type(result.config.seed) is int
        stored = dict(result.parameters)
    assert main(["verify", str(out), "--quiet"]) == 0  # the parameters are the seed's
    # reproduced: a second run of the seed draws the same matrix
    again = tmp_path / "b.h5"
    assert main(["run", str(tiny), "-o", str(again), "--seed", str(seed), *QUIET]) == 0
    with drillmc.open_result(again) as result:
        for name, values in stored.items():
            assert np.array_equal(result.parameters[name], values), name
    # exactly: the neighbouring seed (the same float64) is another run
    before = _sha(out)
    neighbour = seed + 1 if seed == 0 else seed - 1
    assert (
        main(["run", str(tiny), "-o", str(out), "--seed", str(neighbour), "--resume", *QUIET]) == 2
    )
    line = _one_line(capsys.readouterr().err)
    assert "simulation.seed" in line and str(seed) in line and str(neighbour) in line
    assert main(["run", str(tiny), "-o", str(out), "--seed", str(seed), "--resume", *QUIET]) == 0
    assert _sha(out) == before  # complete: nothing to do


def test_a_study_s_largest_seed_is_stored_and_its_rows_rebuilt(tiny, tmp_path):
    out = tmp_path / "m.h5"
    assert (
        main(
            [
                "sweep",
                str(tiny),
                "-o",
                str(out),
                "--grid",
                "parameters.Omega=10,20",
                "--samples",
                "2",
                "--seed",
                str(MAX_SEED),
                *QUIET,
            ]
        )
        == 0
    )
    with h5py.File(out) as f:
        assert int(f.attrs["seed"]) == MAX_SEED
    assert main(["verify", str(out), "--quiet"]) == 0  # the rows rebuilt from the seed


SEED_COMMANDS = ["run", "sweep", "sensitivity", "reproduce", "calibrate", "config file"]


@pytest.mark.parametrize("seed", [MAX_SEED + 1, -1], ids=["2**64", "-1"])
@pytest.mark.parametrize("command", SEED_COMMANDS)
def test_a_seed_outside_0_to_2_64_is_refused_in_one_line(
    command, seed, tiny, tmp_path, capsys, monkeypatch
):
    monkeypatch.setattr(ensemble, "run", _unreached)
    monkeypatch.setattr(calibration, "fit", _unreached)
    out = tmp_path / "out" / "x.h5"
    out.parent.mkdir()
    seed_args = ["--seed", str(seed)]
    if command == "config file":
        tiny.write_text(TINY.replace("n_samples = 4", f"n_samples = 4\nseed = {seed}"))
        argv, key = ["run", str(tiny), "-o", str(out)], "simulation.seed"
    elif command == "sweep":
        argv = ["sweep", str(tiny), "-o", str(out), "--grid", "parameters.Omega=10,20", *seed_args]
        key = "simulation.seed"
    elif command == "reproduce":
        argv, key = (
            ["reproduce", "-o", str(out.parent / "paper"), "--samples", "2", *seed_args],
            "simulation.seed",
        )
    elif command == "calibrate":
        argv = ["calibrate", str(RIG), "-o", str(out), "--window", "37", "41", *seed_args]
        key = "--seed"
    else:
        argv, key = [command, str(tiny), "-o", str(out), *seed_args], "simulation.seed"
    assert main([*argv, *QUIET]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"{key}: {seed} is not allowed" in line and "from 0 to 2**64 - 1" in line, line
    assert not list(out.parent.iterdir())


def test_calibrate_draws_any_seed_s_own_stream_and_keeps_0_6_0_s():
    for seed in (0, 7, 2**32 - 1):  # the seeds 0.6.0 took: their stream, so their fits
        assert np.array_equal(
            calibration.random_state(seed).get_state()[1],
            np.random.RandomState(seed).get_state()[1],
        )
    states = [
        calibration.random_state(s).get_state()[1]
        for s in (2**32 - 1, 2**32, MAX_SEED - 1, MAX_SEED)
    ]
    for i in range(len(states)):
        for j in range(i):
            assert not np.array_equal(states[i], states[j])
    with pytest.raises(ConfigError, match="^seed: "):
        calibration.random_state(MAX_SEED + 1)


def test_calibrate_with_the_largest_seed_is_stored_and_reproduced(tmp_path):
    fits = [tmp_path / "a.fit.h5", tmp_path / "b.fit.h5"]
    for out in fits:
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
                    "--fit",
                    "k",
                    "--seed",
                    str(MAX_SEED),
                    *QUIET,
                ]
            )
            == 0
        )
    with h5py.File(fits[0]) as a, h5py.File(fits[1]) as b:
        assert int(a.attrs["seed"]) == MAX_SEED
        assert a["best/k"][()] == b["best/k"][()] and a.attrs["cost"] == b.attrs["cost"]
        assert a.attrs["evaluations"] == b.attrs["evaluations"]


# --- 8. calibrate checks its output first, as run does --------------------------------------


@pytest.mark.parametrize(
    "where",
    ["missing directory", "a directory", "a FIFO", "under a file", "read-only mount", "full disk"],
)
def test_calibrate_refuses_an_output_it_cannot_write_before_fitting(
    where, tmp_path, capsys, monkeypatch, request
):
    monkeypatch.setattr(calibration, "fit", _unreached)
    out = {
        "missing directory": tmp_path / "nowhere" / "f.h5",
        "a directory": tmp_path / "d",
        "a FIFO": tmp_path / "fifo.h5",
        "under a file": tmp_path / "file" / "f.h5",
    }.get(where)
    if where == "a directory":
        out.mkdir()
    elif where == "a FIFO":
        os.mkfifo(out)
    elif where == "under a file":
        out.parent.write_bytes(b"mine")
    elif where == "read-only mount":
        out = request.getfixturevalue("read_only") / "f.h5"
    elif where == "full disk":
        out = request.getfixturevalue("tiny_disk") / "f.h5"
    before = sorted(tmp_path.rglob("*"))
    for force in ([], ["--force"]):
        assert (
            main(["calibrate", str(RIG), "-o", str(out), "--window", "37", "41", *force, *QUIET])
            == 2
        )
        line = _one_line(capsys.readouterr().err)
        assert str(out) in line or str(out.parent) in line, line
    assert sorted(tmp_path.rglob("*")) == before  # nothing made, not even a lock
    if where == "under a file":
        assert out.parent.read_bytes() == b"mine"


# --- 9. reproduce -o: one line, before any work -------------------------------------------


@pytest.mark.parametrize(
    "where",
    [
        "onto a file",
        "under a file",
        "a FIFO",
        "a dangling link",
        "read-only mount",
        "under a read-only mount",
    ],
)
def test_reproduce_refuses_a_directory_it_cannot_write_before_any_work(
    where, tmp_path, capsys, monkeypatch, request
):
    monkeypatch.setattr(ensemble, "run", _unreached)
    file = tmp_path / "notes.txt"
    file.write_bytes(b"mine")
    out = {
        "onto a file": file,
        "under a file": file / "paper",
        "a FIFO": tmp_path / "fifo",
        "a dangling link": tmp_path / "link",
    }.get(where)
    if where == "a FIFO":
        os.mkfifo(out)
    elif where == "a dangling link":
        out.symlink_to(tmp_path / "nowhere")
    elif where.endswith("read-only mount"):
        ro = request.getfixturevalue("read_only")
        out = ro if where == "read-only mount" else ro / "paper"
    before = sorted(tmp_path.rglob("*"))
    for force in ([], ["--force"]):
        assert main(["reproduce", "-o", str(out), "--samples", "2", *force, *QUIET]) == 2
        line = _one_line(capsys.readouterr().err)
        assert f"cannot write into {str(out)!r}" in line, line
    assert sorted(tmp_path.rglob("*")) == before and file.read_bytes() == b"mine"


def test_reproduce_refuses_a_directory_where_a_run_goes(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(ensemble, "run", _unreached)
    (tmp_path / "linear.h5").mkdir()
    assert main(["reproduce", "-o", str(tmp_path), "--samples", "2", "--force", *QUIET]) == 2
    assert "linear.h5" in _one_line(capsys.readouterr().err)


# --- 10. a grid's count is checked before anything is built ---------------------------------


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("1:2:²", "N = '²' is not a whole number"),
        ("1:2:٣", "N = '٣' is not a whole number"),  # an Arabic-Indic 3: a digit, not ASCII
        ("1:2:0", "N = '0' is not a whole number"),
        ("1:2:1e3", "N = '1e3' is not a whole number"),
        ("1:2:100000000", "N = 100,000,000 is more than the 100,000 cells"),
        ("1:2:10000000000", "N = 10,000,000,000 is more than"),
        ("log:1:2:" + "9" * 5000, "N = a number of 5000 digits is more than"),
        ("1" + ",1" * 100_000, "100,001 values are more than"),
    ],
    ids=[
        "superscript",
        "arabic-indic",
        "zero",
        "float",
        "1e8",
        "1e10",
        "5000 digits",
        "long list",
    ],
)
def test_a_grid_count_is_checked_before_any_value_is_built(
    spec, words, tiny, tmp_path, capsys, monkeypatch
):
    monkeypatch.setattr(design, "_spaced", _unreached)
    monkeypatch.setattr(ensemble, "run", _unreached)
    out = tmp_path / "m.h5"
    assert (
        main(["sweep", str(tiny), "-o", str(out), "--grid", f"parameters.Omega={spec}", *QUIET])
        == 2
    )
    line = _one_line(capsys.readouterr().err)
    assert "--grid: parameters.Omega: " + words in line and len(line) < 200, line
    assert not out.exists()


def test_the_product_of_the_axes_is_checked_before_any_axis_is_built(
    tiny, tmp_path, capsys, monkeypatch
):
    monkeypatch.setattr(design, "_spaced", _unreached)
    monkeypatch.setattr(ensemble, "run", _unreached)
    assert (
        main(
            [
                "sweep",
                str(tiny),
                "-o",
                str(tmp_path / "m.h5"),
                "--grid",
                "parameters.Omega=1:2:1000",
                "--grid",
                "parameters.c_b=0.01:0.02:1000",
                *QUIET,
            ]
        )
        == 2
    )
    line = _one_line(capsys.readouterr().err)
    assert "1,000 x 1,000 = 1,000,000 cells; at most 100,000" in line
    grid = design.parse_grids(["parameters.Omega=1,2,3", "parameters.c_b=0.1,0.2"])
    assert grid.shape == (3, 2)


# --- 12. a scheduler's address: one line, before any connection ---------------------------


@pytest.mark.parametrize(
    ("address", "words"),
    [
        ("tls://127.0.0.1:1", "needs Dask's TLS settings"),
        ("wss://127.0.0.1:1", "needs Dask's TLS settings"),
        ("ucx://127.0.0.1:1", "unknown scheme 'ucx'"),
        ("inproc://x", "unknown scheme 'inproc'"),
        ("http://127.0.0.1:8786", "unknown scheme 'http'"),
        ("tcp://127.0.0.1:99999", "from 1 to 65535"),
        ("tcp://127.0.0.1:0", "from 1 to 65535"),
        ("tcp://127.0.0.1:-1", "from 1 to 65535"),
        ("tcp://127.0.0.1:abc", "from 1 to 65535"),
        ("tcp://127.0.0.1:8786/x", "from 1 to 65535"),
        ("tcp://127.0.0.1", "is not tcp://HOST:PORT"),
        ("tcp://:8786", "is not tcp://HOST:PORT"),
        ("tcp://::1:8786", "IPv6 host in brackets"),
        ("tcp://[::1", "is not tcp://HOST:PORT"),
        ("", "is not tcp://HOST:PORT"),
        ("local:²", "local:N, N from 1 to"),
        ("local:" + "9" * 5000, "local:N, N from 1 to"),
    ],
)
def test_a_malformed_scheduler_address_is_one_line_before_connecting(
    address, words, tiny, tmp_path, capsys, monkeypatch
):
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(distributed, "Client", _unreached)
    monkeypatch.setattr(distributed, "LocalCluster", _unreached)
    out = tmp_path / "x.h5"
    assert main(["run", str(tiny), "-o", str(out), "--scheduler", address, *QUIET]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("drillmc: error: --scheduler: ") and words in line, line
    assert len(line) < 300
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config"]


def test_dask_tls_settings_that_cannot_be_used_are_one_line(tmp_path):
    dask = pytest.importorskip("dask")
    pytest.importorskip("distributed")
    from drillmc.executors import cluster  # noqa: PLC0415

    missing = str(tmp_path / "missing.pem")
    settings = {
        "distributed.comm.tls.ca-file": missing,
        "distributed.comm.tls.client.cert": missing,
    }
    with dask.config.set(settings), pytest.raises(ConfigError, match="TLS settings cannot"):
        cluster.scheduler_address("tls://127.0.0.1:1")
    assert cluster.scheduler_address("[::1]:8786") == "tcp://[::1]:8786"


# --- 17. a calibration window must hold a whole stick-slip cycle ---------------------------


@pytest.mark.parametrize(
    "window",
    [
        ("37", "37.001"),
        ("37", "37.5"),
        ("36.6", "37.0"),
        ("37.0001", "37.0002"),
        ("37.0001", "37.0012"),
    ],
)
def test_a_window_without_a_whole_stick_slip_cycle_is_refused_before_fitting(
    window, tmp_path, capsys, monkeypatch
):
    monkeypatch.setattr(calibration, "fit", _unreached)
    out = tmp_path / "f.h5"
    assert main(["calibrate", str(RIG), "-o", str(out), "--window", *window, *QUIET]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "--window" in line and "a whole stick-slip cycle, 2 starts" in line, line
    assert not list(tmp_path.iterdir())


def test_the_window_rule_is_in_the_help_and_a_cycle_is_enough(capsys):
    with pytest.raises(SystemExit):
        main(["calibrate", "--help"])
    text = "".join(capsys.readouterr().out.split())  # wrapped anywhere, at a hyphen too
    assert "itmustholdawholestick-slipcycleoftherecord" in text
    prob = calibration.problem(read_measurement(RIG), (37.0, 38.0), ("k",))  # three starts
    assert prob.in_window.sum() == 1001


# --- 19. sensitivity's least n; a complete study points to --resume ------------------------


def test_sensitivity_says_its_least_n(tiny, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(ensemble, "run", _unreached)
    assert (
        main(["sensitivity", str(tiny), "-o", str(tmp_path / "s.h5"), "--samples", "1", *QUIET])
        == 2
    )
    line = _one_line(capsys.readouterr().err)
    assert "1 is too few: n is at least 2" in line and "not a power of 2" not in line
    assert sensitivity.design(drillmc.load_config(tiny, samples=2)).base_samples == 2
    with pytest.raises(SystemExit):
        main(["sensitivity", "--help"])
    assert "apowerof2,atleast2" in "".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("command", ["sweep", "sensitivity"])
def test_a_complete_study_points_to_resume_which_writes_its_analysis(
    command, tiny, tmp_path, capsys
):
    out = tmp_path / "s.h5"
    args = {
        "sweep": ["--grid", "parameters.Omega=10,20", "--samples", "2"],
        "sensitivity": ["--samples", "2"],
    }[command]
    argv = [command, str(tiny), "-o", str(out), *args, *QUIET]
    assert main(argv) == 0
    analysis = (sweep if command == "sweep" else sensitivity).analysis_path(out)
    analysis.unlink()
    result = _sha(out)
    assert main(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert "--resume writes its analysis" in line and str(analysis) in line, line
    assert not analysis.exists() and _sha(out) == result
    assert main([*argv, "--resume"]) == 0  # as it said: the analysis back, nothing recomputed
    assert analysis.exists() and _sha(out) == result
    # another study at the name: only --force replaces it
    assert main([*argv, "--seed", "5"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "--force" in line and "--resume" not in line


@pytest.mark.parametrize("command", ["run", "sweep", "sensitivity"])
@pytest.mark.parametrize("output", ["", ".", ".."])
def test_an_output_that_names_no_file_is_one_line_before_any_work(
    command, output, tiny, tmp_path, capsys, monkeypatch
):
    """``-o ""`` was a ``ValueError`` traceback for ``sweep`` and ``sensitivity`` (the analysis'
    name built from an empty one)."""
    monkeypatch.chdir(tmp_path)
    grid = ["--grid", "parameters.Omega=2,3"] if command == "sweep" else []
    before = sorted(tmp_path.rglob("*"))
    assert main([command, str(tiny), "-o", output, *grid, *QUIET]) == 2
    assert "file" in _one_line(capsys.readouterr().err)
    assert sorted(tmp_path.rglob("*")) == before  # nothing written


@pytest.mark.parametrize("value", ["-inf", "-nan", "-Infinity", "-1e3"])
def test_a_negative_or_non_finite_window_is_a_value_not_an_option(
    value, tmp_path, capsys, monkeypatch
):
    """``--window -inf 39`` was argparse's usage and "expected 2 arguments" (it took ``-inf``
    for an option): now the window's own check names T0."""
    monkeypatch.setattr(calibration, "fit", _unreached)
    argv = ["calibrate", str(RIG), "-o", str(tmp_path / "f.fit.h5"), "--window", value, "39"]
    assert main(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert "--window" in line and ("T0" in line or "not inside" in line), line

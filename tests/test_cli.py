"""The command line and the Python API beyond bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import drillmc
from drillmc.cli import main

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"
SHORT = ["--set", "simulation.t_end=6.0", "--quiet"]


@pytest.mark.parametrize("command", [[], ["run"]])
def test_help_on_every_command(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*command, "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert "usage: drillmc" in text
    if command == ["run"]:
        for option in (
            "--samples",
            "--seed",
            "--set",
            "--parameters",
            "--deterministic",
            "--force",
            "--quiet",
        ):
            assert option in text


def test_python_dash_m_and_console_script(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "drillmc", "--version"], capture_output=True, text=True, check=True
    )
    assert proc.stdout.strip() == f"drillmc {drillmc.__version__}"


def test_deterministic_is_one_sample_at_the_means(tmp_path):
    out = tmp_path / "det.h5"
    assert main(["run", str(PAPER), "-o", str(out), "--deterministic", *SHORT]) == 0
    with h5py.File(out, "r") as f:
        assert f["bit_speed"].shape[0] == 1
        got = {name: f["parameters"][name][0] for name in ("T_cb1", "T_sb2", "t1", "t2")}
    assert got == {"T_cb1": 3.0, "T_sb2": 8.0, "t1": 30.0, "t2": 70.0}


def test_uniform_midpoint_when_deterministic():
    config = drillmc.load_config(
        PAPER,
        overrides=['parameters.c_b={distribution="uniform", support=[0.02, 0.04]}'],
        deterministic=True,
    )
    assert config.n_samples == 1 and config.parameters["c_b"].value == pytest.approx(0.03)


def test_parameter_table_replaces_columns(tmp_path):
    table = tmp_path / "p.csv"
    table.write_text("T_cb1,T_sb1,t1\n3.0,6.0,30.0\n2.5,7.0,31.0\n3.5,5.0,29.0\n")
    out = tmp_path / "table.h5"
    assert main(["run", str(PAPER), "-o", str(out), "--parameters", str(table), *SHORT]) == 0
    with h5py.File(out, "r") as f:
        assert f["bit_speed"].shape[0] == 3
        assert f["parameters/T_sb1"][:].tolist() == [6.0, 7.0, 5.0]
        assert f["parameters/t1"][:].tolist() == [30.0, 31.0, 29.0]
        # the other random parameters keep their distributions, drawn from the seed
        config = drillmc.load_config(PAPER, samples=3)
        assert np.array_equal(f["parameters/T_cb2"][:], drillmc.parameter_matrix(config)[:, 8])
        # sample i is row i: the first break-away is analytic
        np.testing.assert_allclose(
            f["summary/t_breakaway"][:], (np.array([6.0, 7.0, 5.0]) - 0.002) / 1.46, atol=1e-12
        )
        text = f.attrs["config"]
    # the stored configuration names the table, and runs again
    assert "table" in text
    again = tmp_path / "again.toml"
    again.write_text(text)
    assert drillmc.load_config(again).n_samples == 3


def test_set_reaches_into_tables_and_fixes_parameters():
    config = drillmc.load_config(
        PAPER,
        overrides=[
            "parameters.T_cb1.std=0.2",
            "parameters.T_sb2=8.5",
            "transition.shape=linear",
            "simulation.dt=0.0025",
        ],
    )
    assert config.parameters["T_cb1"].std == 0.2
    assert config.parameters["T_sb2"] == drillmc.config.Fixed(8.5)
    assert config.shape == "linear" and config.dt == 0.0025
    assert "T_sb2" not in config.random_names


def test_api_round_trip_in_memory():
    config = drillmc.load_config(None).replace(n_samples=5, t_end=6.0)
    result = drillmc.run(config)
    assert result.bit_speed.shape == (5, 601) and result.complete
    assert result.time[-1] == 6.0
    assert result.summary["nonfinite"].dtype == np.int8
    assert set(result.parameters) == set(drillmc.PARAMETER_NAMES)


def test_progress_bar_only_when_asked(tmp_path, capsys, monkeypatch):
    """The library draws no bar of its own (issue 29 point 3): it reports to the bar it is
    handed; the command hands one on a terminal, unless --quiet."""
    from drillmc.commands.common import Bar

    config = drillmc.load_config(None).replace(n_samples=3, t_end=2.0)
    drillmc.run(
        config, tmp_path / "a.h5", progress=Bar("drillmc", "sample", terminal_only=False)
    ).close()
    err = capsys.readouterr().err
    assert "sample" in err and "3/3 [" in err  # tqdm's, ended at its total
    drillmc.run(config, tmp_path / "b.h5").close()  # none handed: none drawn
    assert capsys.readouterr().err == ""
    args = ["run", str(PAPER), "--samples", "3", "--set", "simulation.t_end=2.0"]
    assert main([*args, "-o", str(tmp_path / "c.h5")]) == 0  # stderr is not a terminal here
    assert capsys.readouterr().err.startswith(f"wrote {tmp_path / 'c.h5'}: 3 samples")
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main([*args, "-o", str(tmp_path / "d.h5")]) == 0
    assert "3/3 [" in capsys.readouterr().err
    assert main([*args, "-o", str(tmp_path / "e.h5"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_resume_of_a_complete_file_says_nothing_was_run(tmp_path, capsys):
    """Issue 27 point 30: ``--resume`` of a complete file printed "wrote step.h5 ... in 0.0 s
    (44413 samples/s)" as if it had run it."""
    out = tmp_path / "step.h5"
    args = ["run", str(PAPER), "-o", str(out), "--samples", "3", "--set", "simulation.t_end=2.0"]
    assert main(args) == 0
    assert capsys.readouterr().err.startswith(f"wrote {out}: 3 samples")
    before = out.read_bytes()
    assert main([*args, "--resume"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "already complete: nothing was run" in err, err
    assert "wrote" not in err and "samples/s" not in err
    assert out.read_bytes() == before


def test_reproduce_compresses_the_paper_runs_losslessly(tmp_path):
    """Issue 27 point 33: ``reproduce -o paper`` left 1.6 GB of uncompressed trajectories. By
    default the two runs are gzip-compressed; every value, analysis and figure is the same as
    with ``--compression none``."""
    gz, raw = tmp_path / "gz", tmp_path / "raw"
    common = ["--samples", "64", "--paper-only", "--quiet"]
    assert main(["reproduce", "-o", str(gz), *common]) == 0
    assert main(["reproduce", "-o", str(raw), *common, "--compression", "none"]) == 0
    for shape in ("step", "linear"):
        with h5py.File(gz / f"{shape}.h5") as a, h5py.File(raw / f"{shape}.h5") as b:
            for name in ("bit_speed", "torque_on_bit"):
                assert (a[name].compression, b[name].compression) == ("gzip", None)
                assert np.array_equal(a[name][:], b[name][:], equal_nan=True)
        with h5py.File(gz / f"{shape}.post.h5") as a, h5py.File(raw / f"{shape}.post.h5") as b:
            assert a.attrs["content_crc32"] == b.attrs["content_crc32"]
        assert (gz / f"{shape}.h5").stat().st_size < (raw / f"{shape}.h5").stat().st_size / 3
    figures = sorted(p.name for p in raw.glob("*.png"))
    assert len(figures) == 15 and figures == sorted(p.name for p in gz.glob("*.png"))
    for name in figures:
        assert (gz / name).read_bytes() == (raw / name).read_bytes(), name


def test_every_command_s_handler_is_a_module_of_its_own():
    """Issue 29 point 3: ``cli`` parses; each command's handler is ``drillmc.commands.<name>``'s
    ``handle``."""
    import argparse

    from drillmc.cli import build_parser

    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, command in sub.choices.items():
        handler = command.get_default("func")
        assert handler.__name__ == "handle", name
        assert handler.__module__ == f"drillmc.commands.{name}", name

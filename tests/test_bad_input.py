"""Every bad input: exit status 2, one line naming the setting, no output file left behind."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from drillmc.cli import main

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"

# (TOML text of the configuration file, extra command-line arguments, key the message names)
CASES = {
    "unknown section": ("[simulaton]\ndt = 0.005\n", [], "simulaton"),
    "unknown key": ("[simulation]\ndelta_t = 0.005\n", [], "simulation.delta_t"),
    "unknown parameter": ("[parameters]\nT_xx = 1.0\n", [], "parameters.T_xx"),
    "unknown --set section": ("", ["--set", "solver.dt=1"], "solver"),
    "unknown --set parameter": ("", ["--set", "parameters.Tcb1.std=0.2"], "parameters.Tcb1"),
    "wrong type": ('[simulation]\ndt = "fast"\n', [], "simulation.dt"),
    "wrong type in --set": ("", ["--set", "output.chunk_samples=1.5"], "output.chunk_samples"),
    "bool is not a number": ("[parameters]\nk = true\n", [], "parameters.k"),
    "missing std": (
        '[parameters]\nT_cb1 = { distribution = "truncnorm", mean = 3.0, support = [2.4, 3.6] }\n',
        [],
        "parameters.T_cb1.std",
    ),
    "missing distribution": (
        "[parameters]\nT_cb1 = { mean = 3.0, std = 0.1, support = [2.4, 3.6] }\n",
        [],
        "parameters.T_cb1.distribution",
    ),
    "unknown distribution": (
        '[parameters]\nT_cb1 = { distribution = "lognormal", mean = 3.0 }\n',
        [],
        "parameters.T_cb1.distribution",
    ),
    "std zero": ("", ["--set", "parameters.T_cb1.std=0"], "parameters.T_cb1.std"),
    "std negative": ("", ["--set", "parameters.t1.std=-1.5"], "parameters.t1.std"),
    "empty support": ("", ["--set", "parameters.T_cb2.support=[6.0, 4.0]"], "T_cb2.support"),
    "support not a pair": ("", ["--set", "parameters.T_cb2.support=[4.0]"], "T_cb2.support"),
    "paper misprint: mean outside support": (
        "",
        ["--set", "parameters.T_cb1.support=[2.4, 2.6]"],
        "parameters.T_cb1.support",
    ),
    "nan in --set": ("", ["--set", "simulation.t_end=nan"], "simulation.t_end"),
    "inf in a support": ("", ["--set", "parameters.t2.support=[56.0, inf]"], "t2.support"),
    "nan in TOML": ("[parameters]\nOmega = nan\n", [], "parameters.Omega"),
    "inf mean": ("", ["--set", "parameters.T_sb1.mean=inf"], "parameters.T_sb1.mean"),
    "J_b zero": ("", ["--set", "parameters.J_b=0"], "parameters.J_b"),
    "k negative": ("", ["--set", "parameters.k=-0.073"], "parameters.k"),
    "random J_b down to 0": (
        "",
        ["--set", 'parameters.J_b={distribution="uniform", support=[0.0, 0.1]}'],
        "parameters.J_b",
    ),
    "dt zero": ("", ["--set", "simulation.dt=0"], "simulation.dt"),
    "output_dt negative": ("", ["--set", "simulation.output_dt=-0.01"], "simulation.output_dt"),
    "t_end zero": ("", ["--set", "simulation.t_end=0"], "simulation.t_end"),
    "n_samples zero": ("", ["--samples", "0"], "simulation.n_samples"),
    "refine huge": ("", ["--set", "simulation.refine=1e19"], "simulation.refine"),
    "dt tiny": ("", ["--set", "simulation.dt=1e-300"], "simulation.dt"),
    "output_dt not a multiple": (
        "",
        ["--set", "simulation.output_dt=0.012"],
        "simulation.output_dt",
    ),
    "t_end not a multiple": ("", ["--set", "simulation.t_end=100.005"], "simulation.t_end"),
    "dt too large": (
        "",
        ["--set", "simulation.dt=0.2", "--set", "simulation.output_dt=0.2"],
        "simulation.dt",
    ),
    "T_cb above T_sb possible": (
        "",
        ["--set", "parameters.T_cb2.support=[4.0, 6.5]"],
        "parameters.T_cb2",
    ),
    "t1 after t2 possible": ("", ["--set", "parameters.t1.support=[24.0, 60.0]"], "parameters.t1"),
    "bad shape": ("", ["--set", "transition.shape=ramp"], "transition.shape"),
    "bad step_at": ("", ["--set", "transition.step_at=end"], "transition.step_at"),
    "bad dtype": ("", ["--set", "output.dtype=float16"], "output.dtype"),
    "set on a fixed parameter": ("", ["--set", "parameters.k.std=0.1"], "parameters.k.std"),
    "set without =": ("", ["--set", "simulation.dt"], "--set"),
    "not TOML": ("[simulation\n", [], "config"),
    "negative seed": ("", ["--seed", "-1"], "simulation.seed"),
    "threads zero": ("", ["--threads", "0"], "--threads"),
}


def _run(tmp_path: Path, toml: str, extra: list[str], capsys) -> tuple[int, str, Path]:
    config = tmp_path / "c.toml"
    config.write_text(toml)
    out = tmp_path / "out.h5"
    code = main(["run", str(config), "-o", str(out), "--samples", "4", "--quiet", *extra])
    return code, capsys.readouterr().err, out


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_bad_configuration(case, tmp_path, capsys):
    toml, extra, key = CASES[case]
    code, err, out = _run(tmp_path, toml, extra, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("drillmc: error: ")
    assert key in lines[0], lines[0]
    assert not out.exists()


def test_dt_too_large_names_the_largest_allowed(tmp_path, capsys):
    code, err, _ = _run(
        tmp_path, "", ["--set", "simulation.dt=0.2", "--set", "simulation.output_dt=0.2"], capsys
    )
    # growth rate over Table 1's supports: (0.9*(9.6 - 4.0) - 1e-4 - 0.03)/0.0318 = 157.5 1/s;
    # with the step cut in 16 near zero speed, dt <= 16/157.5 = 0.1016 s
    assert code == 2 and "157.5" in err and "0.1016" in err


def test_growth_rate_matches_model_md():
    import drillmc
    from drillmc.config import growth_rate_bound

    config = drillmc.load_config(PAPER)
    assert growth_rate_bound(config.parameters) == pytest.approx((0.9 * 5.6 - 0.0301) / 0.0318)
    means = drillmc.load_config(PAPER, deterministic=True)
    assert growth_rate_bound(means.parameters) == pytest.approx((0.9 * 3 - 0.0301) / 0.0318)


def test_t_end_before_or_inside_the_transition_is_allowed(tmp_path, capsys):
    for t_end in ("20.0", "50.0"):
        out = tmp_path / f"t{t_end}.h5"
        code = main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--samples",
                "3",
                "--quiet",
                "--set",
                f"simulation.t_end={t_end}",
            ]
        )
        assert code == 0 and out.exists()


CSV_CASES = {
    "unknown column": ("T_cb1,T_xx\n3.0,1.0\n", "T_xx"),
    "non-numeric": ("T_cb1,T_sb1\n3.0,abc\n", "abc"),
    "missing value": ("T_cb1,T_sb1\n3.0\n", "row 1"),
    "extra value": ("T_cb1,T_sb1\n3.0,6.0,7.0\n", "row 1"),
    "header only": ("T_cb1,T_sb1\n", "no rows"),
    "empty": ("", "empty"),
    "non-finite": ("T_cb1\nnan\n", "finite"),
    "duplicate column": ("T_cb1,T_cb1\n3.0,3.0\n", "twice"),
    "row with T_cb > T_sb": ("T_cb1,T_sb1\n3.0,6.0\n6.5,6.0\n", "row 2"),
}


@pytest.mark.parametrize("case", list(CSV_CASES), ids=list(CSV_CASES))
def test_bad_parameter_table(case, tmp_path, capsys):
    text, needle = CSV_CASES[case]
    table = tmp_path / "p.csv"
    table.write_text(text)
    out = tmp_path / "out.h5"
    code = main(["run", str(PAPER), "-o", str(out), "--parameters", str(table), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_table_and_samples_must_agree(tmp_path, capsys):
    table = tmp_path / "p.csv"
    table.write_text("T_cb1,T_sb1\n3.0,6.0\n3.1,6.1\n")
    out = tmp_path / "out.h5"
    code = main(["run", str(PAPER), "-o", str(out), "--parameters", str(table), "--samples", "5"])
    err = capsys.readouterr().err
    assert code == 2 and "simulation.n_samples" in err and "2 rows" in err
    assert not out.exists()


def test_existing_output_is_not_touched_without_force(tmp_path, capsys):
    out = tmp_path / "out.h5"
    out.write_bytes(b"precious")
    code = main(["run", str(PAPER), "-o", str(out), "--samples", "2", "--quiet"])
    assert code == 2 and "--force" in capsys.readouterr().err
    assert out.read_bytes() == b"precious"


@pytest.mark.parametrize("where", ["missing directory", "read-only file system", "a directory"])
def test_output_path_that_cannot_be_written(where, tmp_path, capsys):
    out = {
        "missing directory": tmp_path / "nowhere" / "out.h5",
        "read-only file system": Path("/proc/drillmc-test.h5"),  # refused even to root
        "a directory": tmp_path,
    }[where]
    code = main(["run", str(PAPER), "-o", str(out), "--samples", "2", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and ("cannot" in err or "GB free" in err), err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists() or out.is_dir()


def test_missing_config_file(tmp_path, capsys):
    code = main(["run", str(tmp_path / "none.toml"), "-o", str(tmp_path / "o.h5")])
    assert code == 2 and "does not exist" in capsys.readouterr().err


def test_no_traceback_from_the_console_script(tmp_path):
    out = tmp_path / "out.h5"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "drillmc",
            "run",
            str(PAPER),
            "-o",
            str(out),
            "--set",
            "parameters.T_cb1.support=[2.4, 2.6]",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "parameters.T_cb1.support" in proc.stderr
    assert not out.exists()

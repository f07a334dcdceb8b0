"""A measured top speed as the drive (issue 14, point 1): the kernel against the event-driven
reference under a varying drive, the fast path against the exact one, and the ``[drive]``
table's life in a configuration and a result file."""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import max_errors, reference_runs

import drillmc
from drillmc import kernel
from drillmc.cli import main
from drillmc.errors import ConfigError

RIG = Path(__file__).parent / "data" / "rig_175_window.csv"
# A rig-like string (issue 14's scale: J_b ~ 0.01, k ~ 0.3), stick-slip under the rig's drive.
RIG_LIKE = [
    "parameters.J_b=0.01",
    "parameters.k=0.3",
    "parameters.c_b=0.005",
    "parameters.gamma_b=0.5",
    'parameters.T_cb1={distribution="uniform", support=[1.2, 1.6]}',
    'parameters.T_sb1={distribution="uniform", support=[2.2, 2.8]}',
    "parameters.t1=40.0",
    "parameters.t2=50.0",
    "parameters.T_cb2=1.4",
    "parameters.T_sb2=2.5",
]


def _drive_csv(path: Path, t_end: float, step: float = 0.05) -> Path:
    """A drive that swings hard and reverses briefly: knots every ``step`` seconds."""
    t = np.arange(0.0, t_end + 2 * step, step)
    speed = 8.0 + 4.0 * np.sin(2 * np.pi * t / 1.7) + 1.5 * np.sin(2 * np.pi * t / 0.37)
    speed[(t > 3.0) & (t < 3.2)] = -6.0
    np.savetxt(path, np.c_[t, speed], delimiter=",", header="time,top_speed", comments="")
    return path


@pytest.fixture(scope="module")
def drive_file(tmp_path_factory) -> Path:
    return _drive_csv(tmp_path_factory.mktemp("drive") / "drive.csv", 30.0)


def _config(drive: Path, *extra: str, samples: int = 12) -> drillmc.Config:
    return drillmc.load_config(
        None,
        samples=samples,
        overrides=[
            f"drive.top_speed={drive}",
            "simulation.t_end=30.0",
            "parameters.t1.mean=40.0",
            "parameters.t1.support=[38.0, 42.0]",
            "parameters.t2.mean=60.0",
            *extra,
        ],
    )


@pytest.mark.parametrize(
    "extra",
    [
        (),
        ("parameters.c_b=0.003",),
        ("drive.initial_bit_speed=3.0", "drive.initial_twist=60.0"),
        ("drive.initial_bit_speed=-2.0",),
    ],
    ids=["at-rest", "low-damping", "starts-turning", "starts-backwards"],
)
def test_a_varying_drive_agrees_with_the_reference(drive_file, extra):
    config = _config(drive_file, *extra)
    P = drillmc.parameter_matrix(config)
    refs = reference_runs(config, P)
    err_w, err_T, S = max_errors(config, P, refs)
    assert err_w.max() < 5e-4 and err_T.max() < 1e-2
    n_stick = S[:, drillmc.SUMMARY_NAMES.index("n_stick")]
    assert np.array_equal(n_stick, [len(r["stick_times"]) for r in refs])
    assert n_stick.max() >= 2  # the drive makes the bit re-stick: the events are exercised


def test_the_fast_path_equals_the_exact_path_under_a_drive(drive_file):
    for dt, output_dt in ((0.01, 0.01), (0.001, 0.01)):  # knots inside steps; on step ends
        config = _config(
            drive_file, f"simulation.dt={dt}", f"simulation.output_dt={output_dt}", samples=70
        )
        P = drillmc.parameter_matrix(config)
        fast = kernel.integrate(config, P, "float64")
        exact = kernel.integrate(config, P, "float64", vector=False)
        for a, b in zip(fast, exact, strict=True):
            assert np.array_equal(a, b, equal_nan=True)


def test_a_constant_table_is_the_constant_drive(tmp_path):
    flat = tmp_path / "flat.csv"
    t = np.linspace(0.0, 30.0, 7)
    np.savetxt(
        flat, np.c_[t, np.full_like(t, 20.0)], delimiter=",", header="time,top_speed", comments=""
    )
    constant = drillmc.load_config(None, samples=40, overrides=["simulation.t_end=30.0"])
    driven = drillmc.load_config(
        None, samples=40, overrides=["simulation.t_end=30.0", f"drive.top_speed={flat}"]
    )
    P = drillmc.parameter_matrix(constant)
    a = kernel.integrate(constant, P, "float64")
    b = kernel.integrate(driven, P, "float64")
    assert np.allclose(a[0], b[0], rtol=0, atol=1e-9) and np.allclose(a[1], b[1], atol=1e-9)
    assert np.allclose(a[2], b[2], rtol=1e-9, atol=1e-9)


def test_the_rig_s_drive_runs_from_the_cli_and_is_stored(tmp_path):
    out = tmp_path / "rig.h5"
    config_file = tmp_path / "c.toml"
    config_file.write_text("")
    args = [
        "run",
        str(config_file),
        "-o",
        str(out),
        "--samples",
        "16",
        "--quiet",
        "--set",
        f"drive.top_speed={RIG}",
        "--set",
        "drive.start=37.0",
        "--set",
        "simulation.t_end=4.0",
        "--set",
        "simulation.dt=0.001",
        "--set",
        "simulation.output_dt=0.001",
    ] + [a for o in RIG_LIKE for a in ("--set", o)]
    assert main(args) == 0
    with h5py.File(out) as f:
        knots = f["drive/time"][:]
        assert knots[0] <= 0.0 and knots[-1] >= 4.0
        assert np.array_equal(knots[1:4], np.arange(1, 4) * 0.001)  # snapped onto the grid
        rig = np.genfromtxt(RIG, delimiter=",", names=True)
        at = np.flatnonzero(np.isclose(rig["time"], 37.0))[0]
        assert f["drive/top_speed"][np.flatnonzero(knots == 0.0)[0]] == rig["top_speed"][at]
    with drillmc.open_result(out) as result:
        assert result.config.drive is not None and result.config.drive.start == 37.0
        assert result.config.drive.file == str(RIG.resolve())


def test_a_result_never_reads_its_drive_again(tmp_path, drive_file, capsys):
    local = tmp_path / "drive.csv"
    local.write_bytes(drive_file.read_bytes())
    out = tmp_path / "d.h5"
    config_file = tmp_path / "c.toml"
    config_file.write_text(f'[drive]\ntop_speed = "{local}"\n[simulation]\nt_end = 30.0\n')
    assert main(["run", str(config_file), "-o", str(out), "--samples", "8", "--quiet"]) == 0
    with h5py.File(out) as f:
        stored = f["drive/top_speed"][:]
    local.unlink()
    os.mkfifo(local)  # a reader that opened it would block
    assert main(["info", str(out)]) == 0
    assert "parameters.Omega is ignored" in capsys.readouterr().out
    assert main(["verify", str(out), "--quiet"]) == 0
    assert main(["post", str(out)]) == 0
    local.unlink()
    changed = np.genfromtxt(drive_file, delimiter=",", names=True)
    np.savetxt(
        local,
        np.c_[changed["time"], changed["top_speed"] + 1.0],
        delimiter=",",
        header="time,top_speed",
        comments="",
    )
    assert main(["run", str(config_file), "-o", str(out), "--samples", "8", "--resume"]) == 2
    assert "drive read from" in capsys.readouterr().err
    with h5py.File(out) as f:
        assert np.array_equal(f["drive/top_speed"][:], stored)


@pytest.mark.parametrize(
    ("overrides", "key", "message"),
    [
        (["drive.top_speed=/nonexistent/drive.csv"], "drive.top_speed", "does not exist"),
        (["drive.top_speed=RIG", "simulation.t_end=10.0"], "drive.top_speed", "covers 36.5"),
        (
            ["drive.top_speed=RIG", "drive.start=37.0", "drive.speed_unit=rps"],
            "drive.speed_unit",
            "rps",
        ),
        (["drive.top_speed=RIG", 'drive.columns={time="t"}'], "drive.columns", "'t'"),
        (["drive.top_speed=RIG", 'drive.columns={speed="t"}'], "drive.columns", "signal"),
        (["drive.top_speed=3.0"], "drive.top_speed", "path"),
        (['drive.initial_twist="a"'], "drive.initial_twist", ""),
        (["drive.top_speed=RIG", "drive.start=40.0"], "drive.top_speed", "40 .. 140"),
    ],
)
def test_a_bad_drive_is_refused_naming_its_setting(overrides, key, message):
    overrides = [o.replace("RIG", str(RIG)) for o in overrides]
    with pytest.raises(ConfigError) as caught:
        drillmc.load_config(None, overrides=overrides)
    assert caught.value.key == key and message in caught.value.message


def test_a_drive_that_is_not_a_regular_file_is_refused_unread(tmp_path):
    fifo = tmp_path / "drive.csv"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file"):
        drillmc.load_config(None, overrides=[f"drive.top_speed={fifo}"])


def test_a_tampered_drive_is_refused(tmp_path, drive_file, capsys):
    out = tmp_path / "d.h5"
    config_file = tmp_path / "c.toml"
    config_file.write_text(f'[drive]\ntop_speed = "{drive_file}"\n[simulation]\nt_end = 30.0\n')
    assert main(["run", str(config_file), "-o", str(out), "--samples", "8", "--quiet"]) == 0
    assert main(["post", str(out), "--quiet"]) == 0
    with h5py.File(out, "r+") as f:
        f["drive/top_speed"][3] += 1.0
    for command in (["info", str(out)], ["verify", str(out), "--quiet"]):
        assert main(command) == 2
        assert "/drive/top_speed does not match its CRC32" in capsys.readouterr().err

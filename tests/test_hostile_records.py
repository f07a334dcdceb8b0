"""Issue 19's records and paths (points 3, 4, 5, 11, 13, 14, 15): one rule for a relative path,
every file read once and its digest stored; a drive the grid snap would merge refused before
anything is written; broken ``.mat`` files, bad CSV lines, byte-order marks and huge values
refused (or read) in one line; a record's memory counted before it is read."""

from __future__ import annotations

import hashlib
import os
import tomllib
import tracemalloc
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.io

import drillmc
from drillmc import calibration, resources
from drillmc.cli import main
from drillmc.errors import ConfigError
from drillmc.measurement import read_measurement

RIG = Path(__file__).parent / "data" / "rig_175_window.csv"
#: A small summary-only configuration (the issue's ``C``).
SMALL = "[simulation]\nt_end = 2.0\nn_samples = 4\n[output]\ntrajectories = false\n"


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _drive(path: Path, speed: float, t_end: float = 3.0) -> Path:
    t = np.linspace(0.0, t_end, 7)
    np.savetxt(
        path, np.c_[t, np.full_like(t, speed)], delimiter=",", header="time,top_speed", comments=""
    )
    return path


def _stored(out: Path) -> tuple[dict, h5py.File]:
    f = h5py.File(out, "r")
    return tomllib.loads(str(f.attrs["config"])), f


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drillmc: error: "), err
    return lines[0]


@pytest.fixture
def lab(tmp_path, monkeypatch) -> Path:
    """The working directory holds ``d/C.toml``, and files of the same names here and in
    ``d/`` that differ."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "C.toml").write_text(SMALL)
    (tmp_path / "p.csv").write_text("T_cb1,T_sb1\n3.0,6.0\n3.1,6.1\n")
    (tmp_path / "d" / "p.csv").write_text("T_cb1,T_sb1\n2.5,5.0\n2.6,5.1\n")
    _drive(tmp_path / "drive.csv", 20.0)
    _drive(tmp_path / "d" / "drive.csv", 10.0)
    return tmp_path


# --------------------------------------------------------------------------------------------
# 3. One rule for relative paths; each file read once, its resolved path and digest stored


def test_parameters_given_on_the_command_line_are_the_working_directory_s(lab, capsys):
    assert main(["run", "d/C.toml", "-o", "x.h5", "--parameters", "p.csv", "--quiet"]) == 0
    raw, f = _stored(lab / "x.h5")
    with f:
        assert f["parameters/T_cb1"][:].tolist() == [3.0, 3.1]  # ./p.csv, not d/p.csv
        assert f["parameters/T_sb1"][:].tolist() == [6.0, 6.1]
    for name in ("T_cb1", "T_sb1"):
        assert raw["parameters"][name] == {
            "distribution": "table",
            "file": str(lab / "p.csv"),
            "sha256": _sha(lab / "p.csv"),
        }


@pytest.mark.parametrize(
    ("written", "given", "used"),
    [
        # [drive] top_speed: written in the file, or given with --set
        ('[drive]\ntop_speed = "drive.csv"\n', [], "d/drive.csv"),
        ("", ["--set", "drive.top_speed=drive.csv"], "drive.csv"),
        # a tabulated parameter's file: written in the file, given with --set whole or in part
        (
            '[parameters]\nT_cb1 = { distribution = "table", file = "p.csv" }\n'
            'T_sb1 = { distribution = "table", file = "p.csv" }\n',
            [],
            "d/p.csv",
        ),
        (
            "",
            [
                "--set",
                'parameters.T_cb1={distribution="table", file="p.csv"}',
                "--set",
                'parameters.T_sb1={distribution="table", file="p.csv"}',
            ],
            "p.csv",
        ),
        (
            '[parameters]\nT_cb1 = { distribution = "table", file = "p.csv" }\n'
            'T_sb1 = { distribution = "table", file = "p.csv" }\n',
            ["--set", "parameters.T_cb1.file=p.csv", "--set", "parameters.T_sb1.file=p.csv"],
            "p.csv",
        ),
    ],
)
def test_every_path_follows_the_one_rule(lab, written, given, used, capsys):
    (lab / "d" / "E.toml").write_text(SMALL + written)
    code = main(["run", "d/E.toml", "-o", "x.h5", "--quiet", *given])
    assert code == 0, capsys.readouterr().err
    raw, f = _stored(lab / "x.h5")
    expected = lab / used
    with f:
        if "drive" in used:
            assert raw["drive"]["top_speed"] == str(expected)
            assert raw["drive"]["sha256"] == _sha(expected)
            speed = 20.0 if used == "drive.csv" else 10.0
            assert np.all(f["drive/top_speed"][:] == speed)
        else:
            assert raw["parameters"]["T_cb1"]["file"] == str(expected)
            assert raw["parameters"]["T_cb1"]["sha256"] == _sha(expected)
            first = 3.0 if used == "p.csv" else 2.5
            assert f["parameters/T_cb1"][:].tolist() == [first, first + 0.1]


def test_each_file_is_opened_once(lab, monkeypatch):
    opened: list[str] = []
    real_open = os.open

    def counting_open(path, *args, **kwargs):
        opened.append(os.path.realpath(path))
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(os, "open", counting_open)
    config = drillmc.load_config(
        "d/C.toml", parameter_table="p.csv", overrides=["drive.top_speed=drive.csv"]
    )
    assert opened.count(str(lab / "p.csv")) == 1
    assert opened.count(str(lab / "drive.csv")) == 1
    assert config.drive.file == str(lab / "drive.csv")
    assert config.drive.digest == _sha(lab / "drive.csv")


def test_a_path_is_stored_resolved(lab):
    (lab / "link.csv").symlink_to(lab / "d" / "drive.csv")
    config = drillmc.load_config("d/C.toml", overrides=["drive.top_speed=link.csv"])
    assert config.drive.file == str(lab / "d" / "drive.csv")


def test_a_changed_file_is_refused_by_its_stored_digest(lab, capsys):
    assert (
        main(["run", "d/C.toml", "-o", "x.h5", "--quiet", "--set", "drive.top_speed=drive.csv"])
        == 0
    )
    with h5py.File(lab / "x.h5") as f:
        (lab / "again.toml").write_text(str(f.attrs["config"]))
    assert main(["run", "again.toml", "-o", "y.h5", "--quiet"]) == 0  # the same record: as given
    _drive(lab / "drive.csv", 21.0)
    assert main(["run", "again.toml", "-o", "z.h5", "--quiet"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "drive.sha256" in line and "changed" in line
    assert not (lab / "z.h5").exists()


def test_a_calibration_names_its_record_by_its_resolved_path_and_digest(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "rig.csv").write_bytes(RIG.read_bytes())
    record = read_measurement("rig.csv")
    assert record.path == str(tmp_path / "rig.csv") and record.digest == _sha(RIG)
    prob = calibration.problem(record, (37.0, 38.0))
    assert prob.config.drive.file == str(tmp_path / "rig.csv")
    assert prob.config.drive.digest == _sha(RIG)


# --------------------------------------------------------------------------------------------
# 4. Everything stored is checked before the run; no result its own reader refuses


def _snapping(path: Path) -> Path:
    """A drive with knots 1e-13 s apart, within the grid snap of dt = 0.01 s."""
    t = [0.0, 0.01, 0.02, 0.0200000000001, 3.0]
    if path.suffix == ".mat":
        scipy.io.savemat(path, {"time": np.array(t), "top_speed": np.full(len(t), 20.0)})
    else:
        path.write_text("time,top_speed\n" + "".join(f"{x!r},20.0\n" for x in t))
    return path


@pytest.mark.parametrize("suffix", [".csv", ".mat"])
def test_knots_the_snap_would_merge_are_refused_before_the_run(tmp_path, suffix, capsys):
    config = tmp_path / "C.toml"
    config.write_text(SMALL)
    out = tmp_path / "s.h5"
    assert main(["run", str(config), "-o", str(out), "--quiet"]) == 0
    before = _sha(out)
    drive = _snapping(tmp_path / f"drive{suffix}")
    code = main(
        [
            "run",
            str(config),
            "-o",
            str(out),
            "--force",
            "--quiet",
            "--set",
            f"drive.top_speed={drive}",
        ]
    )
    line = _one_line(capsys.readouterr().err)
    assert code == 2 and "drive.top_speed" in line and "one step boundary" in line
    assert "0.02 and 0.0200000000001 s" in line
    assert _sha(out) == before  # the complete result is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["C.toml", "s.h5", drive.name])


def test_a_path_that_cannot_be_stored_is_refused_before_the_run(tmp_path, capsys):
    config = tmp_path / "C.toml"
    config.write_text(SMALL)
    name = os.fsencode(tmp_path) + b"/\xff.csv"  # not UTF-8: the stored TOML could not hold it
    with open(name, "wb") as handle:
        handle.write(b"time,top_speed\n0,20\n1,20\n3,20\n")
    out = tmp_path / "u.h5"
    code = main(
        [
            "run",
            str(config),
            "-o",
            str(out),
            "--quiet",
            "--set",
            "drive.top_speed=" + os.fsdecode(name),
        ]
    )
    line = _one_line(capsys.readouterr().err)
    assert code == 2 and "drive.top_speed" in line and "UTF-8" in line
    assert sorted(os.listdir(tmp_path)) == sorted(["C.toml", os.fsdecode(b"\xff.csv")])


def test_a_configuration_read_from_files_reads_back_as_itself(lab):
    config = drillmc.load_config(
        "d/C.toml", parameter_table="p.csv", overrides=["drive.top_speed=drive.csv"]
    )
    from drillmc.config import config_from_dict  # noqa: PLC0415

    back = config_from_dict(
        tomllib.loads(config.to_toml()),
        table_values={
            n: drillmc.parameter_matrix(config)[:, j]
            for j, n in enumerate(drillmc.PARAMETER_NAMES)
        },
        drive_values=config.drive_values,
    )
    assert back == config


# --------------------------------------------------------------------------------------------
# 5. A .mat file that is not one, is empty, or has a corrupt compressed block


def _mat(path: Path, kind: str) -> Path:
    if kind == "not one":
        path.write_text("hi\n")
    elif kind == "empty":
        path.write_bytes(b"")
    else:
        t = np.arange(0.0, 3.0, 0.001)
        signals = {
            "time": t,
            "top_speed": np.full_like(t, 20.0),
            "bit_speed": np.sin(t),
            "torque_on_bit": np.cos(t),
        }
        scipy.io.savemat(path, signals, do_compression=True)
        data = bytearray(path.read_bytes())
        for i in range(400, len(data) - 16):  # every compressed block after the first's start
            data[i] ^= 0x5A
        path.write_bytes(bytes(data))
    return path


@pytest.mark.parametrize("kind", ["not one", "empty", "corrupt"])
@pytest.mark.parametrize("command", ["calibrate", "drive"])
def test_a_broken_mat_file_is_one_line(tmp_path, kind, command, capsys):
    record = _mat(tmp_path / "x.mat", kind)
    out = tmp_path / "out.h5"
    if command == "calibrate":
        args = ["calibrate", str(record), "-o", str(out), "--window", "0", "1", "--quiet"]
        key = "DATA"
    else:
        (tmp_path / "C.toml").write_text(SMALL)
        args = [
            "run",
            str(tmp_path / "C.toml"),
            "-o",
            str(out),
            "--quiet",
            "--set",
            f"drive.top_speed={record}",
        ]
        key = "drive.top_speed"
    assert main(args) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"error: {key}: " in line and "x.mat" in line
    assert ("empty" if kind == "empty" else "not a readable MATLAB file") in line
    assert not out.exists() and not list(tmp_path.glob("out.h5*"))


# --------------------------------------------------------------------------------------------
# 11. A record's memory counted before it is read, and read without needless copies


def _long_drive(path: Path, rows: int) -> Path:
    t = np.arange(rows) * 1e-3
    with path.open("w") as handle:
        handle.write("time,top_speed\n")
        np.savetxt(handle, np.c_[t, 20.0 + np.sin(t)], delimiter=",", fmt="%.6f")
    return path


def test_a_record_too_large_for_memory_is_refused_before_it_is_parsed(tmp_path, monkeypatch):
    drive = _long_drive(tmp_path / "long.csv", 20_000)
    size = drive.stat().st_size
    # room for the file's bytes, not for the values parsed from them
    monkeypatch.setattr(
        resources,
        "_limits",
        lambda: [(resources.DATA_MARGIN_BYTES + 2 * size, "the physical memory")],
    )
    parsed = []
    monkeypatch.setattr(np, "loadtxt", lambda *a, **k: parsed.append(1))  # must not be reached
    overrides = [f"drive.top_speed={drive}", "simulation.t_end=10.0"]  # it covers 20 s
    with pytest.raises(ConfigError) as info:
        drillmc.load_config(None, overrides=overrides)
    assert info.value.key == "drive.top_speed" and not parsed
    assert "reading" in info.value.message and "long.csv" in info.value.message
    assert "up to 40,002 values parsed" in info.value.message  # 2 columns of 20,001 lines
    assert "physical memory" in info.value.message
    # with less room than the bytes need, the file is not even read
    from drillmc import datafile  # noqa: PLC0415  (new in issue 19: imported where needed)

    read = []
    monkeypatch.setattr(datafile, "open", lambda *a, **k: read.append(1), raising=False)
    limit = resources.DATA_MARGIN_BYTES
    monkeypatch.setattr(resources, "_limits", lambda: [(limit, "the cgroup")])
    with pytest.raises(ConfigError) as info:
        drillmc.load_config(None, overrides=overrides)
    assert info.value.key == "drive.top_speed" and "values" not in info.value.message
    assert "cgroup" in info.value.message and not read


def test_a_record_is_read_within_what_is_counted(tmp_path):
    rows = 300_000
    drive = _long_drive(tmp_path / "long.csv", rows)
    counted = drive.stat().st_size + resources.VALUE_BYTES * 2 * rows
    tracemalloc.start()
    try:
        config = drillmc.load_config(
            None, overrides=[f"drive.top_speed={drive}", "simulation.t_end=100.0"]
        )
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(config.drive.time) == 100_001
    assert peak <= counted, (peak, counted)  # 0.6.0's genfromtxt: 15 times the file, 93 MB


def test_a_run_counts_its_drive_s_knots(tmp_path):
    drive = _long_drive(tmp_path / "long.csv", 200_001)
    config = drillmc.load_config(
        None, overrides=[f"drive.top_speed={drive}", "simulation.t_end=200.0"]
    )
    needed = resources.memory_needed(config, in_memory=False)
    assert needed["drive.top_speed"] == resources.DRIVE_COPIES * 16 * 200_001
    assert (
        resources.memory_needed(drillmc.load_config(None), in_memory=False)["drive.top_speed"] == 0
    )


# --------------------------------------------------------------------------------------------
# 13-15. Bad CSV lines, a byte-order mark, huge values: one line naming the first bad line


def _rig_variant(path: Path, edit) -> Path:
    lines = RIG.read_text().splitlines(keepends=True)
    path.write_text("".join(edit(lines)))
    return path


CSV_CASES = {
    "a comment first": (lambda lines: ["# rig record, 175 rpm\n", *lines], "line 1 is a comment"),
    "decimal commas": (
        lambda lines: [lines[0]] + [x.replace(".", ",") for x in lines[1:]],
        "line 2 (row 1) has 10 values, but the header (line 1) names 5; a decimal comma",
    ),
    "a bad value far down": (
        lambda lines: [*lines[:5001], "41.5,1.0,x,2.0,550.0\n"],
        "line 5002 (row 5001), column 'bit_speed': 'x' is not a number",
    ),
    "a short line": (
        lambda lines: [*lines[:40], "36.539,5.0\n", *lines[41:]],
        "line 41 (row 40) has 2 values, but the header (line 1) names 5",
    ),
    "no header": (lambda lines: lines[1:], "line 1 holds numbers"),
}


@pytest.mark.parametrize("case", list(CSV_CASES))
def test_a_bad_csv_line_is_named_in_one_line(tmp_path, case, capsys):
    edit, words = CSV_CASES[case]
    record = _rig_variant(tmp_path / "rig.csv", edit)
    out = tmp_path / "fit.h5"
    code = main(["calibrate", str(record), "-o", str(out), "--window", "37", "38", "--quiet"])
    line = _one_line(capsys.readouterr().err)
    assert code == 2 and words in line and "error: DATA: " in line, line
    assert not out.exists()
    (tmp_path / "C.toml").write_text(SMALL)  # the same file as a drive: the same words
    with pytest.raises(ConfigError) as info:
        drillmc.load_config(
            tmp_path / "C.toml", overrides=[f"drive.top_speed={record}", "drive.start=37.0"]
        )
    assert info.value.key == "drive.top_speed" and words in info.value.message


def test_a_byte_order_mark_is_stripped(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bom = b"\xef\xbb\xbf"
    (tmp_path / "rig.csv").write_bytes(bom + RIG.read_bytes())
    plain = read_measurement(RIG)
    marked = read_measurement("rig.csv")
    for signal in ("time", "top_speed", "bit_speed", "torque_on_bit"):
        assert np.array_equal(getattr(marked, signal), getattr(plain, signal))
    (tmp_path / "p.csv").write_bytes(bom + b"T_cb1,T_sb1\r\n3.0,6.0\r\n3.1,6.1\r\n")
    (tmp_path / "C.toml").write_bytes(
        bom + SMALL.encode() + b'[drive]\ntop_speed = "rig.csv"\nstart = 37.0\n'
    )
    config = drillmc.load_config("C.toml", parameter_table="p.csv")
    assert config.parameters["T_cb1"].values.tolist() == [3.0, 3.1]
    assert config.drive.top_speed[0] == plain.top_speed[500]


@pytest.mark.parametrize("signal", ["time", "top_speed", "bit_speed", "torque_on_bit"])
def test_huge_values_are_refused_without_warnings_naming_the_line(tmp_path, signal, capsys):
    j = ("time", "top_speed", "bit_speed", "torque_on_bit").index(signal)

    def edit(lines):
        cells = lines[3].rstrip("\n").split(",")
        cells[j] = "-1e308" if signal == "time" else "1e308"
        return [*lines[:3], ",".join(cells) + "\n", *lines[4:]]

    record = _rig_variant(tmp_path / "rig.csv", edit)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning fails the test
        with pytest.raises(ConfigError) as info:
            read_measurement(record, speed_unit="rpm")
        assert info.value.key == "DATA"  # no --columns was given
        assert f"line 4 (row 3), {signal}: " in info.value.message
        assert "out of range" in info.value.message and "1e+12" in info.value.message
        code = main(
            [
                "calibrate",
                str(record),
                "-o",
                str(tmp_path / "f.h5"),
                "--window",
                "37",
                "38",
                "--quiet",
            ]
        )
    line = _one_line(capsys.readouterr().err)
    assert code == 2 and "error: DATA: " in line and "line 4 (row 3)" in line


def test_content_errors_are_keyed_by_the_file_and_names_by_columns(tmp_path):
    record = _rig_variant(
        tmp_path / "rig.csv", lambda lines: [*lines[:3], lines[2], *lines[4:]]
    )  # time repeats
    with pytest.raises(ConfigError) as info:
        read_measurement(record)
    assert info.value.key == "DATA" and "line 4 (row 3)" in info.value.message
    assert "not after" in info.value.message
    with pytest.raises(ConfigError) as info:  # a name --columns gave that the file lacks
        read_measurement(RIG, columns={"bit_speed": "w"})
    assert info.value.key == "columns" and "'w'" in info.value.message
    with pytest.raises(ConfigError) as info:  # a signal the file lacks, no --columns given
        read_measurement(
            _rig_variant(
                tmp_path / "three.csv",
                lambda lines: [",".join(x.split(",")[:3]) + "\n" for x in lines],
            )
        )
    assert info.value.key == "DATA" and "torque_on_bit" in info.value.message
    drive = tmp_path / "drive.csv"
    drive.write_text("time,top_speed\n0,20\n1,inf\n3,20\n")
    with pytest.raises(ConfigError) as info:
        drillmc.load_config(None, overrides=[f"drive.top_speed={drive}"])
    assert info.value.key == "drive.top_speed" and "line 3 (row 2)" in info.value.message
    assert "not a finite number" in info.value.message


def test_a_table_of_one_column_and_the_slow_path_agree(tmp_path):
    """Lines numpy refuses but the rule allows (spaces on an empty line, CRLF) are read line
    by line, to the same values."""
    table = tmp_path / "p.csv"
    table.write_bytes(b"T_cb1\r\n3.0\r\n   \r\n3.1\r\n\r\n")
    assert drillmc.load_config(None, parameter_table=table).parameters[
        "T_cb1"
    ].values.tolist() == [3.0, 3.1]
    from drillmc import datafile  # noqa: PLC0415  (new in issue 19: imported where needed)

    file = datafile.read(table, "--parameters", "a CSV file")
    parsed = datafile.read_csv(file, "--parameters", "parameter names")
    assert parsed.where(1) == f"{str(table)!r} line 4 (row 2)"

"""Hostile input to the configuration: each is one ConfigError naming the setting, never a
traceback or a hang (deep nesting, files that are not regular files, tables read again, chunks
too large, values too long or too large to print)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import tomllib
from pathlib import Path

import numpy as np
import pytest
from waiting import DEADLINE

import drillmc
from drillmc.cli import main
from drillmc.config import (
    MAX_CHUNK_BYTES,
    PARAMETER_NAMES,
    Tabulated,
    config_from_dict,
)
from drillmc.errors import ConfigError

DEEP = 400
DEEP_TABLE = "{b = " * DEEP + "1" + "}" * DEEP
# as deep as tomllib reads from a fresh stack (a new thread's): what drillmc does after must cope
DEEP_ARRAY = "[" * 450 + "1" + "]" * 450
#: How long a call is waited for [s]: far beyond what it takes on a slow, loaded box; a
#: regression that opens a FIFO blocks forever, and fails the test after this.
TIMEOUT = DEADLINE


def _within(timeout: float, call, fifo: Path | None = None):
    """``call()`` in a thread that must finish within ``timeout`` seconds; its exception (or
    result) is returned. A FIFO left blocking the thread is opened for writing to release it."""
    outcome: dict[str, object] = {}

    def target() -> None:
        try:
            outcome["value"] = call()
        except BaseException as exc:  # noqa: BLE001  (handed to the test)
            outcome["error"] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(timeout)
    if thread.is_alive():
        if fifo is not None:  # release the blocked open(): the reader sees end of file
            fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
            os.close(fd)
            thread.join(5)
        pytest.fail(f"still running after {timeout} s (blocked on a FIFO?)")
    return outcome.get("error", outcome.get("value"))


# --------------------------------------------------------------------------------------------
# 1. Deep nesting


def test_deeply_nested_toml_file(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text(f"a = {DEEP_TABLE}\n")
    with pytest.raises(ConfigError) as info:
        drillmc.load_config(path)
    assert info.value.key == "config" and "deep" in info.value.message


def test_deeply_nested_set_value():
    with pytest.raises(ConfigError) as info:
        drillmc.load_config(None, overrides=[f"parameters.T_cb1={DEEP_TABLE}"])
    assert info.value.key == "overrides" and "parameters.T_cb1" in info.value.message


def test_deep_array_in_a_file_that_tomllib_reads(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text(f"[simulation]\nt_end = {DEEP_ARRAY}\n")
    # the reader copes; what drillmc does after must too
    assert isinstance(_within(TIMEOUT, lambda: tomllib.loads(path.read_text())), dict)
    error = _within(TIMEOUT, lambda: drillmc.load_config(path))
    assert isinstance(error, ConfigError) and error.key == "simulation.t_end", error


@pytest.mark.parametrize("key", ["parameters.T_cb1.support", "transition.shape", "parameters.k"])
def test_deep_array_in_a_set_value(key):
    error = _within(TIMEOUT, lambda: drillmc.load_config(None, overrides=[f"{key}={DEEP_ARRAY}"]))
    assert isinstance(error, ConfigError), error
    assert key in str(error) and len(str(error)) < 400


def test_deep_dictionary_given_to_config_from_dict():
    value: object = 1.0
    for _ in range(5000):
        value = [value]
    with pytest.raises(ConfigError) as info:
        config_from_dict({"simulation": {"t_end": value}})
    assert info.value.key == "simulation.t_end"


def test_deep_toml_from_the_command_line(tmp_path, capsys):
    deep, empty = tmp_path / "deep.toml", tmp_path / "empty.toml"
    deep.write_text(f"a = {DEEP_TABLE}\n")
    empty.write_text("")
    for args in ([str(deep)], [str(empty), "--set", f"parameters.T_cb1={DEEP_TABLE}"]):
        code = main(["run", *args, "-o", str(tmp_path / "o.h5"), "--quiet"])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1, err


# --------------------------------------------------------------------------------------------
# 2. Paths that are not regular files


# Each way of naming each kind of path, tried in a child process (a regression that blocks on a
# FIFO or reads /dev/zero for ever must fail the test, not hang it or take the machine's memory):
# in a thread each, waited for up to TIMEOUT (a blocked one is reported "still running"), under
# an address-space limit that turns reading /dev/zero into a MemoryError.
CHILD = r"""
import json, os, resource, socket, sys, threading, tomllib
from pathlib import Path

import drillmc
from drillmc.config import config_from_dict, read_parameter_table

tmp, timeout = Path(sys.argv[1]), float(sys.argv[2])
kb = int(next(l.split()[1] for l in open("/proc/self/status") if l.startswith("VmSize:")))
soft, hard = resource.getrlimit(resource.RLIMIT_AS)
limit = kb * 1024 + 2 * 2**30
if hard == resource.RLIM_INFINITY or hard > limit:
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
os.mkfifo(tmp / "fifo")
(tmp / "dir").mkdir()
server = socket.socket(socket.AF_UNIX)
server.bind(str(tmp / "sock"))
paths = {"fifo": tmp / "fifo", "dev-zero": Path("/dev/zero"), "directory": tmp / "dir",
         "socket": tmp / "sock"}
ways = {
    "config": lambda p: drillmc.load_config(p),
    "parameter_table": lambda p: drillmc.load_config(None, parameter_table=p),
    "read_parameter_table": lambda p: read_parameter_table(p),
    "parameters.T_cb1": lambda p: config_from_dict(tomllib.loads(
        f'parameters.T_cb1 = {{distribution = "table", file = "{p}"}}')),
}
results = {}
for kind, path in paths.items():
    for way, call in ways.items():
        outcome = {}
        def target():
            try:
                call(path)
                outcome["type"] = "no error"
            except BaseException as exc:
                outcome.update(type=type(exc).__name__, key=getattr(exc, "key", None),
                               message=str(exc))
        thread = threading.Thread(target=target, daemon=True)
        thread.start()
        thread.join(timeout)
        outcome.setdefault("type", "still running")
        results[f"{kind} {way}"] = outcome
print(json.dumps(results), flush=True)
os._exit(0)  # without waiting for a thread left blocked
"""

KINDS = {
    "fifo": "a FIFO",
    "dev-zero": "a character device",
    "directory": "a directory",
    "socket": "a socket",
}
WAYS = {  # how the path is given: the key the message names, what it asks for instead
    "config": ("config", "a TOML file"),
    "parameter_table": ("parameter_table", "a CSV file"),
    "read_parameter_table": ("parameter_table", "a CSV file"),
    "parameters.T_cb1": ("parameters.T_cb1.file", "a CSV file"),
}


@pytest.fixture(scope="module")
def not_regular(tmp_path_factory) -> dict[str, dict]:
    tmp = tmp_path_factory.mktemp("irregular")
    try:
        proc = subprocess.run(
            [sys.executable, "-c", CHILD, str(tmp), str(TIMEOUT)],
            capture_output=True,
            text=True,
            timeout=(len(KINDS) * len(WAYS) + 1) * TIMEOUT,
            check=False,
        )
    except subprocess.TimeoutExpired:
        pytest.fail("the child trying paths that are not regular files did not finish")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.mark.parametrize("way", list(WAYS))
@pytest.mark.parametrize("kind", list(KINDS))
def test_path_that_is_not_a_regular_file(not_regular, kind, way):
    outcome = not_regular[f"{kind} {way}"]
    assert outcome["type"] == "ConfigError", outcome
    key, instead = WAYS[way]
    assert outcome["key"] == key
    assert f"is not a regular file ({KINDS[kind]}); give {instead}" in outcome["message"]


def test_fifo_from_the_command_line(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    paper = str(Path(__file__).parents[1] / "configs" / "paper_step.toml")
    for args in ([str(fifo)], [paper, "--parameters", str(fifo)]):
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "drillmc", "run", *args, "-o", str(tmp_path / "o.h5")],
                capture_output=True,
                text=True,
                timeout=DEADLINE,
                check=False,
            )
        except subprocess.TimeoutExpired:
            pytest.fail(f"drillmc run {' '.join(args)} still running after {DEADLINE:.0f} s")
        assert proc.returncode == 2 and "FIFO" in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_a_symbolic_link_to_a_regular_file_is_read(tmp_path):
    table = tmp_path / "p.csv"
    table.write_text("T_cb1,T_sb1\n3.0,6.0\n3.1,6.1\n")
    link = tmp_path / "link.csv"
    link.symlink_to(table)
    config = drillmc.load_config(None, parameter_table=link)
    assert config.n_samples == 2
    assert np.array_equal(config.parameters["T_cb1"].values, [3.0, 3.1])


def test_oversized_config_file(tmp_path):
    path = tmp_path / "big.toml"
    with path.open("wb") as f:  # sparse: no disk used
        f.truncate(2**24 + 10)
    with pytest.raises(ConfigError) as info:
        drillmc.load_config(path)
    assert info.value.key == "config" and "larger than" in info.value.message


# --------------------------------------------------------------------------------------------
# 3. Tabulated parameters read once


def _tabulated(tmp_path: Path) -> tuple[drillmc.Config, Path]:
    table = tmp_path / "p.csv"
    rows = [(3.0 + 0.01 * i, 6.0 + 0.02 * i, 30.0 + 0.1 * i) for i in range(7)]
    table.write_text("T_cb1,T_sb1,t1\n" + "".join(f"{a},{b},{c}\n" for a, b, c in rows))
    return drillmc.load_config(None, parameter_table=table), table


def _stored(config: drillmc.Config) -> dict[str, np.ndarray]:
    """What a result file holds under /parameters: every parameter, one value per sample."""
    P = drillmc.parameter_matrix(config)
    return {name: P[:, j].copy() for j, name in enumerate(PARAMETER_NAMES)}


def test_stored_configuration_is_read_back_without_its_table(tmp_path):
    config, table = _tabulated(tmp_path)
    table.unlink()
    raw = tomllib.loads(config.to_toml())
    with pytest.raises(ConfigError, match="does not exist"):  # without values: read (and gone)
        config_from_dict(raw)
    again = config_from_dict(raw, table_values=_stored(config))
    assert again.parameters == config.parameters
    assert again == config
    assert isinstance(again.parameters["T_cb1"], Tabulated)
    assert again.parameters["T_cb1"].file == str(table.resolve())  # provenance kept
    assert again.n_samples == 7


def test_stored_table_values_never_open_the_file(tmp_path):
    config, table = _tabulated(tmp_path)
    table.unlink()
    os.mkfifo(table)  # opening it would block
    raw = tomllib.loads(config.to_toml())
    again = _within(TIMEOUT, lambda: config_from_dict(raw, table_values=_stored(config)), table)
    assert isinstance(again, drillmc.Config), again
    assert again.parameters == config.parameters


def test_replace_does_not_read_the_table_again(tmp_path):
    config, table = _tabulated(tmp_path)
    table.unlink()
    changed = config.replace(t_end=50.0)
    assert changed.parameters == config.parameters and changed.t_end == 50.0


def test_missing_stored_values_are_named():
    raw = tomllib.loads('parameters.T_cb1 = {distribution = "table", file = "/nowhere.csv"}')
    with pytest.raises(ConfigError) as info:
        config_from_dict(raw, table_values={"T_sb1": np.full(3, 6.0)})
    assert info.value.key == "parameters.T_cb1" and "no values" in info.value.message


@pytest.mark.parametrize(
    ("values", "needle"),
    [
        ({"T_cb1": [3.0, np.nan, 3.0]}, "not a finite number"),
        ({"T_cb1": [3.0, np.inf, 3.0]}, "not a finite number"),
        ({"T_cb1": [[3.0, 3.0]]}, "shape"),
        ({"T_cb1": []}, "shape"),
        ({"T_cb1": ["a", "b"]}, "not real numbers"),
        ({"T_cb1": [3.0, 3.0], "T_sb1": [6.0, 6.0, 6.0]}, "same table"),
        ({"T_cb1": [3.0, 7.0], "T_sb1": [6.0, 6.0]}, "row 2"),  # T_cb1 > T_sb1: physics
        ({"T_cb1": [-1.0, 3.0], "T_sb1": [6.0, 6.0]}, ">= 0"),
    ],
)
def test_stored_values_are_validated(values, needle):
    raw = {"parameters": {n: {"distribution": "table", "file": "/t.csv"} for n in values}}
    with pytest.raises(ConfigError, match=needle) as info:
        config_from_dict(raw, table_values={n: np.asarray(v) for n, v in values.items()})
    assert info.value.key.startswith("parameters.")


def test_stored_values_must_come_from_one_table():
    raw = tomllib.loads(
        'parameters.T_cb1 = {distribution = "table", file = "/a.csv"}\n'
        'parameters.T_sb1 = {distribution = "table", file = "/b.csv"}\n'
    )
    values = {"T_cb1": np.full(2, 3.0), "T_sb1": np.full(2, 6.0)}
    with pytest.raises(ConfigError, match="one table"):
        config_from_dict(raw, table_values=values)


def test_table_values_set_the_sample_count_and_are_copied():
    raw = tomllib.loads('parameters.T_cb1 = {distribution = "table", file = "t.csv"}')
    values = np.array([3.0, 3.1, 3.2, 3.3])
    config = config_from_dict(raw, table_values={"T_cb1": values}, base_dir=Path("/data"))
    assert config.n_samples == 4 and config.parameters["T_cb1"].file == "/data/t.csv"
    values[0] = 100.0
    assert config.parameters["T_cb1"].values[0] == 3.0


# --------------------------------------------------------------------------------------------
# 4. Chunk bounds


def test_huge_chunks_are_refused_naming_both_keys():
    with pytest.raises(ConfigError) as info:
        drillmc.load_config(
            None, overrides=["output.chunk_samples=16777216", "output.chunk_times=16777216"]
        )
    text = str(info.value)
    assert info.value.key == "output.chunk_samples" and "output.chunk_times" in text
    assert "256 MiB" in text and "128 x 1024" in text


def test_chunk_bytes_are_those_of_the_clipped_chunk():
    # larger than the run: clipped at use to 1 x 101 values, a few hundred bytes
    small = drillmc.load_config(
        None,
        samples=1,
        overrides=[
            "output.chunk_samples=16777216",
            "output.chunk_times=16777216",
            "simulation.t_end=1.0",
        ],
    )
    assert (small.chunk_samples, small.chunk_times) == (2**24, 2**24)


def test_chunk_bound_is_exact():
    rows = MAX_CHUNK_BYTES // (1024 * 4)  # float32, 1024 times: exactly the bound
    ok = drillmc.load_config(None, samples=rows, overrides=[f"output.chunk_samples={rows}"])
    assert ok.chunk_samples == rows
    with pytest.raises(ConfigError, match="output.chunk_times"):
        drillmc.load_config(
            None,
            samples=rows,
            overrides=[f"output.chunk_samples={rows}", "output.chunk_times=1025"],
        )
    with pytest.raises(ConfigError, match="float64"):
        drillmc.load_config(
            None, samples=rows, overrides=[f"output.chunk_samples={rows}", "output.dtype=float64"]
        )


def test_default_chunks_are_accepted(paper_step):
    assert (paper_step.chunk_samples, paper_step.chunk_times) == (128, 1024)


# --------------------------------------------------------------------------------------------
# Values too long or too large to print


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("simulation.n_samples=" + "1" * 5000, "overrides"),  # beyond Python's int-to-str limit
        ("simulation.n_samples=" + "1" * 4000, "simulation.n_samples"),
        ("simulation.seed=" + "1" * 4000, "simulation.seed"),
        ("simulation.t_end=" + "1" * 400, "simulation.t_end"),  # too large for a float
        ("parameters.k=" + "9" * 400, "parameters.k"),
        ("parameters.T_cb1.support=[" + ", ".join(["1"] * 100_000) + "]", "T_cb1.support"),
        ("transition.shape=" + "x" * 100_000, "transition.shape"),
        ("s" * 100_000 + ".dt=1", "unknown section"),
    ],
)
def test_long_or_huge_values_give_a_short_message(override, key):
    with pytest.raises(ConfigError) as info:
        drillmc.load_config(None, overrides=[override])
    assert key in str(info.value) and len(str(info.value)) < 500, str(info.value)[:600]


def test_huge_values_given_to_config_from_dict():
    for value in (10**5000, [10**5000], {"x": 10**5000}):
        with pytest.raises(ConfigError) as info:
            config_from_dict({"simulation": {"t_end": value}})
        assert len(str(info.value)) < 500

"""A finished result is never at risk: analyses in files of their own, kills, full disks,
damaged files, the lock race, --force on what is not a regular file, resource limits."""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import tmpfs
from waiting import DEADLINE, blocks_done, wait_for, wait_for_blocks

import drillmc
from drillmc import post
from drillmc.cli import main
from drillmc.sidecar import read_sidecar, sidecar_path
from drillmc.store import partial_path

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"
DRILLMC = [sys.executable, "-m", "drillmc"]
SMALL = [
    "--samples",
    "40",
    "--set",
    "simulation.t_end=10.0",
    "--set",
    "output.chunk_samples=16",
    "--quiet",
]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _run_small(out: Path, *extra: str) -> None:
    assert main(["run", str(PAPER), "-o", str(out), *SMALL, *extra]) == 0


@pytest.fixture(scope="module")
def result(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("immutable") / "run.h5"
    _run_small(out)
    return out


@pytest.fixture
def copy(result, tmp_path) -> Path:
    target = tmp_path / "run.h5"
    shutil.copyfile(result, target)
    return target


# --- 1. analyses in their own files ------------------------------------------------------


def test_post_writes_its_own_file_and_leaves_the_result_byte_identical(copy):
    before = _sha(copy)
    assert main(["post", str(copy), "--quiet"]) == 0
    assert _sha(copy) == before
    side = post.analysis_path(copy)
    assert side == copy.with_name("run.post.h5") and side.exists()
    assert not any(p.name.endswith(".partial") for p in copy.parent.iterdir())
    sidecar = read_sidecar(side, "post")
    assert sidecar.attrs["source"] == "run.h5"
    with drillmc.open_result(copy) as r:
        assert sidecar.attrs["source_digest"] == r.identity
        analysis = post.load(r)
        fresh = post.analyse(r)
    assert np.array_equal(analysis.bit_speed_quantiles, fresh.bit_speed_quantiles)
    assert np.array_equal(analysis.stuck_probability, fresh.stuck_probability)
    with h5py.File(copy, "r") as f:
        assert "post" not in f  # nothing was added to the result


def test_the_analysis_opens_in_xarray_with_units_and_coordinates(copy):
    xr = pytest.importorskip("xarray")
    assert main(["post", str(copy), "--quiet"]) == 0
    with xr.open_dataset(post.analysis_path(copy), engine="h5netcdf") as ds:
        assert ds["bit_speed_quantiles"].dims == ("level", "time")
        assert ds["bit_speed_quantiles"].attrs["units"] == "rad/s"
        assert list(ds["window"].values) == ["before", "after"]
        assert ds["time"].attrs["units"] == "s" and ds.sizes["time"] == 1001
        assert ds.attrs["source"] == "run.h5"


@pytest.mark.skipif(shutil.which("ncdump") is None, reason="ncdump (netCDF-C) is not installed")
def test_result_and_analysis_open_in_ncdump(copy):
    assert main(["post", str(copy), "--quiet"]) == 0
    for path in (copy, post.analysis_path(copy)):
        done = subprocess.run(["ncdump", "-h", str(path)], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        assert "time = 1001" in done.stdout


def test_a_stale_analysis_is_refused_by_plot_info_and_verify(copy, tmp_path, capsys):
    assert main(["post", str(copy), "--quiet"]) == 0
    _run_small(copy, "--force", "--seed", "7")  # the result replaced by another run
    capsys.readouterr()
    assert main(["plot", str(copy), "-o", str(tmp_path / "fig"), "--quiet"]) == 2
    assert "was computed from another" in _one_line(capsys.readouterr().err)
    assert main(["verify", str(post.analysis_path(copy)), "--quiet"]) == 2
    assert "was computed from another" in _one_line(capsys.readouterr().err)
    assert main(["info", str(copy)]) == 0
    assert "refused" in capsys.readouterr().out
    assert main(["post", str(copy), "--quiet"]) == 0  # a new post replaces it
    assert main(["plot", str(copy), "-o", str(tmp_path / "fig"), "--quiet"]) == 0


def test_plot_reads_the_analysis_file_without_recomputing(copy, tmp_path, monkeypatch):
    assert main(["post", str(copy), "--quiet"]) == 0

    def recompute(*args, **kwargs):
        raise AssertionError("plot recomputed the analysis instead of reading OUT.post.h5")

    monkeypatch.setattr(post, "analyse", recompute)
    assert main(["plot", str(copy), "-o", str(tmp_path / "fig"), "--quiet"]) == 0


# --- 2. kills and full disks during post ----------------------------------------------------


def _writes(command: list[str], log: Path) -> int:
    """The write calls of ``command``'s busiest process (strace counts ``when=K`` per process;
    a helper process that Python starts has a count of its own)."""
    subprocess.run(
        ["strace", "-f", "-qq", "-o", str(log), "-e", "trace=write,pwrite64,writev", *command],
        check=True,
        capture_output=True,
    )
    counts: dict[str, int] = {}
    for line in log.read_text().splitlines():
        pid, _, call = line.partition(" ")
        if "write" in call.split("(", 1)[0]:
            counts[pid] = counts.get(pid, 0) + 1
    return max(counts.values())


@pytest.mark.skipif(shutil.which("strace") is None, reason="strace is not installed")
def test_a_kill_at_every_write_of_post_never_damages_anything(copy, tmp_path):
    """SIGKILL at the K-th write syscall of `drillmc post`, for every K: the result stays
    byte-identical; the earlier analysis is intact or the new one is complete; a post after
    it succeeds."""
    command = [*DRILLMC, "post", str(copy), "--levels", "5", "50", "95"]
    assert main(["post", str(copy), "--quiet"]) == 0
    side = post.analysis_path(copy)
    result_sha, earlier = _sha(copy), _sha(side)
    count = _writes(command, tmp_path / "count.log")
    assert count >= 3  # the lock, the file image, the closing line at least
    newer = _sha(side)
    assert newer != earlier
    for k in range(1, count + 1):
        shutil.copyfile(copy, tmp_path / "keep")  # the earlier analysis back in place
        assert main(["post", str(copy), "--quiet"]) == 0
        done = subprocess.run(
            [
                "strace",
                "-f",
                "-qq",
                "-o",
                "/dev/null",
                "-e",
                f"inject=write,pwrite64,writev:signal=KILL:when={k}",
                *command,
            ],
            capture_output=True,
            text=True,
        )
        assert done.returncode != 0 or k == count  # killed (the last write may be the exit's)
        assert _sha(copy) == result_sha, k
        assert _sha(side) in (earlier, newer), k
        with drillmc.open_result(copy) as r:
            post.load(r)  # whichever it is, it is whole and of this result
    assert subprocess.run([*command], capture_output=True).returncode == 0
    assert _sha(side) == newer


@pytest.fixture
def small_disk(tmp_path):
    with tmpfs(tmp_path / "disk", "size=2m") as mount:
        yield mount


def _fill(directory: Path, leave: int) -> Path:
    """Fill the file system of ``directory`` until about ``leave`` bytes are free."""
    filler = directory / "filler"
    free = shutil.disk_usage(directory).free
    with filler.open("wb") as handle:
        handle.write(b"\0" * max(0, free - leave))
    return filler


@pytest.mark.parametrize("leave", [0, 100_000])
def test_post_on_a_full_disk_is_one_line_and_changes_nothing(result, small_disk, leave, capsys):
    out = small_disk / "run.h5"
    shutil.copyfile(result, out)
    assert main(["post", str(out), "--quiet"]) == 0
    side = post.analysis_path(out)
    result_sha, earlier = _sha(out), _sha(side)
    filler = _fill(small_disk, leave)
    assert main(["post", str(out), "--quiet", "--levels", "1", "99"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "no space left" in line.lower() and "run.post.h5" in line, line
    assert _sha(out) == result_sha and _sha(side) == earlier
    assert sorted(p.name for p in small_disk.iterdir()) == ["filler", "run.h5", "run.post.h5"]
    filler.unlink()
    assert main(["post", str(out), "--quiet", "--levels", "1", "99"]) == 0
    assert _sha(out) == result_sha and _sha(side) != earlier


def test_plot_into_a_read_only_directory_is_one_line(copy, tmp_path, capsys):
    with tmpfs(tmp_path / "ro", "ro,size=1m") as ro:
        assert main(["plot", str(copy), "-o", str(ro / "figs"), "--quiet"]) == 2
        assert "cannot" in _one_line(capsys.readouterr().err)
        assert main(["plot", str(copy), "-o", str(ro), "--quiet"]) == 2
        assert "not writable" in _one_line(capsys.readouterr().err)


# --- 3. verify --------------------------------------------------------------------------


def test_verify_passes_a_sound_result_and_its_analysis(copy, capsys):
    assert main(["verify", str(copy)]) == 0
    assert "OK" in capsys.readouterr().out
    assert main(["post", str(copy), "--quiet"]) == 0
    assert main(["verify", str(post.analysis_path(copy))]) == 0


def _flip_byte_in_block(path: Path, block: int) -> None:
    with h5py.File(path, "r") as f:
        rows = f["bit_speed"].chunks[0]
        offset = f["bit_speed"].id.get_chunk_info_by_coord((block * rows, 0)).byte_offset + 100
    with path.open("r+b") as handle:
        handle.seek(offset)
        byte = handle.read(1)
        handle.seek(offset)
        handle.write(bytes([byte[0] ^ 0xFF]))


def test_verify_names_a_damaged_block(copy, capsys):
    _flip_byte_in_block(copy, 1)
    assert main(["verify", str(copy), "--quiet"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "block 1 (samples 16-31) does not match its CRC32" in line, line


def test_verify_names_tampered_parameters(copy, capsys):
    with h5py.File(copy, "r+") as f:
        f["parameters/T_cb1"][3] = 3.3
    assert main(["verify", str(copy), "--quiet"]) == 2
    line = _one_line(capsys.readouterr().err)  # its own CRC32 (checksums) names it first
    assert "/parameters/T_cb1 does not match its CRC32" in line, line


def test_verify_names_a_damaged_analysis(copy, capsys):
    assert main(["post", str(copy), "--quiet"]) == 0
    with h5py.File(post.analysis_path(copy), "r+") as f:
        f["stuck_probability"][5] = 20.0
    assert main(["verify", str(post.analysis_path(copy)), "--quiet"]) == 2
    assert "/stuck_probability does not match its CRC32" in _one_line(capsys.readouterr().err)


# --- 4. one writer, really ---------------------------------------------------------------


def test_two_runs_on_one_output_exactly_one_proceeds(tmp_path):
    """10 times, two runs of one output started 0-18 ms apart: one proceeds, the other is
    told who writes it (never advice to --resume) and nothing of the first is harmed."""
    args = [
        "run",
        str(PAPER),
        "--samples",
        "256",
        "--set",
        "simulation.t_end=20.0",
        "--set",
        "output.chunk_samples=32",
        "--quiet",
    ]
    for trial in range(10):
        out = tmp_path / f"race{trial}.h5"
        first = subprocess.Popen(
            [*DRILLMC, *args, "-o", str(out)], stderr=subprocess.PIPE, text=True
        )
        time.sleep(2 * trial / 1000)
        second = subprocess.Popen(
            [*DRILLMC, *args, "-o", str(out)], stderr=subprocess.PIPE, text=True
        )
        outcomes = [(p.wait(timeout=DEADLINE), p.stderr.read()) for p in (first, second)]
        codes = sorted(code for code, _ in outcomes)
        assert codes == [0, 2], (trial, outcomes)
        err = next(e for c, e in outcomes if c == 2)
        line = _one_line(err)
        assert "is being written by drillmc process" in line or "exists" in line, (trial, line)
        assert "--resume" not in line, (trial, line)
        with drillmc.open_result(out) as r:
            assert r.complete
        assert not partial_path(out).exists()


# --- 5. --force replaces regular files only ----------------------------------------------


@pytest.mark.parametrize("kind", ["device", "fifo", "socket", "directory"])
def test_force_refuses_what_is_not_a_regular_file(kind, tmp_path, capsys):
    target = tmp_path / "target"
    if kind == "device":
        os.mknod(target, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind == "socket":
        sock = socket.socket(socket.AF_UNIX)
        sock.bind(str(target))
    else:
        target.mkdir()
    mode = os.lstat(target).st_mode
    assert main(["run", str(PAPER), "-o", str(target), *SMALL, "--force"]) == 2
    assert "not a regular file" in _one_line(capsys.readouterr().err)
    assert os.lstat(target).st_mode == mode  # still what it was
    assert not partial_path(target).exists()


def test_a_dangling_symlink_needs_force(tmp_path, capsys):
    link = tmp_path / "link.h5"
    link.symlink_to(tmp_path / "nowhere")
    assert main(["run", str(PAPER), "-o", str(link), *SMALL]) == 2
    assert "--force" in _one_line(capsys.readouterr().err)
    assert link.is_symlink()
    _run_small(link, "--force")
    assert not link.is_symlink() and link.is_file()


# --- 6. resource limits, 7. tracebacks become one line -----------------------------------


def test_a_time_grid_that_cannot_fit_memory_is_refused_before_anything(tmp_path, capsys):
    out = tmp_path / "huge.h5"
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--samples",
                "1",
                "--set",
                "simulation.t_end=2e7",
                "--quiet",
            ]
        )
        == 2
    )
    assert "simulation.t_end" in _one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


def test_huge_chunks_are_refused_by_validation(tmp_path, capsys):
    out = tmp_path / "chunks.h5"
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--set",
                "output.chunk_samples=16777216",
                "--set",
                "output.chunk_times=16777216",
                "--quiet",
            ]
        )
        == 2
    )
    assert "chunk" in _one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


def test_too_many_threads_is_one_line(tmp_path, capsys):
    assert (
        main(["run", str(PAPER), "-o", str(tmp_path / "t.h5"), *SMALL, "--threads", "1000"]) == 2
    )
    assert "--threads" in _one_line(capsys.readouterr().err)


def test_a_parameter_table_that_is_a_fifo_is_refused_without_hanging(tmp_path):
    fifo = tmp_path / "table.csv"
    os.mkfifo(fifo)
    done = subprocess.run(
        [*DRILLMC, "run", str(PAPER), "-o", str(tmp_path / "t.h5"), "--parameters", str(fifo)],
        capture_output=True,
        text=True,
        timeout=DEADLINE,
    )
    assert done.returncode == 2
    assert "not a regular file" in _one_line(done.stderr)


def test_info_and_post_never_reopen_the_parameter_table(tmp_path, capsys):
    table = tmp_path / "table.csv"
    table.write_text("T_cb1,T_sb1\n3.0,6.0\n3.1,6.2\n")
    out = tmp_path / "tab.h5"
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--parameters",
                str(table),
                "--set",
                "simulation.t_end=10.0",
                "--quiet",
            ]
        )
        == 0
    )
    table.unlink()
    os.mkfifo(table)  # would hang a reader that opened it
    assert main(["info", str(out)]) == 0
    assert main(["post", str(out), "--quiet"]) == 0
    assert main(["verify", str(out), "--quiet"]) == 0


def _damage(path: Path, how: str) -> None:
    with h5py.File(path, "r+") as f:
        if how == "no_summary":
            del f["summary"]
        elif how == "no_t1":
            del f["parameters/t1"]
        elif how == "block_size_0":
            f.attrs["block_size"] = 0
        elif how == "block_size_16":
            f.attrs["block_size"] = 8
        elif how == "n_samples":
            f.attrs["n_samples"] = 41
        elif how == "seed":
            f.attrs["seed"] = 1
        header = h5py.h5o.get_info(f["torque_on_bit"].id).addr
    if how == "zeroed_header":
        with path.open("r+b") as handle:
            handle.seek(header)
            handle.write(b"\0" * 64)


DAMAGES = [
    "no_summary",
    "no_t1",
    "block_size_0",
    "block_size_16",
    "n_samples",
    "seed",
    "zeroed_header",
]


@pytest.mark.parametrize("how", DAMAGES)
@pytest.mark.parametrize("command", ["info", "post", "plot", "verify", "resume"])
def test_a_structurally_wrong_file_is_one_line(result, how, command, tmp_path, capsys):
    out = tmp_path / "bad.h5"
    target = partial_path(out) if command == "resume" else out
    shutil.copyfile(result, target)
    if command == "resume":
        with h5py.File(target, "r+") as f:
            f.attrs["complete"] = 0
    _damage(target, how)
    if command == "resume":
        args = ["run", str(PAPER), "-o", str(out), *SMALL, "--resume"]
    elif command == "plot":
        args = ["plot", str(out), "-o", str(tmp_path / "figs"), "--quiet"]
    else:
        args = [command, str(out)] + (["--quiet"] if command in ("post", "verify") else [])
    assert main(args) == 2
    line = _one_line(capsys.readouterr().err)
    assert "bad.h5" in line, line


def test_complete_set_on_a_partial_file_is_not_believed(copy, capsys):
    partial = partial_path(copy)
    shutil.copyfile(copy, partial)
    copy.unlink()
    with h5py.File(partial, "r+") as f:
        f["progress/block_done"][1] = 0  # an interrupted run ...
        f.attrs["complete"] = 1  # ... that claims to be complete
    assert main(["info", str(copy)]) == 2
    assert "not recorded as written" in _one_line(capsys.readouterr().err)


def test_sigint_twice_50_ms_apart_is_one_line(tmp_path):
    out = tmp_path / "twice.h5"
    proc = subprocess.Popen(
        [
            *DRILLMC,
            "run",
            str(PAPER),
            "-o",
            str(out),
            "--samples",
            "4000",
            "--set",
            "output.chunk_samples=64",
            "--quiet",
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    wait_for_blocks(out, 1, proc)  # mid-run, its signal handlers in place
    proc.send_signal(signal.SIGINT)
    time.sleep(0.05)  # the second Ctrl-C of an impatient user (its outcome is the same at any gap)
    proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=DEADLINE)
    err = proc.stderr.read()
    assert code == 130, err
    assert "interrupted by SIGINT" in _one_line(err)
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--samples",
                "4000",
                "--set",
                "output.chunk_samples=64",
                "--quiet",
                "--resume",
            ]
        )
        == 0
    )


def test_fsync_runs_are_the_same_run_and_resume_across_the_setting(tmp_path):
    plain, synced = tmp_path / "plain.h5", tmp_path / "synced.h5"
    _run_small(plain)
    _run_small(synced, "--set", "output.fsync=true")
    with drillmc.open_result(plain) as a, drillmc.open_result(synced) as b:
        assert np.array_equal(a.bit_speed[:], b.bit_speed[:], equal_nan=True)
        assert a.config.fsync is False and b.config.fsync is True
    # a partial file of one setting is resumed under the other
    partial = partial_path(tmp_path / "again.h5")
    shutil.copyfile(synced, partial)
    with h5py.File(partial, "r+") as f:
        f.attrs["complete"] = 0
        f["progress/block_done"][1] = 0
    _run_small(tmp_path / "again.h5", "--resume")
    assert main(["verify", str(tmp_path / "again.h5"), "--quiet"]) == 0


def test_the_report_and_figures_are_written_whole(tmp_path, monkeypatch):
    from drillmc import drawing, plots

    out = tmp_path / "figs"
    calls = []
    original = os.replace

    def spy(src, dst):
        calls.append((Path(src).name, Path(dst).name))
        return original(src, dst)

    monkeypatch.setattr(os, "replace", spy)
    run = tmp_path / "r.h5"
    _run_small(run)
    drawing.plot_files([run], out)
    assert all(
        src.startswith(dst + ".") and src.endswith(".partial")
        for src, dst in calls
        if dst.endswith(".png")
    )
    assert sum(dst.endswith(".png") for _, dst in calls) == len(plots.FIGURES)
    assert not list(out.glob("*.partial"))


#: Moments of a `reproduce`, in the order they come, as the file that shows each: a partial
#: file with a block written (mid-run), or a file renamed into place (what follows it is under
#: way: an analysis, the figures).
REPRODUCE_MOMENTS = (
    ("step.h5.partial", "the step run mid-way"),
    ("step.h5", "the step run's analysis"),
    ("linear.post.h5", "the figures"),
    ("map.h5.partial", "the map's sweep mid-way"),
    ("map.h5", "the map's analysis"),
    ("sobol.h5", "the Sobol indices"),
    ("controllers.h5.partial", "the controllers' sweep mid-way"),
    ("controllers.h5", "the controllers' analysis, the last figures and the report"),
)


def _reached(out: Path, moment: int, since: int) -> bool:
    """Whether a `reproduce` started at ``since`` (ns) has reached moment ``moment`` of
    :data:`REPRODUCE_MOMENTS` or one after it: each moment's file written since it started
    (files left by an earlier, killed reproduction are older)."""

    def written(name: str) -> bool:
        try:
            fresh = os.stat(out / name).st_mtime_ns >= since
        except FileNotFoundError:
            return False
        if name.endswith(".partial"):
            return fresh and blocks_done(out / name.removesuffix(".partial")) >= 1
        return fresh

    return any(written(name) for name, _ in REPRODUCE_MOMENTS[moment:])


def test_a_kill_during_reproduce_never_damages_a_complete_result(tmp_path):
    """`reproduce --force` over an earlier reproduction, killed at moments spread over its
    work (each chosen by the files it has written, not by time): each run file is always a
    complete, verified result (the earlier or the new one), each analysis file whole or
    absent, and the next `reproduce` succeeds."""
    out = tmp_path / "paper"
    args = [*DRILLMC, "reproduce", "-o", str(out), "--samples", "300", "--quiet"]
    subprocess.run(args, check=True, capture_output=True)
    for moment, (name, during) in enumerate(REPRODUCE_MOMENTS):
        since = time.time_ns()
        proc = subprocess.Popen(
            [*args, "--force"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        try:
            wait_for(
                lambda m=moment, t=since: _reached(out, m, t), f"{name} was written", proc=proc
            )
            assert proc.poll() is None, f"reproduce finished before its kill during {during}"
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        for result, kind in (
            ("step", "post"),
            ("linear", "post"),
            ("map", "sweep"),
            ("sobol", "sensitivity"),
            ("controllers", "sweep"),
        ):
            path = out / f"{result}.h5"
            assert main(["verify", str(path), "--quiet"]) == 0, (during, result)
            side = sidecar_path(path, kind)
            if side.exists():
                read_sidecar(side, kind)  # whole (it may be of the result before)
    subprocess.run([*args, "--force"], check=True, capture_output=True)
    for name, kind in (
        ("step", "post"),
        ("linear", "post"),
        ("map", "sweep"),
        ("sobol", "sensitivity"),
        ("controllers", "sweep"),
    ):
        assert main(["verify", str(sidecar_path(out / f"{name}.h5", kind)), "--quiet"]) == 0

"""Faults: kills, signals, a full disk, locks, damaged files, concurrent runs."""

from __future__ import annotations

import errno
import os
import random
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import tmpfs
from waiting import DEADLINE, blocks_done, stopped, wait_for, wait_for_blocks

import drillmc
from drillmc import ensemble
from drillmc.cli import main
from drillmc.store import HDF5Store, open_run, partial_path

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"
# A run of about 1.5 s in 30 blocks: long enough to be killed at many moments.
RUN = [
    "--samples",
    "1920",
    "--set",
    "simulation.t_end=60.0",
    "--set",
    "output.chunk_samples=64",
    "--quiet",
]
DRILLMC = [sys.executable, "-m", "drillmc"]


def _cli(out: Path, *extra: str) -> list[str]:
    return [*DRILLMC, "run", str(PAPER), "-o", str(out), *RUN, *extra]


def _datasets(path: Path) -> dict[str, np.ndarray]:
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(
            lambda name, obj: (
                out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None
            )
        )
        out["attrs"] = {k: f.attrs[k] for k in f.attrs}
    return out


def _assert_same_file(a: Path, b: Path) -> None:
    x, y = _datasets(a), _datasets(b)
    assert x.keys() == y.keys()
    for name in x:
        if name == "attrs":
            assert {k: str(v) for k, v in x[name].items()} == {
                k: str(v) for k, v in y[name].items()
            }
        else:
            assert np.array_equal(x[name], y[name], equal_nan=True), name


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "run.h5"
    subprocess.run(_cli(out), check=True)
    return out


KILL_RUN = ["--samples", "4000", "--set", "output.chunk_samples=64", "--quiet"]
KILL_BLOCKS = 63  # 4000 samples of the paper's 100 s in blocks of 64


def test_sigkill_at_ten_random_moments_then_resume(tmp_path):
    """SIGKILL at ten random moments spread over the run's progress, each run resuming the one
    killed before it: once its layout is written, then after random numbers of done blocks (read
    from the partial file, so the moments do not depend on the machine's speed). No recorded block
    is ever lost, and the resumed file is the uninterrupted one."""
    reference = tmp_path / "reference.h5"
    subprocess.run([*DRILLMC, "run", str(PAPER), "-o", str(reference), *KILL_RUN], check=True)
    out = tmp_path / "killed.h5"
    rng = random.Random(20171203)
    # each run writes one block at least; the last kill leaves 15 blocks to do, far more than
    # the run can write between two looks at the file
    targets = sorted(rng.sample(range(2, KILL_BLOCKS - 14), 9))
    progress: list[int] = []
    for i in range(10):
        proc = subprocess.Popen(
            [*DRILLMC, "run", str(PAPER), "-o", str(out), *KILL_RUN, "--resume"]
        )
        try:
            if i == 0:  # just after the layout is written
                wait_for(partial_path(out).exists, "the partial file appeared", proc=proc)
            else:
                wait_for_blocks(out, max(targets[i - 1], progress[-1] + 1), proc)
            assert proc.poll() is None, "the run finished before its kill"
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        progress.append(blocks_done(out))
    assert progress == sorted(progress), progress  # a kill never loses a recorded block
    assert all(done >= t for done, t in zip(progress[1:], targets, strict=True)), progress
    assert 0 < progress[-1] < KILL_BLOCKS  # killed mid-run, with work saved
    subprocess.run(
        [*DRILLMC, "run", str(PAPER), "-o", str(out), *KILL_RUN, "--resume"], check=True
    )
    assert out.exists() and not partial_path(out).exists()
    assert not out.with_name(out.name + ".lock").exists()
    _assert_same_file(out, reference)


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_sigint_and_sigterm_leave_a_resumable_file(sig, code, uninterrupted, tmp_path):
    out = tmp_path / "signalled.h5"
    proc = subprocess.Popen(_cli(out), stderr=subprocess.PIPE, text=True)
    wait_for_blocks(out, 3, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=DEADLINE)
    assert proc.returncode == code, err
    assert "--resume" in err and "samples are saved" in err and "Traceback" not in err
    assert not out.exists() and partial_path(out).exists()
    with h5py.File(partial_path(out), "r") as f:
        assert f.attrs["complete"] == 0 and f["progress/block_done"][:].sum() >= 3
    assert main(["info", str(out)]) == 0
    subprocess.run(_cli(out, "--resume"), check=True)
    _assert_same_file(out, uninterrupted)


def test_resume_on_complete_file_does_nothing(uninterrupted, tmp_path, capsys):
    copy = tmp_path / "copy.h5"
    shutil.copy(uninterrupted, copy)
    before = copy.stat().st_mtime_ns
    assert main(["run", str(PAPER), "-o", str(copy), *RUN, "--resume"]) == 0
    assert copy.stat().st_mtime_ns == before
    # ... and a different configuration is refused, saying what differs
    args = ["run", str(PAPER), "-o", str(copy), *RUN, "--resume", "--seed", "7"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "simulation.seed" in err and "different run" in err


def test_resume_without_a_file_starts_the_run(tmp_path):
    out = tmp_path / "fresh.h5"
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--samples",
                "4",
                "--quiet",
                "--resume",
                "--set",
                "simulation.t_end=2.0",
            ]
        )
        == 0
    )
    assert drillmc.open_result(out).complete


def test_resume_refuses_a_partial_run_of_another_configuration(tmp_path, capsys):
    out = tmp_path / "other.h5"
    config = drillmc.load_config(PAPER, samples=8)
    open_run(config, out, drillmc.parameter_matrix).store.close()
    assert main(["run", str(PAPER), "-o", str(out), "--samples", "9", "--resume"]) == 2
    err = capsys.readouterr().err
    assert "simulation.n_samples" in err and "8" in err and "9" in err
    assert partial_path(out).exists()  # untouched


def test_a_corrupted_block_is_recomputed(uninterrupted, tmp_path):
    # A recorded block whose data do not match its CRC32 is computed again.
    out = tmp_path / "tampered.h5"
    config = drillmc.load_config(
        PAPER, samples=1920, overrides=["simulation.t_end=60.0", "output.chunk_samples=64"]
    )
    shutil.copy(uninterrupted, partial_path(out))
    with h5py.File(partial_path(out), "r+") as f:
        f.attrs["complete"] = 0
        f["progress/block_done"][5:] = 0
        f["bit_speed"][64 * 2, 100] = 123.0  # block 2: recorded, but its data damaged
    ensemble.run(config, out, resume=True).close()
    _assert_same_file(out, uninterrupted)


def _config_for(out_dir: Path, samples: int) -> drillmc.Config:
    return drillmc.load_config(
        PAPER, samples=samples, overrides=["simulation.t_end=60.0", "output.chunk_samples=64"]
    )


def test_simulated_write_failure_leaves_a_resumable_file(uninterrupted, tmp_path, monkeypatch):
    out = tmp_path / "full.h5"
    real = HDF5Store.write_summary
    calls = {"n": 0}

    def failing(self, i, *arrays):
        calls["n"] += 1
        if calls["n"] == 4:
            raise drillmc.StoreError(
                f"cannot write samples to {self.partial}: {os.strerror(errno.ENOSPC)}"
            )
        return real(self, i, *arrays)

    monkeypatch.setattr(HDF5Store, "write_summary", failing)
    with pytest.raises(drillmc.StoreError, match="No space left"):
        ensemble.run(_config_for(tmp_path, 1920), out)
    monkeypatch.setattr(HDF5Store, "write_summary", real)
    assert not out.exists() and partial_path(out).exists()
    with h5py.File(partial_path(out), "r") as f:
        assert f.attrs["complete"] == 0 and f["progress/block_done"][:].sum() == 3
    ensemble.run(_config_for(tmp_path, 1920), out, resume=True).close()
    _assert_same_file(out, uninterrupted)


@pytest.fixture
def small_disk(tmp_path):
    with tmpfs(tmp_path / "disk", "size=6m", " (the simulated failure test covers it)") as mount:
        yield mount


def test_real_disk_full(small_disk, capsys):
    # 96 samples x 6001 times x 2 x float32 = 4.6 MB fits the 6 MB disk at the start; a file
    # written beside it fills the disk mid-run.
    out = small_disk / "run.h5"
    filler = small_disk / "filler"
    config = drillmc.load_config(
        PAPER, samples=96, overrides=["simulation.t_end=60.0", "output.chunk_samples=16"]
    )
    store = open_run(config, out, drillmc.parameter_matrix).store
    store.close()
    filler.write_bytes(b"\0" * (shutil.disk_usage(small_disk).free - 1_000_000))
    args = [
        "run",
        str(PAPER),
        "-o",
        str(out),
        "--samples",
        "96",
        "--quiet",
        "--resume",
        "--set",
        "simulation.t_end=60.0",
        "--set",
        "output.chunk_samples=16",
    ]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2 and "No space left" in err and "Traceback" not in err, err
    assert not out.exists() and partial_path(out).exists()
    with h5py.File(partial_path(out), "r") as f:
        assert f.attrs["complete"] == 0
    filler.unlink()
    assert main(args) == 0
    assert drillmc.open_result(out).complete


def test_output_larger_than_the_free_disk_is_refused(tmp_path, capsys):
    out = tmp_path / "huge.h5"
    code = main(["run", str(PAPER), "-o", str(out), "--samples", "4000000"])  # 320 GB
    err = capsys.readouterr().err
    assert code == 2 and "GB free" in err
    assert not out.exists() and not partial_path(out).exists()


def test_force_on_a_file_being_written_is_refused(tmp_path, capsys):
    out = tmp_path / "busy.h5"
    proc = subprocess.Popen(_cli(out))
    try:
        wait_for_blocks(out, 1, proc)
        with stopped(proc):  # a live writer, mid-run, however long the checks take
            assert main(["run", str(PAPER), "-o", str(out), "--samples", "2", "--force"]) == 2
            assert "being written by drillmc process" in capsys.readouterr().err
            assert main(["info", str(out)]) == 0
            assert "refuse" in capsys.readouterr().out
    finally:
        proc.kill()
        proc.wait()
    # the killed run's lock is stale: --resume takes over
    assert main(["run", str(PAPER), "-o", str(out), *RUN, "--resume"]) == 0


def test_existing_partial_needs_resume_or_force(tmp_path, capsys):
    out = tmp_path / "p.h5"
    config = drillmc.load_config(PAPER, samples=4)
    open_run(config, out, drillmc.parameter_matrix).store.close()
    assert main(["run", str(PAPER), "-o", str(out), "--samples", "4"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert (
        main(
            [
                "run",
                str(PAPER),
                "-o",
                str(out),
                "--samples",
                "4",
                "--force",
                "--quiet",
                "--set",
                "simulation.t_end=1.0",
            ]
        )
        == 0
    )
    assert out.exists() and not partial_path(out).exists()


@pytest.mark.parametrize("command", ["info", "post", "plot", "resume"])
def test_truncated_file_gets_a_clear_error(uninterrupted, command, tmp_path, capsys):
    target = tmp_path / "trunc.h5"
    damaged = partial_path(target) if command == "resume" else target
    data = uninterrupted.read_bytes()
    damaged.write_bytes(data[: len(data) // 3])
    if command == "resume":
        args = ["run", str(PAPER), "-o", str(target), *RUN, "--resume"]
    else:
        args = [command, str(target)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert "damaged" in err or "not a readable HDF5" in err or "unreadable" in err


def test_readers_never_see_an_incomplete_file_under_the_output_name(tmp_path, capsys):
    out = tmp_path / "reading.h5"
    proc = subprocess.Popen(_cli(out))
    try:
        wait_for_blocks(out, 2, proc)
        with stopped(proc):  # mid-run, however long the checks take
            assert not out.exists()  # the output's name appears only once it is complete
            assert main(["post", str(partial_path(out))]) == 2
            assert "incomplete" in capsys.readouterr().err
    finally:
        proc.wait(timeout=DEADLINE)
    with drillmc.open_result(out) as r:
        assert r.complete and np.isfinite(r.bit_speed[:]).all()


def test_two_concurrent_runs_both_complete(tmp_path):
    outs = [tmp_path / "a.h5", tmp_path / "b.h5"]
    procs = [subprocess.Popen(_cli(o)) for o in outs]
    assert [p.wait(timeout=DEADLINE) for p in procs] == [0, 0]
    _assert_same_file(*outs)

"""The same run on a Dask cluster (LocalCluster, 2 worker processes), with identical results."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from waiting import DEADLINE, wait_for_blocks

import drillmc
from drillmc import ensemble
from drillmc.cli import main
from drillmc.executors import cluster, drive
from drillmc.store import HDF5Store, MemoryStore, partial_path

distributed = pytest.importorskip("distributed")
dask = pytest.importorskip("dask")

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper_step.toml"
ARGS = [
    "--samples",
    "640",
    "--set",
    "simulation.t_end=40.0",
    "--set",
    "output.chunk_samples=64",
    "--quiet",
]


def _same(a: Path, b: Path) -> None:
    with h5py.File(a, "r") as x, h5py.File(b, "r") as y:
        names = []
        x.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        for name in names:
            assert np.array_equal(x[name][()], y[name][()], equal_nan=True), name
        assert x.attrs["config"] == y.attrs["config"] and y.attrs["complete"] == 1


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plain") / "plain.h5"
    assert main(["run", str(PAPER), "-o", str(out), *ARGS]) == 0
    return out


def test_local_cluster_gives_the_plain_file_bit_for_bit(plain, tmp_path):
    out = tmp_path / "cluster.h5"
    assert main(["run", str(PAPER), "-o", str(out), *ARGS, "--scheduler", "local:2"]) == 0
    _same(plain, out)


def test_a_worker_killed_mid_run(tmp_path, monkeypatch):
    config = drillmc.load_config(PAPER, samples=6400, overrides=["output.chunk_samples=64"])
    reference = tmp_path / "reference.h5"
    ensemble.run(config, reference).close()
    out = tmp_path / "killed.h5"
    written = {"blocks": 0}
    started = threading.Event()
    real = HDF5Store.write_block

    def counting(self, i, *arrays):
        real(self, i, *arrays)
        written["blocks"] += 1
        if written["blocks"] == 3:
            started.set()

    monkeypatch.setattr(HDF5Store, "write_block", counting)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as local,
        distributed.Client(local) as client,
    ):
        pids = client.run(os.getpid)
        errors: list[BaseException] = []

        def work() -> None:
            try:
                ensemble.run(config, out, scheduler=local.scheduler_address).close()
            except BaseException as exc:  # noqa: BLE001
                errors.append(exc)

        runner = threading.Thread(target=work)
        runner.start()
        assert started.wait(timeout=DEADLINE), f"3 blocks were not written in {DEADLINE:.0f} s"
        os.kill(next(iter(pids.values())), signal.SIGKILL)  # one worker dies mid-run
        killed_at = written["blocks"]
        runner.join(timeout=DEADLINE)
        assert not runner.is_alive(), f"the run did not finish within {DEADLINE:.0f} s"
    assert not errors, errors
    assert killed_at < 100 - 10  # it died with most of the run still to do
    assert written["blocks"] == 100
    _same(reference, out)


def test_unreachable_scheduler(tmp_path, capsys, monkeypatch):
    # drillmc's connect timeout, not Dask's (here 10 minutes): the refusal comes within the
    # test's deadline however slow the machine, and never without the timeout
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 2)
    out = tmp_path / "nowhere.h5"
    start = time.monotonic()
    with dask.config.set({"distributed.comm.timeouts.connect": "600s"}):
        code = main(["run", str(PAPER), "-o", str(out), *ARGS, "--scheduler", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach the Dask scheduler" in err and "--scheduler" in err
    assert "within 2 s" in err and len(err.strip().splitlines()) == 1
    assert time.monotonic() - start < DEADLINE / 2
    assert not out.exists() and not partial_path(out).exists()


@pytest.mark.parametrize("bad", ["local:0", "local:two"])
def test_bad_local_cluster_size(bad, tmp_path, capsys):
    assert main(["run", str(PAPER), "-o", str(tmp_path / "x.h5"), *ARGS, "--scheduler", bad]) == 2
    assert "local:N" in capsys.readouterr().err


def test_resume_on_a_cluster(plain, tmp_path):
    # an interrupted plain run, finished on the cluster: the same file
    out = tmp_path / "resumed.h5"
    proc = subprocess.Popen(
        [sys.executable, "-m", "drillmc", "run", str(PAPER), "-o", str(out), *ARGS]
    )
    try:
        wait_for_blocks(out, 2, proc)  # of 10
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert not out.exists() and partial_path(out).exists()  # interrupted: there is work left
    assert (
        main(["run", str(PAPER), "-o", str(out), *ARGS, "--resume", "--scheduler", "local:2"]) == 0
    )
    _same(plain, out)


def test_dask_is_not_imported_without_the_flag(tmp_path):
    out = tmp_path / "plain.h5"
    code = (
        "import sys; from drillmc.cli import main; "
        f"main(['run', {str(PAPER)!r}, '-o', {str(out)!r}, '--samples', '2', '--quiet', "
        "'--set', 'simulation.t_end=1.0']); "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]"


def test_a_worker_error_names_the_block_and_samples():
    config = drillmc.load_config(
        PAPER, samples=200, overrides=["simulation.t_end=2.0", "output.chunk_samples=64"]
    )
    P = drillmc.parameter_matrix(config)[:, :5]  # malformed: the kernel fails on the worker
    store = MemoryStore(config, drillmc.parameter_matrix(config))
    with cluster.connect("local:2") as (client, threads):
        with pytest.raises(drillmc.DrillmcError, match=r"block \d \(samples \d+-\d+\) failed"):
            drive(config, P, store, cluster.DaskExecutor(client, threads), False)


def test_a_measured_drive_and_an_initial_state_travel_to_the_workers(tmp_path):
    drive_csv = tmp_path / "drive.csv"
    t = np.arange(0.0, 41.0, 0.05)
    np.savetxt(
        drive_csv,
        np.c_[t, 8.0 + 4.0 * np.sin(t)],
        delimiter=",",
        header="time,top_speed",
        comments="",
    )
    args = [*ARGS, "--set", f"drive.top_speed={drive_csv}", "--set", "drive.initial_twist=100.0"]
    local, remote = tmp_path / "local.h5", tmp_path / "remote.h5"
    assert main(["run", str(PAPER), "-o", str(local), *args]) == 0
    assert main(["run", str(PAPER), "-o", str(remote), *args, "--scheduler", "local:2"]) == 0
    _same(local, remote)
    with h5py.File(local) as f:
        assert f["bit_speed"][0, 1] > 0.0  # broke away at once: k * 100 rad > T_sb1 (at most 7.2)


def test_a_chain_model_on_a_cluster_gives_the_plain_file(tmp_path):
    """A chain (its outputs by name, an inertia dimension) travels to the workers and back."""
    nl4 = Path(__file__).resolve().parents[1] / "configs" / "navarro_lopez_4dof.toml"
    args = [
        "--samples",
        "6",
        "--quiet",
        "--set",
        "output.chunk_samples=2",
        "--set",
        "simulation.t_end=20.0",
        "--set",
        "parameters.T_sb1={distribution='uniform', support=[11500.0, 12700.0]}",
    ]
    local, remote = tmp_path / "local.h5", tmp_path / "remote.h5"
    assert main(["run", str(nl4), "-o", str(local), *args]) == 0
    assert main(["run", str(nl4), "-o", str(remote), *args, "--scheduler", "local:2"]) == 0
    _same(local, remote)
    with h5py.File(remote) as f:
        assert f["speed"].shape == (6, 4, 2001)

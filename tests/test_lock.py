"""The single-writer lock (drillmc.lock): never taken over while its holder lives."""

from __future__ import annotations

import fcntl
import json
import multiprocessing
import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from waiting import DEADLINE

from drillmc.errors import StoreError
from drillmc.lock import Lock, holder, lock_path

# Each child holds on until its standard input ends (the test closes it, or exits), never for a
# time that a slow test could outlast.

#: A child holding the lock of argv[1] through drillmc.lock.
HOLD_WITH_DRILLMC = """
import sys
from pathlib import Path
from drillmc.lock import Lock
lock = Lock.acquire(Path(sys.argv[1]))
print("ready", flush=True)
sys.stdin.read()
"""

#: A child flock-holding the lock file argv[1] without ever writing to it: a writer caught
#: between its flock and the write of its PID.
HOLD_EMPTY = """
import fcntl, os, sys
fd = os.open(sys.argv[1], os.O_CREAT | os.O_RDWR, 0o644)
fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
print("ready", flush=True)
sys.stdin.read()
"""

#: A child that takes the lock of argv[1] and forks a grandchild; both wait. The grandchild
#: prints its PID once it runs (after the fork's handlers ran in it: a grandchild not yet
#: scheduled after the fork still shares the flock, and a test must not look before that).
HOLD_AND_FORK = """
import os, sys
from pathlib import Path
from drillmc.lock import Lock
lock = Lock.acquire(Path(sys.argv[1]))
if os.fork() == 0:
    print(os.getpid(), flush=True)
    sys.stdin.read()
    os._exit(0)
sys.stdin.read()
"""


@contextmanager
def _child(script: str, *args: str) -> Iterator[subprocess.Popen]:
    """A Python child running ``script``, once it has printed its first line.

    The line is kept in ``proc.first_line``; the child is killed on exit (and a grandchild
    waiting on the same standard input sees it end).
    """
    command = [sys.executable, "-c", script, *args]
    proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        proc.first_line = proc.stdout.readline().strip()
        assert proc.first_line, "the child exited before it was ready"
        yield proc
    finally:
        proc.kill()
        proc.wait()
        proc.stdin.close()
        proc.stdout.close()


def _kill(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGKILL)
    proc.wait()


def test_second_acquire_in_the_same_process_is_refused(tmp_path):
    out = tmp_path / "out.h5"
    lock = Lock.acquire(out)
    owner = {"pid": os.getpid(), "host": socket.gethostname()}
    assert json.loads(lock_path(out).read_text()) == owner
    assert holder(out) == owner
    with pytest.raises(StoreError) as refused:
        Lock.acquire(out)
    message = str(refused.value)
    assert "being written by" in message and f"drillmc process {os.getpid()} on " in message
    assert str(lock_path(out)) in message and "\n" not in message
    assert holder(out)["pid"] == os.getpid()  # the refused attempt changed nothing
    lock.release()
    assert holder(out) is None and not lock_path(out).exists()
    lock.release()  # idempotent
    Lock.acquire(out).release()


def test_holder_neither_takes_nor_changes_the_lock(tmp_path):
    out = tmp_path / "out.h5"
    assert holder(out) is None and not lock_path(out).exists()  # absent: not created
    lock_path(out).write_text("left by someone")
    before = os.stat(lock_path(out))
    assert holder(out) is None
    after = os.stat(lock_path(out))
    assert (after.st_ino, after.st_size, after.st_mtime_ns) == (
        before.st_ino,
        before.st_size,
        before.st_mtime_ns,
    )
    assert lock_path(out).read_text() == "left by someone"
    with Lock.acquire(out):  # holder() left no flock behind
        assert holder(out)["pid"] == os.getpid()
        assert holder(out)["pid"] == os.getpid()
    assert not lock_path(out).exists()


def test_context_manager_releases_on_an_exception(tmp_path):
    out = tmp_path / "out.h5"
    with pytest.raises(RuntimeError), Lock.acquire(out) as lock:
        assert lock.held
        raise RuntimeError("the run failed")
    assert not lock.held and not lock_path(out).exists() and holder(out) is None


def test_a_live_writer_in_another_process_is_named_and_a_sigkilled_one_taken_over(tmp_path):
    out = tmp_path / "out.h5"
    with _child(HOLD_WITH_DRILLMC, str(out)) as proc:
        assert holder(out)["pid"] == proc.pid
        with pytest.raises(StoreError, match=f"being written by drillmc process {proc.pid} on"):
            Lock.acquire(out)
        _kill(proc)
        # the file is still there, naming the dead writer, but nobody holds it any more
        assert json.loads(lock_path(out).read_text())["pid"] == proc.pid
        assert holder(out) is None
        with Lock.acquire(out):
            assert holder(out)["pid"] == os.getpid()
            assert json.loads(lock_path(out).read_text())["pid"] == os.getpid()
    assert not lock_path(out).exists()


def test_a_held_lock_whose_pid_is_not_yet_written_is_respected(tmp_path):
    # the old lock took an empty lock file for one whose writer died creating it
    out = tmp_path / "out.h5"
    with _child(HOLD_EMPTY, str(lock_path(out))) as proc:
        assert lock_path(out).read_bytes() == b""
        assert holder(out) == {"pid": None, "host": None}
        with pytest.raises(StoreError) as refused:
            Lock.acquire(out)
        message = str(refused.value)
        assert "being written by another drillmc process" in message and "\n" not in message
        assert lock_path(out).read_bytes() == b""  # not taken over, not written
        _kill(proc)
        with Lock.acquire(out):
            assert holder(out)["pid"] == os.getpid()


@pytest.mark.parametrize(
    "content",
    [
        b"",
        b"garbage\x00\xff",
        b'{"pid": 1}',
        b'{"pid": true, "host": "h"}',
        b'{"pid": 999999999, "host": "elsewhere"}',
    ],
)
def test_an_unheld_lock_file_is_taken_over_whatever_it_holds(tmp_path, content):
    out = tmp_path / "out.h5"
    lock_path(out).write_bytes(content)
    assert holder(out) is None
    with Lock.acquire(out):
        assert json.loads(lock_path(out).read_text())["pid"] == os.getpid()
    assert not lock_path(out).exists()


def test_a_forked_child_does_not_keep_a_killed_writers_lock(tmp_path):
    # flock belongs to the open file description, which fork shares: the child must close it
    out = tmp_path / "out.h5"
    with _child(HOLD_AND_FORK, str(out)) as proc:
        grandchild = int(proc.first_line)
        try:
            assert holder(out)["pid"] == proc.pid
            _kill(proc)
            os.kill(grandchild, 0)  # still alive
            assert holder(out) is None
            Lock.acquire(out).release()
        finally:
            os.kill(grandchild, signal.SIGKILL)


def test_a_lock_file_unlinked_between_open_and_flock_is_not_trusted(tmp_path, monkeypatch):
    # a waiter that opened the file of a releasing writer gets the flock of a deleted inode
    out = tmp_path / "out.h5"
    first = Lock.acquire(out)
    real_flock = fcntl.flock
    calls = []

    def flock_after_release(fd, operation):
        if not calls:
            first.release()  # between the waiter's open and its flock
        calls.append(os.fstat(fd).st_nlink)  # 0 once deleted
        return real_flock(fd, operation)

    monkeypatch.setattr(fcntl, "flock", flock_after_release)
    second = Lock.acquire(out)
    monkeypatch.undo()
    try:
        assert calls == [0, 1]  # the deleted file, then a fresh one
        assert os.stat(lock_path(out)).st_ino == os.fstat(second._fd).st_ino
        assert holder(out)["pid"] == os.getpid()
        with pytest.raises(StoreError, match="being written by"):
            Lock.acquire(out)
    finally:
        second.release()
    assert not lock_path(out).exists()


def _hammer(out: Path, counter: Path, rounds: int, go, deadline: float, results) -> None:
    """Once ``go`` is set, take the lock ``rounds`` times, each time adding 1 to ``counter``
    slowly."""
    rng = random.Random(os.getpid())
    inside = counter.with_name("inside")
    done = refused = overlaps = 0
    try:
        if not go.wait(timeout=deadline - time.monotonic()):
            raise TimeoutError("the start was never given")
        while done < rounds and time.monotonic() < deadline:
            try:
                lock = Lock.acquire(out)
            except StoreError:
                refused += 1
                time.sleep(rng.uniform(0, 0.002))
                continue
            try:
                try:
                    os.close(os.open(inside, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
                except FileExistsError:
                    overlaps += 1
                n = int(counter.read_text())
                time.sleep(0.001)
                counter.write_text(str(n + 1))
                inside.unlink(missing_ok=True)
            finally:
                lock.release()
            done += 1
        results.put((done, refused, overlaps, None))
    except BaseException as exc:  # noqa: BLE001  (reported to the parent)
        results.put((done, refused, overlaps, repr(exc)))


def test_forty_processes_never_hold_the_lock_together(tmp_path):
    out, counter = tmp_path / "out.h5", tmp_path / "counter"
    counter.write_text("0")
    n_procs, rounds = 40, 10
    context = multiprocessing.get_context("fork")  # no import per process: fast on 2 cores
    results, go = context.Queue(), context.Event()
    deadline = time.monotonic() + DEADLINE  # a bound on a livelock, far beyond the ~1 s it takes
    procs = [
        context.Process(target=_hammer, args=(out, counter, rounds, go, deadline, results))
        for _ in range(n_procs)
    ]
    for proc in procs:
        proc.start()
    go.set()  # all at once, however long the forks took: they compete
    reports = [results.get(timeout=DEADLINE) for _ in procs]
    for proc in procs:
        proc.join(timeout=DEADLINE)
        assert proc.exitcode == 0
    assert [r[3] for r in reports if r[3] is not None] == []
    assert [r[0] for r in reports] == [rounds] * n_procs  # each took it its number of times
    assert sum(r[2] for r in reports) == 0  # nobody found another holder inside
    assert int(counter.read_text()) == rounds * n_procs
    assert sum(r[1] for r in reports) > 0  # they did compete
    assert holder(out) is None and not lock_path(out).exists()


def test_a_directory_is_refused(tmp_path):
    out = tmp_path / "out.h5"
    lock_path(out).mkdir()
    with pytest.raises(StoreError, match="not a regular file") as refused:
        Lock.acquire(out)
    assert "\n" not in str(refused.value)
    assert holder(out) is None and lock_path(out).is_dir()


@pytest.mark.parametrize("checked", [True, False], ids=["fifo", "fifo-after-the-check"])
def test_a_fifo_is_refused_without_blocking(tmp_path, monkeypatch, checked):
    out = tmp_path / "out.h5"
    os.mkfifo(lock_path(out))
    if not checked:  # it appears between the check of the path and its open
        monkeypatch.setattr("drillmc.lock.check_lock_name", lambda path: None)
    outcome = []

    def attempt() -> None:
        try:
            Lock.acquire(out)
        except StoreError as exc:
            outcome.append(str(exc))
        outcome.append(holder(out))

    thread = threading.Thread(target=attempt, daemon=True)
    thread.start()
    thread.join(timeout=DEADLINE)
    assert not thread.is_alive(), "acquire or holder blocked on the FIFO"
    assert len(outcome) == 2 and "not a regular file" in outcome[0] and outcome[1] is None
    assert "\n" not in outcome[0]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only directory")
def test_an_unwritable_directory_gives_one_line(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        with pytest.raises(StoreError, match="cannot create the lock") as refused:
            Lock.acquire(folder / "out.h5")
        assert "\n" not in str(refused.value)
        assert holder(folder / "out.h5") is None
    finally:
        folder.chmod(0o755)


def test_a_missing_directory_gives_one_line(tmp_path):
    out = tmp_path / "missing" / "out.h5"
    with pytest.raises(StoreError, match="cannot create the lock .*No such file") as refused:
        Lock.acquire(out)
    assert "\n" not in str(refused.value) and holder(out) is None

"""Waiting for a moment a test can observe, never for a span of time.

A test that acts at a moment (a kill, a signal, a second command while a run writes) waits until
the moment is observable (the partial file's done blocks, a file replaced) with a deadline
generous enough for a slow, loaded box, and fails saying what never came. A short sleep between
two looks is fine; a sleep that a test's outcome depends on is not.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

import h5py

from drillmc.store import partial_path

T = TypeVar("T")

#: How long a test waits for an event before it fails [s]: far beyond what any event takes on a
#: box several times slower and busier than a developer's.
DEADLINE = 300.0


def wait_for(
    predicate: Callable[[], T],
    what: str,
    *,
    proc: subprocess.Popen | None = None,
    timeout: float = DEADLINE,
    interval: float = 0.01,
) -> T:
    """The first true value of ``predicate()``, looked at every ``interval`` s.

    Raises
    ------
    AssertionError
        ``proc`` exited first, or ``timeout`` s passed; the message names ``what``.
    """
    deadline = time.monotonic() + timeout
    while True:
        exited = proc is not None and proc.poll() is not None
        value = predicate()
        if value:
            return value
        if exited:
            raise AssertionError(f"the process exited (code {proc.returncode}) before {what}")
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} did not happen within {timeout:.0f} s")
        time.sleep(interval)


def blocks_done(out: Path) -> int:
    """Blocks the partial file of ``out`` records as written (0 while there is none, or while it
    cannot be read yet)."""
    try:
        with h5py.File(partial_path(out), "r", locking=False) as f:
            return int(f["progress/block_done"][:].sum())
    except (OSError, KeyError):
        return 0


def wait_for_blocks(out: Path, n: int, proc: subprocess.Popen | None = None) -> int:
    """Until the partial file of ``out`` records at least ``n >= 1`` written blocks; their
    count then."""

    def enough() -> int:
        done = blocks_done(out)
        return done if done >= n else 0

    return wait_for(enough, f"{n} blocks of {partial_path(out).name} were written", proc=proc)


def replaced(path: Path, inode: int) -> bool:
    """Whether ``path`` is now another file than the one of ``inode`` (a file renamed onto it
    was created while that one still had the name, so its inode differs)."""
    try:
        return os.stat(path).st_ino != inode
    except FileNotFoundError:
        return False


@contextmanager
def stopped(proc: subprocess.Popen) -> Iterator[None]:
    """``proc`` held still (SIGSTOP) inside the block, alive and holding what it holds, so the
    moment a test looks at cannot pass however slow the test is; it continues on leaving."""
    proc.send_signal(signal.SIGSTOP)
    try:
        yield
    finally:
        proc.send_signal(signal.SIGCONT)

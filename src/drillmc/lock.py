"""The single-writer lock of an output file: ``OUT.h5.lock``, flock-held by the writer.

The writer opens ``OUT.h5.lock`` and holds ``flock(LOCK_EX | LOCK_NB)`` on it for as long as it
writes; the file also names the writer (JSON ``{"pid", "host"}``), for the messages only. A
lock is held if and only if the kernel says so, never guessed from the PID: a second writer's
``flock`` fails while the first one lives, at every moment of its life, including before it
has written its PID (then the message says "another drillmc process"). A flock belongs to the
open file description, so two ``open()`` of the lock in one process conflict too, and the fd
is not inherited across ``exec``. Forked children (``multiprocessing`` with ``fork``) close
their copy at once, so that a child outliving a killed writer does not keep its lock.

Release unlinks the file, then closes it. A run that opened the file just before it was
unlinked gets the flock of a deleted file; it sees that the path no longer leads to the inode
it holds and starts again with a fresh file. A writer killed with SIGKILL (or dying any other
way) leaves the file behind, but the kernel drops its flock as the process ends: the file is
then stale, and the next run takes it over (truncates it and writes its own PID).
:func:`holder` tests the lock with a non-blocking shared flock on a separate descriptor, taken
and dropped at once; :meth:`Lock.acquire` retries briefly before refusing, so that such a test
is not mistaken for a writer.

On NFS, Linux (since 2.6.12) emulates ``flock`` with whole-file ``fcntl`` byte-range locks,
which the NFS server arbitrates: a lock held by a process on another host is respected when the
server supports locking (NLM for NFSv3, or NFSv4), but not on a ``nolock`` or
``local_lock=flock`` mount, where locks are local to each client. The PID in the file is only
meaningful on the host it names. The lock is advisory: it keeps out drillmc processes, not other
programs.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import stat
import time
import weakref
from pathlib import Path
from types import TracebackType

from .errors import StoreError

#: Fresh opens of the lock file tried when a releasing writer unlinks it under us.
ATTEMPTS = 20
#: Pauses (s) between the ``flock`` attempts on a busy lock before refusing: a :func:`holder`
#: test holds it for microseconds, a writer for the whole run.
BUSY_WAITS = (0.001, 0.002, 0.004, 0.008, 0.016)

#: Locks this process holds, for closing their descriptors in a forked child.
_HELD: weakref.WeakSet[Lock] = weakref.WeakSet()


def lock_path(path: Path) -> Path:
    """The lock file of output ``path``: ``OUT.h5.lock`` beside ``OUT.h5``."""
    return path.with_name(path.name + ".lock")


def holder(path: Path) -> dict | None:
    """Who holds the lock of output ``path``, without taking it or changing its file.

    Never blocks and never raises: a lock file that is absent, unreadable, not a regular file
    or not flock-held counts as free.

    Returns
    -------
    dict or None
        ``{"pid": int, "host": str}`` of the live writer; ``{"pid": None, "host": None}`` if
        the lock is held but its file does not name the writer yet (it has just taken it), or
        names it unreadably; None if nobody holds it.
    """
    target = lock_path(Path(path))
    owner = None
    for _ in range(3):
        try:
            fd = os.open(target, os.O_RDONLY | os.O_NONBLOCK)  # O_NONBLOCK: a FIFO cannot block
        except OSError:
            return None
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                return None
            if _flock(fd, fcntl.LOCK_SH, waits=()):
                owner = None  # free (our shared flock is dropped by the close below)
            else:
                owner = _read_owner(fd)
            if _is_current(fd, target):
                return owner
            # the file was unlinked (released) and maybe created again: look at the new one
        except OSError:
            return None
        finally:
            os.close(fd)
    return owner


class Lock:
    """Held while a run writes ``path``; :meth:`release` (or the process's end) frees it.

    Take it with :meth:`acquire`; it is also a context manager, released on exit.
    """

    def __init__(self, path: Path) -> None:
        self.output = Path(path)
        self.path = lock_path(self.output)
        self._fd: int | None = None
        self._pid = -1  # the process that took it
        self._inode = (-1, -1)  # (st_dev, st_ino) of the lock file it holds

    @classmethod
    def acquire(cls, path: Path) -> Lock:
        """Take the lock of output ``path``, taking over a stale lock file.

        Raises
        ------
        StoreError
            Another live drillmc process holds it (the message names it), the lock path is not
            a regular file, or the lock file cannot be created or written.
        """
        lock = cls(path)
        for _ in range(ATTEMPTS):
            fd = lock._open()
            kept = False
            try:
                locked = _flock(fd, fcntl.LOCK_EX, waits=BUSY_WAITS, name=lock.path)
                if not _is_current(fd, lock.path):
                    continue  # unlinked by its releasing writer before our flock: start again
                if not locked:
                    raise StoreError(_busy(lock.output, lock.path, _owner_once_written(fd)))
                _write_owner(fd, lock.path)
                info = os.fstat(fd)
                lock._fd, lock._pid, lock._inode = fd, os.getpid(), (info.st_dev, info.st_ino)
                _HELD.add(lock)
                kept = True
                return lock
            finally:
                if not kept:
                    os.close(fd)
        raise StoreError(f"cannot take the lock {str(lock.path)!r}; another run keeps taking it")

    def release(self) -> None:
        """Delete the lock file and drop the lock; does nothing if not held (or released)."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        _HELD.discard(self)
        try:
            if self._pid == os.getpid() and _inode_of(self.path) == self._inode:
                # before the close: a run waiting on this inode then sees it is gone
                self.path.unlink(missing_ok=True)
        except OSError:
            pass  # left behind, the file is stale once closed: the next run takes it over
        finally:
            os.close(fd)

    @property
    def held(self) -> bool:
        """Whether this process still holds the lock through this object."""
        return self._fd is not None

    def __enter__(self) -> Lock:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.release()

    def _open(self) -> int:
        """The lock file opened for writing (a flock needs it on NFS), created if absent."""
        if not _is_regular_or_absent(self.path):
            raise StoreError(_not_regular(self.path))  # not even opened: a device might react
        try:
            # O_NONBLOCK: opening a FIFO must not wait for its other end
            fd = os.open(self.path, os.O_CREAT | os.O_RDWR | os.O_NONBLOCK, 0o644)
        except OSError as exc:
            if not _is_regular_or_absent(self.path):
                raise StoreError(_not_regular(self.path)) from None
            raise StoreError(f"cannot create the lock {str(self.path)!r}: {exc}") from None
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                raise StoreError(_not_regular(self.path))
        except BaseException:
            os.close(fd)
            raise
        return fd


def _owner_once_written(fd: int, wait: float = 0.005, tries: int = 20) -> dict:
    """The holder's PID and host, waiting up to ``wait * tries`` seconds for a holder that has
    just taken the lock to write them (it does so straight after its flock)."""
    owner = _read_owner(fd)
    for _ in range(tries):
        if owner["pid"] is not None:
            break
        time.sleep(wait)
        owner = _read_owner(fd)
    return owner


def _flock(fd: int, operation: int, waits: tuple[float, ...], name: Path | None = None) -> bool:
    """Try ``flock(operation | LOCK_NB)``, again after each of ``waits``; whether it was taken."""
    for wait in (*waits, None):
        try:
            fcntl.flock(fd, operation | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if wait is None:
                return False
            time.sleep(wait)
        except OSError as exc:
            if name is None:
                raise
            raise StoreError(f"cannot lock {str(name)!r}: {exc}") from None
    return False


def _inode_of(path: Path) -> tuple[int, int] | None:
    """``(st_dev, st_ino)`` of ``path``, or None if it does not exist (or cannot be read)."""
    try:
        info = os.stat(path)
    except OSError:
        return None
    return info.st_dev, info.st_ino


def _is_current(fd: int, path: Path) -> bool:
    """Whether ``path`` still leads to the file open as ``fd`` (not unlinked or replaced)."""
    info = os.fstat(fd)
    return _inode_of(path) == (info.st_dev, info.st_ino)


def _is_regular_or_absent(path: Path) -> bool:
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return True


def _read_owner(fd: int) -> dict:
    """The writer named in the lock file open as ``fd``; ``None`` values if it names none."""
    try:
        info = json.loads(os.pread(fd, 4096, 0))
        pid, host = info["pid"], info["host"]
    except (OSError, ValueError, KeyError, TypeError):
        return {"pid": None, "host": None}  # empty (just taken), or not ours
    if type(pid) is not int or pid <= 0 or not isinstance(host, str):
        return {"pid": None, "host": None}
    return {"pid": pid, "host": host}


def _write_owner(fd: int, name: Path) -> None:
    """Name this process in the lock file open (and flock-held) as ``fd``."""
    data = json.dumps({"pid": os.getpid(), "host": socket.gethostname()}).encode()
    try:
        os.ftruncate(fd, 0)
        written = 0
        while written < len(data):
            written += os.pwrite(fd, data[written:], written)
    except OSError as exc:
        raise StoreError(f"cannot write the lock {str(name)!r}: {exc}") from None


def writer_name(owner: dict) -> str:
    """The holder :func:`holder` found, in words: ``drillmc process 123 on host``."""
    if owner["pid"] is None:
        return "another drillmc process (it has not written its PID yet)"
    return f"drillmc process {owner['pid']} on {owner['host']}"


def _busy(output: Path, name: Path, owner: dict) -> str:
    """The one-line refusal of a second writer of ``output``, naming the first if known."""
    return (
        f"{str(output)!r} is being written by {writer_name(owner)}; wait for it to finish or "
        f"stop it (its lock: {str(name)!r})"
    )


def _not_regular(name: Path) -> str:
    return (
        f"the lock {str(name)!r} is not a regular file (a directory, FIFO or device?); "
        "remove it, or write the output elsewhere"
    )


def _forget_in_child() -> None:
    """In a forked child: close the inherited descriptors of the parent's locks, unlocked.

    Closing (not ``LOCK_UN``) leaves the parent's flock alone, which holds while any
    descriptor of its open file lives; afterwards only the parent keeps it.
    """
    for lock in list(_HELD):
        fd, lock._fd = lock._fd, None
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass
    _HELD.clear()


os.register_at_fork(after_in_child=_forget_in_child)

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

The lock file is never reached through a link: it is opened with ``O_NOFOLLOW`` and refused
unless it is a regular file with no other name (a symbolic link, dangling or not, a hard link
to another file, a FIFO, a directory or a device are refused in one line, never written), so a
lock can only ever change its own file. A command refused after it created the lock file (a
full disk refusing the PID) removes it again: no refused command leaves a lock file behind.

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
from .files import file_kind, mode_at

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
            # O_NONBLOCK: a FIFO cannot block; O_NOFOLLOW: a link is not a lock
            fd = os.open(target, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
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
            fd, created = lock._open()
            kept = locked = busy = False
            try:
                locked = _flock(fd, fcntl.LOCK_EX, waits=BUSY_WAITS, name=lock.path)
                busy = not locked
                if not _is_current(fd, lock.path):
                    continue  # unlinked by its releasing writer before our flock: start again
                if busy:
                    raise StoreError(_busy(lock.output, lock.path, _owner_once_written(fd)))
                _write_owner(fd, lock.path)
                info = os.fstat(fd)
                lock._fd, lock._pid, lock._inode = fd, os.getpid(), (info.st_dev, info.st_ino)
                _HELD.add(lock)
                kept = True
                return lock
            finally:
                if not kept:
                    # refused after taking it, or after creating it when flock itself failed
                    # (a full disk refusing the PID, a signal): the file goes too; one that a
                    # live writer holds (busy) is its
                    if (locked or (created and not busy)) and _is_current(fd, lock.path):
                        _unlink_quietly(lock.path)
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

    def _open(self) -> tuple[int, bool]:
        """The lock file opened for writing (a flock needs it on NFS), created if absent, never
        through a link; and whether this call created it."""
        check_lock_name(self.output)  # not even opened: a device might react
        created = True
        try:
            # O_EXCL first, to know whether the file is ours to remove on a refusal; O_NOFOLLOW:
            # never through a link; O_NONBLOCK: opening a FIFO must not wait for its other end
            try:
                fd = os.open(
                    self.path,
                    os.O_CREAT | os.O_EXCL | os.O_RDWR | os.O_NOFOLLOW | os.O_NONBLOCK,
                    0o644,
                )
            except FileExistsError:
                created = False
                fd = os.open(
                    self.path, os.O_CREAT | os.O_RDWR | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644
                )
        except OSError as exc:
            check_lock_name(self.output)  # replaced under us by a link, FIFO, ...: say so
            raise StoreError(
                f"cannot create the lock {str(self.path)!r}: {exc.strerror or exc}"
            ) from None
        try:
            info = os.fstat(fd)
            if not stat.S_ISREG(info.st_mode):
                raise StoreError(_not_regular(self.path, file_kind(info.st_mode)))
            if info.st_nlink > 1:
                raise StoreError(_not_regular(self.path, "a hard link to another file"))
        except BaseException:
            os.close(fd)
            raise
        return fd, created


def check_lock_name(path: Path) -> None:
    """Refuse, before any work, an output ``path`` whose lock file could not be drillmc's: its
    name too long, or something there that is not a regular file of its own (a symbolic link,
    dangling or not, a hard link to another file, a FIFO, a directory, a device). Looks only
    (``lstat``); creates nothing.

    Raises
    ------
    StoreError
        One line naming the lock and what is there.
    """
    target = lock_path(Path(path))
    mode = mode_at(target)
    if mode is None:
        return
    if not stat.S_ISREG(mode):
        raise StoreError(_not_regular(target, file_kind(mode)))
    try:
        links = os.lstat(target).st_nlink
    except OSError:
        return  # gone since: the open says what is there
    if links > 1:
        raise StoreError(_not_regular(target, "a hard link to another file"))


def _unlink_quietly(path: Path) -> None:
    try:
        path.unlink(missing_ok=True)
    except OSError:
        pass  # left behind, it is stale once closed: the next run takes it over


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
    """``(st_dev, st_ino)`` of the name ``path`` itself (a link not followed), or None if it
    does not exist (or cannot be read)."""
    try:
        info = os.lstat(path)
    except OSError:
        return None
    return info.st_dev, info.st_ino


def _is_current(fd: int, path: Path) -> bool:
    """Whether ``path`` still leads to the file open as ``fd`` (not unlinked or replaced)."""
    info = os.fstat(fd)
    return _inode_of(path) == (info.st_dev, info.st_ino)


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
        raise StoreError(f"cannot write the lock {str(name)!r}: {exc.strerror or exc}") from None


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


def _not_regular(name: Path, what: str) -> str:
    return (
        f"the lock {str(name)!r} is {what}, not a regular file of its own; drillmc never "
        "writes a lock through it: remove it, or write the output elsewhere"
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

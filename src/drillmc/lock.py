"""The single-writer lock of an output file: ``OUT.h5.lock``, holding the writer's PID and host.

Created with ``O_EXCL``, so two runs cannot both hold it. A lock whose process is gone (a run
killed with SIGKILL) is stale and taken over; a lock held by a live process refuses the second
writer, ``--force`` included. A lock from another host cannot be checked and is respected.
"""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

from .errors import StoreError


def lock_path(path: Path) -> Path:
    return path.with_name(path.name + ".lock")


def holder(path: Path) -> dict | None:
    """Who holds the lock of output ``path``: ``{"pid", "host"}``, or None if free or stale."""
    try:
        info = json.loads(lock_path(path).read_text())
        pid, host = int(info["pid"]), str(info["host"])
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError):
        return None  # unreadable: a writer died while creating it
    if host == socket.gethostname() and not _alive(pid):
        return None
    return {"pid": pid, "host": host}


class Lock:
    """Held while a run writes ``path``; :meth:`release` (or process exit by a signal) frees it."""

    def __init__(self, path: Path) -> None:
        self.path = lock_path(path)

    @classmethod
    def acquire(cls, path: Path) -> Lock:
        """Take the lock of output ``path``, taking over a stale one.

        Raises
        ------
        StoreError
            Another live drillmc process holds it.
        """
        lock = cls(path)
        for _ in range(3):
            try:
                fd = os.open(lock.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                owner = holder(path)
                if owner is not None:
                    raise StoreError(
                        f"{str(path)!r} is being written by drillmc process {owner['pid']} on "
                        f"{owner['host']}; wait for it to finish or stop it (its lock: "
                        f"{str(lock.path)!r})"
                    ) from None
                lock.path.unlink(missing_ok=True)  # stale: its process is gone
                continue
            except OSError as exc:
                raise StoreError(f"cannot create the lock {str(lock.path)!r}: {exc}") from None
            with os.fdopen(fd, "w") as handle:
                json.dump({"pid": os.getpid(), "host": socket.gethostname()}, handle)
            return lock
        raise StoreError(f"cannot take the lock {str(lock.path)!r}; another run keeps taking it")

    def release(self) -> None:
        self.path.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True

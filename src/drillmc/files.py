"""Files on disk as drillmc meets them: what kind a path is, HDF5 opened for reading, HDF5's
errors in a line, and making a rename durable.

A name is looked at with ``lstat`` (:func:`mode_at`): a symbolic link is a link, never what it
leads to, and a name the file system cannot hold (too long) is said in one line before any
work is done.
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Iterable
from pathlib import Path

import h5py

from .errors import StoreError

#: What h5py raises for a damaged file or a missing object (beside its own messages).
H5_ERRORS = (OSError, KeyError, RuntimeError, ValueError, TypeError, AttributeError)


def mode_at(path: Path) -> int | None:
    """``st_mode`` of the name ``path`` itself (a symbolic link is not followed), ``None`` if
    nothing is there.

    Raises
    ------
    StoreError
        The name cannot be looked at: too long for the file system, a directory on its way
        that is not one or cannot be searched (one line).
    """
    try:
        return os.lstat(path).st_mode
    except FileNotFoundError:
        return None
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            longest = max((len(os.fsencode(part)) for part in Path(path).parts), default=0)
            raise StoreError(
                f"cannot write {str(path)!r}: the name is too long for the file system "
                f"({longest} bytes; drillmc adds suffixes such as .partial and .lock to "
                "output names); give a shorter name"
            ) from None
        raise StoreError(f"cannot write {str(path)!r}: {exc.strerror}") from None


def is_regular(path: str | Path) -> bool:
    """Whether ``path`` (a link followed) is a regular file: what may be opened without the
    risk of blocking on a FIFO or reading a device. Never raises."""
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except (OSError, ValueError):
        return False


def open_for_reading(path: Path) -> h5py.File:
    """An HDF5 file opened read-only, without HDF5's file lock (so that a run being written can
    be inspected: its layout never changes after creation, and drillmc's own lock keeps writers
    apart).

    Raises
    ------
    StoreError
        Missing, not a regular file, or not HDF5.
    """
    if not os.path.lexists(path):
        raise StoreError(f"{str(path)!r} does not exist")
    if not is_regular(path):  # a FIFO is never opened: it would block
        try:
            what = file_kind(os.stat(path).st_mode)
        except OSError:
            what = "a symbolic link that leads to no file"
        raise StoreError(f"{str(path)!r} is {what}, not a regular file")
    try:
        return h5py.File(path, "r", locking=False)
    except OSError as exc:
        raise StoreError(f"{str(path)!r} is not a readable HDF5 file ({reason(exc)})") from None


def reason(exc: BaseException) -> str:
    """The OS's words for an HDF5 write failure (its messages run over several lines)."""
    text = str(exc)
    for marker in ("error message = '", "errno = "):
        if marker in text:
            tail = text.split(marker, 1)[1]
            return tail.split("'", 1)[0] if marker.endswith("'") else f"errno {tail.split(',')[0]}"
    return " ".join(text.split())


def file_kind(mode: int) -> str:
    """A file type in words, from ``st_mode``."""
    for test, words in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISLNK, "a symbolic link"),
    ):
        if test(mode):
            return words
    return "not a regular file"


def sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, hex (a fit's ``source_digest`` of its record)."""
    import hashlib  # noqa: PLC0415

    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def fsync_directory(directory: Path) -> None:
    """Make a rename in ``directory`` durable (where the file system allows it)."""
    try:
        fd = os.open(directory if str(directory) else ".", os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems cannot fsync a directory; the rename is still atomic
    finally:
        os.close(fd)


def check_not_input(outputs: Iterable[str | Path], inputs: Iterable[str | Path | None]) -> None:
    """Refuse, before any work and whatever ``--force`` says, an output that is one of the
    command's own inputs: the same name once resolved (symbolic links followed), or the same
    file (``st_dev``, ``st_ino``: a hard link, or a link to it). Every command that reads files
    and writes one calls it with all of both (``None`` inputs are skipped).

    Raises
    ------
    StoreError
        One line naming the output and the input it is.
    """
    known = [(Path(p), _identity(p), _resolved(p)) for p in inputs if p is not None]
    for out in map(Path, outputs):
        ident, resolved = _identity(out), _resolved(out)
        for path, theirs, where in known:
            if (ident is not None and ident == theirs) or (
                resolved is not None and resolved == where
            ):
                same = "" if resolved == where else " (the same file by another name)"
                raise StoreError(
                    f"cannot write {str(out)!r}: it is the command's input {str(path)!r}"
                    f"{same}, and no output replaces an input, {{force}} or not; give the "
                    "output another name",
                    refers=("force",),
                )


def _identity(path: str | Path) -> tuple[int, int] | None:
    """``(st_dev, st_ino)`` of the file ``path`` leads to (``None``: nothing there)."""
    try:
        info = os.stat(path)
    except (OSError, ValueError):
        return None
    return info.st_dev, info.st_ino


def _resolved(path: str | Path) -> Path | None:
    try:
        return Path(path).resolve()
    except (OSError, RuntimeError, ValueError):
        return None

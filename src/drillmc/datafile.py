"""A user's data file (a configuration, a parameter table, a measured record), read the one way
drillmc reads any file it is given.

- **One rule for a relative path**: a path given on the command line (or to a function) is
  relative to the working directory; a path written in a file is relative to that file's
  directory (:func:`absolute`). It is applied once, where the path enters, and the file is then
  named by its resolved absolute path (:func:`resolve`), which is what a result stores.
- **Only a regular file is opened** (:func:`open_regular`): a FIFO, whose opening would wait for
  a writer, a device or a directory is refused unread.
- **Read once** (:func:`read`): the file's bytes are read in one pass, after their memory is
  counted (:func:`drillmc.resources.check_data`); the SHA-256 a result stores is of those
  bytes, and everything drillmc takes from the file is parsed from them, so the digest is of
  what was used even if the file changes meanwhile.
- **A CSV table of numbers** (:func:`read_csv`): a header of column names, then one row of
  numbers a line, separated by commas. A UTF-8 byte-order mark is stripped; empty lines are
  skipped; anything else is refused in one line naming the first bad line.
"""

from __future__ import annotations

import hashlib
import io
import math
import os
import stat
import warnings
from array import array
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import resources
from .errors import ConfigError

#: What a path that is not a regular file is, by its mode.
_FILE_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
)


def _shown(value: Any) -> str:
    """A user's path for a message: its ``repr``, abbreviated if long."""
    text = repr(str(value))
    return text if len(text) <= 200 else text[:97] + "..." + text[-100:]


def absolute(path: str, base: Path | None = None) -> str:
    """``path`` made absolute against ``base`` (the working directory if ``None``), without
    looking at the file system: the one rule for a relative path (a path written in a file
    has the file's directory as ``base``; one given on the command line, none)."""
    if os.path.isabs(path):
        return path
    return os.path.join(os.path.abspath(base) if base is not None else os.getcwd(), path)


def resolve(path: str | Path, key: str) -> Path:
    """The absolute path of ``path`` (relative: to the working directory) with its symbolic
    links resolved: the name a result stores.

    Raises
    ------
    ConfigError
        Keyed ``key``: the path holds a NUL character, loops through links, or is not UTF-8
        (a result stores it as UTF-8 text).
    """
    try:
        resolved = Path(path).resolve()
    except ValueError:  # an embedded NUL
        raise ConfigError(key, f"{_shown(path)} is not a usable path (a NUL character)") from None
    except (OSError, RuntimeError) as exc:  # a loop of links
        raise ConfigError(key, f"{_shown(path)} is not a usable path: {exc}") from None
    try:
        str(resolved).encode("utf-8")
    except UnicodeEncodeError:
        raise ConfigError(
            key,
            f"{_shown(path)} is not a UTF-8 path; a result stores the path it read as UTF-8 "
            "text: rename the file",
        ) from None
    return resolved


def open_regular(path: str | Path, key: str, what: str) -> int:
    """Open ``path`` to read (a file descriptor), refusing anything but a regular file unread.

    The path is examined (``os.stat``) before it is opened, so a FIFO, whose opening would wait
    for a writer, is never opened; the file opened is examined again (``os.fstat``, opened
    non-blocking and without becoming a controlling terminal), so a path swapped in between is
    refused too.

    Parameters
    ----------
    path
        The file (a symbolic link is followed).
    key
        The setting or option that named it, for the error.
    what
        What it should be, e.g. ``"a CSV file"``.

    Raises
    ------
    ConfigError
        The path does not exist, cannot be opened, or is not a regular file.
    """
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise ConfigError(key, f"file {_shown(path)} does not exist") from None
    except OSError as exc:
        raise ConfigError(key, f"cannot read {_shown(path)}: {exc}") from None
    except ValueError:  # an embedded NUL
        raise ConfigError(key, f"{_shown(path)} is not a usable path (a NUL character)") from None
    _refuse_irregular(mode, path, key, what)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise ConfigError(key, f"cannot read {_shown(path)}: {exc}") from None
    try:
        _refuse_irregular(os.fstat(fd).st_mode, path, key, what)
        if flags & getattr(os, "O_NONBLOCK", 0):
            os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd


def _refuse_irregular(mode: int, path: str | Path, key: str, what: str) -> None:
    if stat.S_ISREG(mode):
        return
    kind = next((name for test, name in _FILE_KINDS if test(mode)), "not a file")
    raise ConfigError(key, f"{_shown(path)} is not a regular file ({kind}); give {what}")


@dataclass(frozen=True)
class DataFile:
    """A file's bytes as read once, with their SHA-256."""

    name: str
    """The path as the user gave it (for messages)."""
    path: str
    """Its absolute path, links resolved (what a result stores)."""
    digest: str
    """The SHA-256 of :attr:`data`, hex."""
    data: bytes

    @property
    def shown(self) -> str:
        """The path as given, quoted, for a message."""
        return _shown(self.name)


def read(
    path: str | Path, key: str, what: str, *, largest: int | None = None, why: str = ""
) -> DataFile:
    """Read a regular file's bytes once (``path`` relative: to the working directory).

    Parameters
    ----------
    key, what
        As for :func:`open_regular`.
    largest
        Refuse a file of more bytes than this, unread (``why`` says why, after the size);
        ``None``: as large as memory allows (:func:`drillmc.resources.check_data`).

    Raises
    ------
    ConfigError
        As :func:`resolve` and :func:`open_regular`; the file is too large, or cannot be read.
    """
    resolved = resolve(path, key)
    fd = open_regular(resolved, key, what)
    try:
        size = os.fstat(fd).st_size
        if largest is not None and size > largest:
            raise ConfigError(key, f"{_shown(path)} is larger than {largest // 2**20} MiB{why}")
        if largest is None:  # else the cap bounds it
            resources.check_data(f"reading {_shown(path)}", size, key=key)
        with open(fd, "rb", closefd=False) as handle:
            data = handle.read() if largest is None else handle.read(largest + 1)
    except OSError as exc:
        raise ConfigError(key, f"cannot read {_shown(path)}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    if largest is not None and len(data) > largest:  # it grew after fstat
        raise ConfigError(key, f"{_shown(path)} is larger than {largest // 2**20} MiB{why}")
    return DataFile(str(path), str(resolved), hashlib.sha256(data).hexdigest(), data)


def text(file: DataFile, key: str) -> str:
    """A file's bytes as UTF-8 text, a byte-order mark stripped.

    Raises
    ------
    ConfigError
        Naming the first line that is not UTF-8.
    """
    try:
        return file.data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = file.data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(key, f"{file.shown} line {line} is not UTF-8 text") from None


# --------------------------------------------------------------------------------------------
# CSV tables of numbers


@dataclass(frozen=True)
class Table:
    """A CSV table of numbers: its column names and its values, one row a line."""

    names: tuple[str, ...]
    values: np.ndarray
    """``(rows, len(names))`` float64."""
    file: DataFile
    header_line: int
    """The header's line number (1-based)."""

    def column(self, name: str) -> np.ndarray:
        """One column's values (a view of :attr:`values`)."""
        return self.values[:, self.names.index(name)]

    def where(self, row: int) -> str:
        """Where row ``row`` (0-based) is, for a message: ``'p.csv' line 7 (row 6)``."""
        wanted, n = row + 1, 0
        for number, line in enumerate(_lines(self.file.data), start=1):
            if number > self.header_line and line.strip():
                n += 1
                if n == wanted:
                    return f"{self.file.shown} line {number} (row {wanted})"
        return f"{self.file.shown} row {wanted}"  # not reached for a row of the table


def read_csv(file: DataFile, key: str, header: str) -> Table:
    """Parse a CSV table of numbers from a file's bytes (see the module).

    Parameters
    ----------
    key
        The option or setting that named the file, for the errors.
    header
        What the header should name, for the errors (e.g. ``"parameter names"``).

    Raises
    ------
    ConfigError
        Keyed ``key``, in one line naming the first bad line: not UTF-8, a comment or numbers
        where the header should be, an empty or repeated column name, a row of another number
        of values than the header names, a value that is not a number; the file is empty or
        has no rows; or its values would not fit in memory.
    """
    data = file.data
    lines = _lines(data)
    number, first = 0, ""
    try:
        for number, first in enumerate(lines, start=1):  # noqa: B007  (the header's line)
            if first.strip():
                break
        else:
            raise ConfigError(key, f"{file.shown} is empty; expected a header of {header}")
    except UnicodeDecodeError:
        raise _not_utf8(file, key) from None
    names = _header(file, key, header, number, first)
    # the memory of the values, counted before they are parsed: one row a line at most
    rows = max(data.count(b"\n"), data.count(b"\r")) + 1 - number
    resources.check_data(f"reading {file.shown}", len(data), max(rows, 0) * len(names), key=key)
    values = _parse_fast(lines, len(names))
    if values is None:  # a line numpy refused, or one it cannot say where: read it line by line
        values = _parse_slowly(file, key, names, number)
    if not len(values):
        raise ConfigError(key, f"{file.shown} has a header but no rows")
    return Table(names, values, file, number)


def _lines(data: bytes) -> io.TextIOWrapper:
    """The bytes as lines of text (UTF-8, a byte-order mark stripped, any line ending)."""
    return io.TextIOWrapper(io.BytesIO(data), encoding="utf-8-sig", newline=None)


def _not_utf8(file: DataFile, key: str) -> ConfigError:
    for number, raw in enumerate(io.BytesIO(file.data), start=1):
        try:
            raw.decode("utf-8")
        except UnicodeDecodeError:
            return ConfigError(key, f"{file.shown} line {number} is not UTF-8 text")
    return ConfigError(key, f"{file.shown} is not UTF-8 text")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _header(file: DataFile, key: str, header: str, number: int, line: str) -> tuple[str, ...]:
    at = f"{file.shown} line {number}"
    if line.lstrip().startswith("#"):
        raise ConfigError(
            key,
            f"{at} is a comment ({_cell(line.strip())}); the first line must "
            f"be the header of {header}, without '#'",
        )
    names = tuple(cell.strip() for cell in line.split(","))
    if all(_is_number(name) for name in names):
        raise ConfigError(
            key,
            f"{at} holds numbers ({_cell(line.strip())}), not a header; the "
            f"first line must be the header of {header}",
        )
    for j, name in enumerate(names):
        if not name:
            raise ConfigError(key, f"{at}, the header, has an empty column name (column {j + 1})")
        if name in names[:j]:
            raise ConfigError(key, f"{at}, the header, names {_cell(name)} twice")
    return names


def _parse_fast(lines: io.TextIOWrapper, n_columns: int) -> np.ndarray | None:
    """The rows after the header, parsed by numpy into one array (no copy of the text), or
    ``None`` if numpy refuses a line or the rows are not as wide as the header."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": no rows, said after
            values = np.loadtxt(lines, delimiter=",", comments=None, dtype=np.float64, ndmin=2)
    except (ValueError, UnicodeDecodeError):
        return None
    if len(values) and values.shape[1] != n_columns:
        return None
    return values.reshape(-1, n_columns)


def _parse_slowly(file: DataFile, key: str, names: tuple[str, ...], header: int) -> np.ndarray:
    """The rows after the header, line by line: the values, or the first bad line refused."""
    out = array("d")
    row = 0
    lines = _lines(file.data)
    try:
        for number, line in enumerate(lines, start=1):
            if number <= header or not line.strip():
                continue
            row += 1
            cells = line.strip().split(",")
            at = f"{file.shown} line {number} (row {row})"
            if len(cells) != len(names):
                hint = (
                    "; a decimal comma would do this: write numbers with a decimal point '.'"
                    if len(cells) > len(names)
                    else ""
                )
                raise ConfigError(
                    key,
                    f"{at} has {len(cells)} values, but the header (line "
                    f"{header}) names {len(names)}{hint}",
                )
            for name, cell in zip(names, cells, strict=True):
                try:
                    out.append(float(cell))
                except ValueError:
                    raise ConfigError(
                        key, f"{at}, column {_cell(name)}: {_cell(cell.strip())} is not a number"
                    ) from None
    except UnicodeDecodeError:
        raise _not_utf8(file, key) from None
    return np.frombuffer(out, dtype=np.float64).reshape(-1, len(names))


def _cell(text: str) -> str:
    """A cell or a line of a user's file for a message, abbreviated if long."""
    return repr(text) if len(text) <= 60 else repr(text[:57]) + "..."


def check_values(
    values: np.ndarray,
    key: str,
    *,
    where: Callable[[int], str],
    label: str,
    largest: float = math.inf,
) -> None:
    """Refuse values of which one is not finite, or of magnitude above ``largest``, naming the
    first (``where(row)`` says where row ``row`` is, e.g. :meth:`Table.where`; ``label`` what
    the values are, e.g. ``"column 'time'"``).

    Raises
    ------
    ConfigError
        Keyed ``key``.
    """
    with np.errstate(all="ignore"):
        bad = ~(np.abs(values) <= largest)
    if bad.any():
        row = int(np.argmax(bad))
        value = float(values[row])
        within = f" of magnitude at most {largest:g}" if math.isfinite(largest) else ""
        what = "out of range" if math.isfinite(value) else "not a finite number"
        raise ConfigError(
            key,
            f"{where(row)}, {label}: {value!r} is {what}; the values must be "
            f"finite numbers{within}",
        )

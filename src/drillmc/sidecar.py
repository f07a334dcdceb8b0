"""Analysis files: what is computed from a complete result, in a file of its own beside it.

A complete result file (``OUT.h5``) is never opened for writing again. Every analysis of it
(``drillmc post``, a sweep's map, a sensitivity study, a fit, a comparison) is a file of its own,
``OUT.<kind>.h5`` beside it (``OUT.post.h5``), written by one discipline:

- the whole file is built in memory first (an HDF5 file image: HDF5 never touches the disk, so
  a full disk or a kill cannot leave it half-made), then written to ``OUT.<kind>.h5.partial``
  with plain ``write`` calls, ``fsync``-ed, renamed over the name and the directory
  ``fsync``-ed: a reader sees the earlier analysis whole, or the new one whole, never a mix;
- a lock (:mod:`drillmc.lock`) keeps two writers of the same analysis apart;
- **the name rule**: at its name (``OUT.<kind>.h5``, derived from the result's, not given by
  the user) an analysis replaces only an earlier analysis of the same kind and the same source;
  anything else there (a complete result, an analysis of another kind or source, any other
  file, a symbolic link, a FIFO) is refused in one line, and every name it writes (the file, its
  ``.partial`` and ``.lock``) is checked by :func:`check_output` before any work is done. The
  ``.partial`` and the lock are drillmc's own: never written through a link;
- the file names its **source**: its file name (beside it), and a digest of its identity (the
  stored configuration, the drillmc version that wrote it and the CRC32 of every block), so an
  analysis whose result was rerun, replaced or damaged is refused, not silently shown;
- its datasets sit at the root with units, long names and dimension scales, so that
  ``xarray.open_dataset("OUT.post.h5", engine="h5netcdf")`` or ``ncdump`` show everything with
  no group to name; the root attribute ``content_crc32`` covers every dataset's bytes.

Root attributes: ``drillmc_kind`` (e.g. ``"post"``), ``drillmc_version``, ``source``,
``source_digest``, ``content_crc32``, those the analysis adds, and, written last, ``checksums``
(:mod:`drillmc.checksums`): the CRC32 of every other root attribute, every dataset and every
dataset's units and long name, by name, so that a flipped bit in any of them (a fit's ``cost``)
is refused naming it. A file written before ``checksums`` has its datasets' ``content_crc32``
only.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import shutil
import stat
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from . import checksums
from ._version import __version__
from .errors import StoreError
from .files import (
    H5_ERRORS,
    file_kind,
    fsync_directory,
    is_regular,
    mode_at,
    open_for_reading,
    reason,
    sha256,
)
from .lock import Lock, check_lock_name

if TYPE_CHECKING:
    from .config import Config

PARTIAL = ".partial"
#: Bytes per ``write`` call when a file image goes to disk.
WRITE_BYTES = 1 << 20
#: Free space kept beyond the file itself (the lock file, the file system's own blocks) [bytes].
SPACE_MARGIN = 64 * 1024


@dataclass(frozen=True)
class Variable:
    """A dataset of an analysis file: dimension names, data, units, long name.

    A variable whose only dimension is its own name becomes a dimension scale; any other
    dimension must name such a scale in the same file.
    """

    dims: tuple[str, ...]
    data: np.ndarray
    units: str
    long_name: str


def sidecar_path(result: str | Path, kind: str) -> Path:
    """Where the ``kind`` analysis of result ``result`` lives: ``OUT.h5`` -> ``OUT.<kind>.h5``.

    Raises
    ------
    StoreError
        ``result`` names no file (``""``, ``.``, a directory's ``dir/``).
    """
    result = Path(result)
    stem = result.name
    if stem in ("", ".", ".."):
        raise StoreError(f"{str(result)!r} is not a file name: give the result's, e.g. OUT.h5")
    for suffix in (".h5", ".hdf5"):
        if stem.endswith(suffix):
            stem = stem[: -len(suffix)]
            break
    return result.with_name(f"{stem}.{kind}.h5")


def content_crc32(variables: Mapping[str, np.ndarray]) -> int:
    """CRC32 over the datasets' names and bytes, in name order (strings as UTF-8)."""
    crc = 0
    for name in sorted(variables):
        crc = zlib.crc32(name.encode(), crc)
        data = np.asarray(variables[name])
        if data.dtype.kind in "OUS":
            for item in data.ravel():
                text = item.decode() if isinstance(item, bytes) else str(item)
                crc = zlib.crc32(text.encode() + b"\0", crc)
        else:
            crc = zlib.crc32(np.ascontiguousarray(data), crc)
    return crc


def write_sidecar(
    path: str | Path,
    kind: str,
    source: str | Path,
    source_digest: str,
    variables: Mapping[str, Variable],
    attrs: Mapping[str, Any],
    *,
    replace: bool | None = None,
    locked: bool = False,
) -> Path:
    """Write the analysis file ``path`` of ``source`` whole, crash-safely (see the module).

    ``locked``: the caller holds ``path``'s lock already (``drillmc compare``, which takes it
    before it writes anything); else it is taken here.

    ``replace`` says what may be at ``path`` already (checked before the file is built and
    again under the lock, so that of two racing writers the rule holds for both):

    - ``None`` (``path`` is derived from the source's name, ``OUT.<kind>.h5``): only an
      earlier analysis of the same ``kind`` and ``source`` (:func:`check_output`);
    - ``True`` (a name the user gave, with ``--force``): any regular file, or a symbolic link
      (replaced itself, never its target);
    - ``False`` (a name the user gave): nothing.

    Returns
    -------
    Path
        ``path``, now complete.

    Raises
    ------
    StoreError
        The name holds what may not be replaced, another process writes it, or the disk
        refuses it (the earlier analysis, if any, is left as it was).
    """
    path = Path(path)
    check_output(path, kind, source, replace=replace)
    image = _image(kind, source, source_digest, variables, attrs)
    with contextlib.nullcontext() if locked else Lock.acquire(path):
        check_output(path, kind, source, replace=replace)  # again: it cannot change now
        replace_whole(path, image)
    return path


def replace_whole(path: str | Path, data: bytes) -> None:
    """Put ``data`` at ``path`` whole (a caller holds ``path``'s lock): written into
    ``path.partial`` (a leftover or a link there removed, never written through), ``fsync``-ed,
    renamed over ``path`` and the directory ``fsync``-ed; a failure removes the partial and
    leaves what was at ``path``.

    Raises
    ------
    StoreError
        Too little free space, or the disk refuses it (nothing was changed).
    """
    path = Path(path)
    partial = path.with_name(path.name + PARTIAL)
    parent = path.parent if str(path.parent) else Path(".")
    if len(data) + SPACE_MARGIN > shutil.disk_usage(parent).free:
        raise StoreError(_write_failure(path, len(data), OSError(errno.ENOSPC, "")))
    try:
        _write_image(partial, data)
        os.replace(partial, path)
        fsync_directory(parent)
    except OSError as exc:
        _remove_partial(partial)
        raise StoreError(_write_failure(path, len(data), exc)) from None
    except BaseException:
        _remove_partial(partial)
        raise


def check_output(
    path: str | Path, kind: str, source: str | Path, *, replace: bool | None = None
) -> None:
    """Every check the writing of the ``kind`` analysis of ``source`` into ``path`` can fail
    before the analysis is computed (nothing is created): what is at ``path`` (``replace`` as
    :func:`write_sidecar`'s: by default only an earlier analysis of the same kind and source),
    the names of its ``.partial`` and lock (the file system can hold them, nothing but a
    regular file or a link there), and a directory to write into.

    Raises
    ------
    StoreError
        One line naming the file and what is wrong.
    """
    from .store import check_writable  # noqa: PLC0415  (the store reads no analysis)

    path = Path(path)
    mode = mode_at(path)
    if mode is not None and replace is None:
        if not stat.S_ISREG(mode):
            raise StoreError(_not_replaced(path, kind, source, file_kind(mode)))
        found = _what_is(path)
        if found != (kind, Path(source).name):
            raise StoreError(_not_replaced(path, kind, source, _in_words(found)))
    elif mode is not None and not replace:
        raise StoreError(
            f"{str(path)!r} exists; give {{replace}} to replace it", refers=("replace",)
        )
    check_writable(path, force=True)  # what kind of file, the directory, the name's length
    check_writable(path.with_name(path.name + PARTIAL), force=True)  # its own, never followed
    check_lock_name(path)


def study_analysis(
    output: Path, config: Config, names: Mapping[str, str] | None = None
) -> tuple[Path, str] | None:
    """The analysis file a study's ``resume`` writes beside ``output``, and what is there
    (looked at without opening anything but a regular file): what ``drillmc info`` passes to
    :func:`drillmc.store.output_state`. ``names``: how a refusal names the settings it
    refers to (:meth:`drillmc.errors.DrillmcError.render`; the command line's options)."""
    if config.study is None:
        return None
    target = sidecar_path(output, config.study.kind)
    if not os.path.lexists(target):
        return target, "missing"
    try:
        check_output(target, config.study.kind, output)
    except StoreError as exc:
        return target, exc.render(names)
    return target, "present"


def _what_is(path: Path) -> tuple[str, str] | str:
    """What the regular file ``path`` is: ``(kind, source)`` of an analysis, else in words."""
    try:
        with h5py.File(path, "r", locking=False) as f:
            if "drillmc_kind" in f.attrs:
                return str(_plain(f.attrs["drillmc_kind"])), str(_plain(f.attrs.get("source")))
            if "config" in f.attrs and "drillmc_version" in f.attrs:
                complete = int(f.attrs.get("complete", 0)) == 1
                return "a complete drillmc result" if complete else "a drillmc result"
    except H5_ERRORS:
        return "a file that is not HDF5 (or is damaged)"
    return "an HDF5 file that is not drillmc's"


def _in_words(found: tuple[str, str] | str) -> str:
    if isinstance(found, str):
        return found
    return f"the {found[0]!r} analysis of {found[1]!r}"


def _not_replaced(path: Path, kind: str, source: str | Path, what: str) -> str:
    return (
        f"cannot write the {kind} analysis of {Path(source).name!r} into {str(path)!r}: it "
        f"holds {what}, and an analysis replaces only an earlier analysis of the same kind "
        "and source; move it away (or give the output another name)"
    )


def _remove_partial(partial: Path) -> None:
    try:
        partial.unlink(missing_ok=True)
    except OSError:
        pass  # the next writer removes it before writing its own


def _image(
    kind: str,
    source: str | Path,
    source_digest: str,
    variables: Mapping[str, Variable],
    attrs: Mapping[str, Any],
) -> bytes:
    """The analysis file as bytes, built by HDF5 in memory."""
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        f.attrs["drillmc_kind"] = kind
        f.attrs["drillmc_version"] = __version__
        f.attrs["source"] = Path(source).name
        f.attrs["source_digest"] = source_digest
        for key, value in attrs.items():
            f.attrs[key] = value
        data = {v: np.asarray(var.data) for v, var in variables.items()}
        f.attrs["content_crc32"] = np.uint32(content_crc32(data))
        scales = [v for v, var in variables.items() if var.dims == (v,)]
        for v in scales + [v for v in variables if v not in scales]:
            var, values = variables[v], data[v]
            if values.dtype.kind == "U":
                values = values.astype(h5py.string_dtype())
            ds = f.create_dataset(v, data=values)
            ds.attrs["units"] = var.units
            ds.attrs["long_name"] = var.long_name
            if v in scales:
                ds.make_scale(v)
                continue
            for axis, dim in enumerate(var.dims):
                if dim not in f:
                    raise ValueError(f"{v}: dimension {dim!r} has no scale")  # a bug
                ds.dims[axis].attach_scale(f[dim])
        checksums.seal(f, checksums.items(f))  # last: every attribute and dataset by name
    return buffer.getvalue()


def _write_image(partial: Path, image: bytes) -> None:
    """Write ``image`` into a new file ``partial`` (under the lock: a leftover there, a killed
    writer's or a link, is removed, never written through) and ``fsync`` it."""
    partial.unlink(missing_ok=True)
    fd = os.open(partial, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    try:
        view = memoryview(image)
        while view:
            written = os.write(fd, view[:WRITE_BYTES])
            view = view[written:]
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_failure(path: Path, size: int, exc: OSError) -> str:
    reason = exc.strerror or str(exc)
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        parent = path.parent if str(path.parent) else Path(".")
        free = shutil.disk_usage(parent).free
        return (
            f"cannot write {str(path)!r}: no space left on the device; it needs "
            f"{_size(size)} and {str(parent)!r} has {_size(free)} free (nothing was changed)"
        )
    return f"cannot write {str(path)!r}: {reason} (nothing was changed)"


def _size(n: int) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} bytes"


@dataclass
class Sidecar:
    """An analysis file read into memory: its datasets and root attributes."""

    path: Path
    kind: str
    data: dict[str, np.ndarray]
    attrs: dict[str, Any]

    @property
    def sealed(self) -> bool:
        """Whether each of its items has its CRC32 (``checksums``): false for a file written
        before them, whose attributes nothing covers."""
        return checksums.KEY in self.attrs

    @property
    def source(self) -> Path:
        """The file it was computed from: a result beside it, or a fit's record
        (``source_path``)."""
        if "source_path" in self.attrs:
            return Path(str(self.attrs["source_path"]))
        return self.path.with_name(str(self.attrs["source"]))


def is_analysis_file(path: str | Path) -> bool:
    """Whether ``path`` is a drillmc analysis file (false for anything else, unreadable too;
    a FIFO or a device is not opened, so this never blocks)."""
    if not is_regular(path):
        return False
    try:
        with h5py.File(path, "r", locking=False) as f:
            return "drillmc_kind" in f.attrs
    except (OSError, KeyError, RuntimeError, ValueError, TypeError):
        return False


def read_sidecar(path: str | Path, kind: str | None = None) -> Sidecar:
    """Read an analysis file whole (it is small) and check its own integrity.

    Raises
    ------
    StoreError
        Missing, not HDF5, not an analysis file (of ``kind``), or damaged.
    """
    path = Path(path)
    f = open_for_reading(path)
    with f:
        try:
            found = str(f.attrs.get("drillmc_kind", ""))
            if not found or "source_digest" not in f.attrs:
                raise StoreError(f"{str(path)!r} is not a drillmc analysis file")
            if kind is not None and found != kind:
                raise StoreError(f"{str(path)!r} is a {found!r} analysis, not {kind!r}")
            data = {}

            def read(name: str, ds: Any) -> None:
                if not isinstance(ds, h5py.Dataset):
                    return
                value = ds[()]
                if ds.dtype.kind == "O":
                    value = np.array([v.decode() if isinstance(v, bytes) else v for v in value])
                data[name] = value

            f.visititems(read)  # the datasets of groups too, by their paths (``fit/time``)
            attrs = {k: _plain(v) for k, v in f.attrs.items()}
            bad = checksums.check(f)  # None: written before its items had CRC32s
        except StoreError:
            raise
        except H5_ERRORS as exc:
            raise StoreError(f"{str(path)!r} is damaged ({reason(exc)})") from None
    if bad:
        raise StoreError(
            f"{str(path)!r} is damaged: {', '.join(bad)} "
            f"{'does' if len(bad) == 1 else 'do'} not match "
            f"{'its' if len(bad) == 1 else 'their'} CRC32 (its root attribute "
            f"{checksums.KEY!r})"
        )
    if int(attrs.get("content_crc32", -1)) != content_crc32(data):
        raise StoreError(f"{str(path)!r} is damaged: its datasets do not match its CRC32")
    return Sidecar(path, found, data, attrs)


def check_source(sidecar: Sidecar, digest: str | None) -> None:
    """Refuse an analysis whose source is gone or is no longer the result it was made from.

    ``digest`` is the source's identity now (:attr:`drillmc.store.Result.identity`; ``None``:
    the source is missing).
    """
    if digest is None:
        raise StoreError(
            f"{str(sidecar.path)!r} was computed from {str(sidecar.source)!r}, which is missing"
        )
    if digest != sidecar.attrs.get("source_digest"):
        raise StoreError(
            f"{str(sidecar.path)!r} was computed from another {str(sidecar.source)!r} (its "
            f"configuration, version or data changed since); run `drillmc {sidecar.kind} "
            f"{sidecar.source}` again"
        )


def text_list(value: object) -> list[str]:
    """A list attribute as stored: an array of strings, or (a file of drillmc 0.9.0) one text
    joined by commas."""
    if isinstance(value, (str, bytes)):
        text = value.decode() if isinstance(value, bytes) else value
        return text.split(",") if text else []
    return [v.decode() if isinstance(v, bytes) else str(v) for v in np.asarray(value).ravel()]


def check_sources(sidecar: Sidecar) -> str:
    """``info``/``verify`` of a ``CMP.h5`` (:mod:`drillmc.compare`): each fit it compares, if
    still there, has the bytes it compared (one that is gone is only said).

    Raises
    ------
    StoreError
        A fit file changed since.
    """
    paths = text_list(sidecar.attrs.get("source_paths", ""))
    digests = text_list(sidecar.attrs.get("source_digests", ""))
    gone = []
    for path, digest in zip(paths, digests, strict=True):
        if not Path(path).is_file():
            gone.append(Path(path).name)
        elif sha256(path) != digest:
            raise StoreError(
                f"{str(sidecar.path)!r} compared another {path!r} (its bytes "
                "changed since); run `drillmc compare` again"
            )
    here = len(paths) - len(gone)
    said = f"; {', '.join(gone)} not here (not checked)" if gone else ""
    return f"{here} of its {len(paths)} fit files are the ones it compared{said}"


def check_sidecar_source(sidecar: Sidecar) -> str:
    """Check an analysis file's source as it is now; returns what was found, in words.

    A result's analysis: the result must be there and be the one it was computed from. A fit
    (:mod:`drillmc.calibration`): its record, if still there, must have the bytes it was
    fitted to (a fit holds its window's data itself, so a record that is gone is only said).

    Raises
    ------
    StoreError
        The source is missing (a result) or changed.
    """
    if sidecar.kind == "compare":  # drillmc compare's CMP.h5: its fit files
        return check_sources(sidecar)
    if sidecar.kind == "fit":
        record = sidecar.source
        if not record.is_file():
            return f"its record {str(record)!r} is not here (not checked)"
        if sha256(record) != sidecar.attrs.get("source_digest"):
            raise StoreError(
                f"{str(sidecar.path)!r} was fitted to another {str(record)!r} (its "
                "bytes changed since); run `drillmc calibrate` again"
            )
        return f"its record {record.name} is the one it was fitted to"
    from .store import open_result  # noqa: PLC0415  (the store reads no analysis)

    with open_result(sidecar.source) as result:
        check_source(sidecar, result.identity)
    return f"its source {sidecar.source.name} is the result it names"


def write_analysis(
    result: Any, kind: str, variables: Mapping[str, Variable], attrs: Mapping[str, Any]
) -> Path:
    """Write the ``kind`` analysis of the complete result file ``result`` (a
    :class:`drillmc.store.Result`) beside it, ``OUT.<kind>.h5``, by :func:`write_sidecar`.

    Raises
    ------
    StoreError
        ``result`` is in memory or incomplete, or the analysis cannot be written.
    """
    if result.path is None:
        raise StoreError("only a result file can have an analysis file")
    if not result.complete:
        raise StoreError(
            f"{str(result.path)!r} is an incomplete run; finish it with {{resume}}",
            refers=("resume",),
        )
    return write_sidecar(
        sidecar_path(result.path, kind), kind, result.path, result.identity, variables, attrs
    )


def read_analysis(result: str | Path, kind: str, command: str) -> tuple[Sidecar, Any]:
    """The ``kind`` analysis beside the result file ``result`` and the result's configuration,
    the analysis refused if its source changed since.

    Raises
    ------
    StoreError
        No analysis (``drillmc COMMAND ... --resume`` writes it again), damaged, or stale.
    """
    from .store import open_result  # noqa: PLC0415  (the store reads no analysis)

    target = sidecar_path(result, kind)
    if not target.exists():
        raise StoreError(
            f"{str(target)!r} does not exist; run `drillmc {command}` with {{resume}} to write it",
            refers=("resume",),
        )
    sidecar = read_sidecar(target, kind)
    with open_result(result) as source:
        check_source(sidecar, source.identity)
        return sidecar, source.config


def _plain(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value

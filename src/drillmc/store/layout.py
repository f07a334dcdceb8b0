"""The HDF5 layout of a result file: how it is made, and how a file is checked against it.

Names are part of the interface (:mod:`drillmc.schema`); every dataset has ``units`` and
``long_name``::

    /time                  (time)           float64  s       dimension scale
    /sample                (sample)         int64    1       dimension scale
    /bit_speed             (sample, time)   float32|float64  rad/s   chunked
    /torque_on_bit         (sample, time)   float32|float64  N m     chunked
    /motor_torque, /string_torque (sample, time)   a chain model's (drillmc.models.chain)
    /speed                 (sample, inertia, time) a chain's every inertia (output.speeds)
    /inertia               (inertia)        int64    1       dimension scale (0: a driven top)
    /parameters/<name>     (sample)         float64  one per model parameter, fixed ones too
    /summary/<name>        (sample)         int8 flags, int32 counts, float64 otherwise
    /progress/block_done   (block)          int8     1 once a block of samples is written
    /progress/block_crc32  (block)          uint32   the block's CRC32 (drillmc.store.chunks)
    /drive/time            (knot)           float64  s       a measured drive's knots (if any),
    /drive/top_speed       (knot)           float64  rad/s   on the run's clock
    /drive/wob             (knot)           float64  N       its weight on bit (drive.wob)

Root attributes: ``config`` (the effective configuration as TOML), ``drive_crc32`` (with a
measured drive: the CRC32 of its knots), ``drillmc_version``,
``seed``, ``n_samples``, ``n_times``, ``block_size``, ``complete`` (0 until every sample is
written, then 1) and, written last at creation, ``checksums`` (:mod:`drillmc.checksums`: the
CRC32 of every root attribute but ``complete``, of every dataset no block's CRC32 covers and of
every dataset's units and long name, checked on every open; a file without it, of drillmc 0.9.0,
is read as before). Trajectories are written a block of ``block_size`` samples at a time, a block
being one row of chunks; unwritten values read as NaN (the fill value).
"""

from __future__ import annotations

import tomllib
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .. import checksums
from .._version import __version__
from ..config import DEFAULTS, Config, config_from_dict
from ..errors import DrillmcError, StoreError
from ..files import H5_ERRORS, reason
from ..schema import Field
from .base import _INTEGER, n_blocks, output_times

PARTIAL = ".partial"
CREATING = ".creating"
#: Settings that do not change a run's results: ``--resume`` accepts another value.
OPERATIONAL = ("output.fsync",)


def partial_path(path: Path) -> Path:
    """Where a run writes until it is complete: ``OUT.h5.partial``."""
    return path.with_name(path.name + PARTIAL)


def trajectory_fields(config: Config) -> tuple[Field, ...]:
    """The trajectories a run stores (its model's: the paper's two, a chain's more), or none
    for a summary-only run."""
    return config.model.outputs(config.speeds == "all") if config.trajectories else ()


def trajectory_names(config: Config) -> tuple[str, ...]:
    return tuple(field.name for field in trajectory_fields(config))


def trajectory_shape(config: Config, field: Field) -> tuple[int, ...]:
    """A stored trajectory's shape: ``(sample, time)``, or ``(sample, inertia, time)``."""
    middle = (config.model.n_inertias,) if field.dims else ()
    return (config.n_samples, *middle, config.n_times)


def trajectory_chunks(config: Config, field: Field) -> tuple[int, ...]:
    """Its chunks: a block of samples by ``chunk_times`` output times (every inertia)."""
    middle = (config.model.n_inertias,) if field.dims else ()
    return (
        min(config.chunk_samples, config.n_samples),
        *middle,
        min(config.chunk_times, config.n_times),
    )


def estimated_bytes(config: Config) -> int:
    """Disk space a run's file needs, uncompressed [bytes]."""
    n = config.n_samples
    itemsize = np.dtype(config.dtype).itemsize
    values = sum(int(np.prod(trajectory_shape(config, f)[1:])) for f in trajectory_fields(config))
    per_sample = values * itemsize + 8 * (len(config.matrix_names) + len(config.summaries))
    return n * per_sample + 8 * config.n_times + 1_000_000


def drive_bytes(time: np.ndarray, top_speed: np.ndarray, *wob: np.ndarray) -> bytes:
    """A measured drive's knots (and its weight on bit, ``drive.wob``) as the bytes its CRC32
    (``drive_crc32``) and a result's identity cover."""
    return b"".join(
        np.ascontiguousarray(a, dtype="<f8").tobytes() for a in (time, top_speed, *wob)
    )


#: The dimension scales' units and long names (``/time``, ``/sample``, a chain's ``/inertia``).
SCALES = {
    "time": ("s", "time"),
    "sample": ("1", "sample index"),
    "inertia": ("1", "inertia, top to bottom (the bit last; 0: a driven top)"),
}


def root_attrs(config: Config, *, complete: bool = False) -> dict[str, Any]:
    """A result file's root attributes (``drive_crc32`` with a measured drive)."""
    attrs: dict[str, Any] = {
        "title": "drillmc ensemble: drill-string stick-slip through a rock transition",
        "config": config.to_toml(),
        "drillmc_version": __version__,
        "seed": config.seed,
        "n_samples": config.n_samples,
        "n_times": config.n_times,
        "block_size": config.chunk_samples,
        "complete": int(complete),
    }
    if config.drive is not None:
        attrs["drive_crc32"] = np.uint32(zlib.crc32(drive_bytes(*config.drive.knots)))
    return attrs


def scale_values(config: Config) -> dict[str, np.ndarray]:
    """The dimension scales' values: ``inertia`` only where a trajectory has one per inertia."""
    values = {"time": output_times(config), "sample": np.arange(config.n_samples, dtype=np.int64)}
    if any(field.dims for field in trajectory_fields(config)):
        values["inertia"] = np.arange(config.model.n_inertias)
    return values


def create(f: h5py.File, config: Config, parameters: np.ndarray) -> None:
    n, block = config.n_samples, config.chunk_samples
    for name, value in root_attrs(config).items():
        if name != "drive_crc32":  # written with /drive below
            f.attrs[name] = value

    scales = {}
    for name, values in scale_values(config).items():
        scales[name] = f.create_dataset(name, data=values)
        _describe(scales[name], *SCALES[name])
        scales[name].make_scale(name)
    sample, time, inertia = scales["sample"], scales["time"], scales.get("inertia")

    fields = trajectory_fields(config)
    if config.compression == "gzip":
        # compressed chunks are placed as they are written (their size is not known before)
        storage = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
    else:
        # every chunk at its final place now (the file stays sparse until written): writing
        # samples later changes no metadata, so a kill mid-run cannot corrupt the file
        dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
        dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
        storage = {"dcpl": dcpl, "fill_time": "never"}
    for field in fields:
        name, units, long_name = field.name, field.units, field.long_name
        ds = f.create_dataset(
            name,
            shape=trajectory_shape(config, field),
            dtype=config.dtype,
            chunks=trajectory_chunks(config, field),
            fillvalue=np.nan,
            **storage,
        )
        _describe(ds, units, long_name)
        ds.dims[0].attach_scale(sample)
        if field.dims:
            ds.dims[1].attach_scale(inertia)
        ds.dims[len(ds.shape) - 1].attach_scale(time)

    group = f.create_group("parameters")
    for j, spec in enumerate(config.matrix_parameters):
        ds = group.create_dataset(spec.name, data=parameters[:, j])
        _describe(ds, spec.units, spec.long_name)
        ds.dims[0].attach_scale(sample)

    group = f.create_group("summary")
    for field in config.summaries:
        name, dtype, units, long_name = field.name, field.dtype, field.units, field.long_name
        fill = 0 if name in _INTEGER else np.nan
        ds = group.create_dataset(name, data=np.full(n, fill, dtype), fillvalue=fill)
        _describe(ds, units, long_name)
        ds.dims[0].attach_scale(sample)

    if config.drive is not None:
        f.attrs["drive_crc32"] = root_attrs(config)["drive_crc32"]
        group = f.create_group("drive")
        wob = config.drive.wob
        for name, values, units, long_name in (
            ("time", config.drive.time, "s", "time of the drive's knot on the run's clock"),
            ("top_speed", config.drive.top_speed, "rad/s", "measured top-drive speed"),
            *((("wob", wob, "N", "measured weight on bit"),) if wob is not None else ()),
        ):
            _describe(group.create_dataset(name, data=values), units, long_name)

    group = f.create_group("progress")
    ds = group.create_dataset("block_done", data=np.zeros(n_blocks(n, block), "int8"))
    _describe(ds, "1", f"1 once samples [i*{block}, (i+1)*{block}) are written")
    ds = group.create_dataset("block_crc32", data=np.zeros(n_blocks(n, block), "uint32"))
    _describe(ds, "1", "CRC32 of the block's trajectories and summaries as stored")
    # last: the CRC32 of every item no block covers (drillmc.checksums)
    checksums.seal(f, sealed_items(f, config))


def sealed_items(f: h5py.File, config: Config) -> list[str]:
    """What a result's ``checksums`` covers: every root attribute but ``complete`` (set once
    the run ends), every dataset that no block's CRC32 covers (``/time``, ``/sample``,
    ``/inertia``, ``/parameters/*``, ``/drive/*``; ``/progress`` checks itself) and every
    dataset's units and long name."""
    return checksums.items(
        f, skip_data=(*trajectory_names(config), "summary/", "progress/"), skip_attrs=("complete",)
    )


def _describe(ds: h5py.Dataset, units: str, long_name: str) -> None:
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name


@dataclass(frozen=True)
class Layout:
    """What :func:`check_layout` found in a result file, beyond its configuration."""

    complete: bool  # ``complete = 1`` and every block recorded as written
    block_done: np.ndarray
    block_crc32: np.ndarray


def text_attr(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def check_layout(f: h5py.File, path: Path, *, resumable: bool = False) -> tuple[Config, Layout]:
    """Check a result file's structure against its own stored configuration.

    Every attribute (``n_samples``, ``n_times``, ``block_size``, ``seed``, ``complete``) and
    every dataset's presence, shape and dtype must agree with the configuration the file stores;
    none is trusted alone. The stored configuration is read back with its tabulated parameters
    taken from the file (``/parameters``), never from the table's path.

    The checks run in one order, so that the first thing wrong is the one named: the root's
    items and their CRC32s (:func:`_check_root`), the stored configuration
    (:func:`_stored_config`), the root attributes against it (:func:`_check_attributes`), the
    datasets' presence, shapes and kinds (:func:`_check_datasets`), the trajectories' dtype and
    chunks (:func:`_check_trajectories`), and last that a file that says it is complete has
    every block written.

    Returns
    -------
    (Config, Layout)

    Raises
    ------
    StoreError
        One line naming the first thing that is wrong, and where.
    """
    where = repr(str(path))
    try:
        _check_root(f, where)
        config = _stored_config(f, where)
        said_complete = _check_attributes(f, config, where)
        _check_datasets(f, config, where)
        _check_trajectories(f, config, where)
        done = f["progress/block_done"][:]
        crc = f["progress/block_crc32"][:]
    except StoreError:
        raise
    except H5_ERRORS as exc:
        raise StoreError(f"{where} is damaged ({reason(exc)})") from None
    all_done = bool(np.all(done == 1))
    if said_complete and not all_done and not resumable:
        raise StoreError(
            f"{where} is damaged: it says complete, but {int((done != 1).sum())} of its "
            f"{len(done)} blocks are not recorded as written"
        )
    return config, Layout(complete=said_complete and all_done, block_done=done, block_crc32=crc)


def _check_root(f: h5py.File, where: str) -> None:
    """That ``f`` is a result file at all, that its items match their CRC32s, and that it has
    every root attribute and group."""
    attrs = f.attrs
    if "config" not in attrs or "summary" not in f:
        raise StoreError(f"{where} is not a drillmc result file")
    bad = checksums.check(f)  # None: a file written before its items had CRC32s
    if bad:
        raise StoreError(
            f"{where} is damaged: {', '.join(bad)} "
            f"{'does' if len(bad) == 1 else 'do'} not match "
            f"{'its' if len(bad) == 1 else 'their'} CRC32 (its root "
            f"attribute {checksums.KEY!r})"
        )
    for name in ("drillmc_version", "n_samples", "n_times", "block_size", "seed", "complete"):
        if name not in attrs:
            raise StoreError(f"{where} is damaged: the root attribute {name!r} is missing")
    for group in ("parameters", "summary", "progress"):
        if not isinstance(f.get(group), h5py.Group):
            raise StoreError(f"{where} is damaged: the group /{group} is missing")


def _stored_config(f: h5py.File, where: str) -> Config:
    """The configuration ``f`` stores, read back with its tabulated parameters and its measured
    drive taken from the file; its TOML, its model and every parameter's dataset checked on the
    way."""
    text = text_attr(f.attrs["config"])
    try:
        raw = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError):
        raise StoreError(f"{where} is damaged: its configuration is not TOML") from None
    names = _parameter_names(raw, where)
    for name in names:
        if not isinstance(f["parameters"].get(name), h5py.Dataset):
            raise StoreError(f"{where} is damaged: /parameters/{name} is missing")
    tables = {n: f["parameters"][n][:] for n in names}
    try:
        return config_from_dict(raw, table_values=tables, drive_values=_drive(f, raw, where))
    except DrillmcError as exc:
        version = text_attr(f.attrs["drillmc_version"])
        raise StoreError(
            f"{where}: its stored configuration cannot be read by drillmc {__version__} "
            f"(written by {version}): {exc}"
        ) from None


def _check_attributes(f: h5py.File, config: Config, where: str) -> bool:
    """That the root attributes agree with the stored configuration, and ``complete`` is 0 or
    1: whether the file says it is complete."""
    attrs = f.attrs
    for name, expected in (
        ("n_samples", config.n_samples),
        ("n_times", config.n_times),
        ("block_size", config.chunk_samples),
        ("seed", config.seed),
    ):
        value = attrs[name]
        if not np.isscalar(value) or int(value) != expected:
            raise StoreError(
                f"{where} is damaged: its attribute {name} = {value!r} disagrees with its "
                f"configuration ({expected})"
            )
    complete_attr = attrs["complete"]
    if not np.isscalar(complete_attr) or int(complete_attr) not in (0, 1):
        raise StoreError(f"{where} is damaged: its attribute complete = {complete_attr!r}")
    return int(complete_attr) == 1


def _check_datasets(f: h5py.File, config: Config, where: str) -> None:
    """That every dataset the configuration's run stores is there, of its shape and kind (one
    missing from a file of another version: that version did not store it)."""
    n, n_times, block = config.n_samples, config.n_times, config.chunk_samples
    expected_datasets = {
        "time": ((n_times,), "f"),
        "sample": ((n,), "i"),
        **{fd.name: (trajectory_shape(config, fd), "f") for fd in trajectory_fields(config)},
        **{f"parameters/{name}": ((n,), "f") for name in config.matrix_names},
        **{f"summary/{fd.name}": ((n,), fd.dtype[0]) for fd in config.summaries},
        "progress/block_done": ((n_blocks(n, block),), "i"),
        "progress/block_crc32": ((n_blocks(n, block),), "u"),
    }
    version = text_attr(f.attrs["drillmc_version"])
    for name, (shape, kind) in expected_datasets.items():
        ds = f.get(name)
        if not isinstance(ds, h5py.Dataset) and name not in f and version != __version__:
            raise StoreError(
                f"{where} was written by drillmc {version}, which did not store /{name}; "
                f"this is drillmc {__version__}: run it again (or read it with {version})"
            )
        if not isinstance(ds, h5py.Dataset):
            raise StoreError(f"{where} is damaged: /{name} is missing")
        if ds.shape != shape or ds.dtype.kind != kind:
            raise StoreError(
                f"{where} is damaged: /{name} is {ds.dtype} {ds.shape}, expected {shape}"
            )


def _check_trajectories(f: h5py.File, config: Config, where: str) -> None:
    """That the file holds no trajectory its run does not store, and those it stores are of
    the configuration's dtype and chunks."""
    every = [fd.name for fd in config.model.outputs(all_speeds=True)]
    for name in set(every) - set(trajectory_names(config)):
        if name in f:
            raise StoreError(f"{where} is damaged: a run that does not store /{name} has one")
    for fd in trajectory_fields(config):
        ds = f[fd.name]
        name, chunks = fd.name, trajectory_chunks(config, fd)
        if ds.dtype != np.dtype(config.dtype) or ds.chunks != chunks:
            raise StoreError(
                f"{where} is damaged: /{name} is {ds.dtype} in chunks {ds.chunks}; its "
                f"configuration says {config.dtype} in chunks {chunks}"
            )


def _parameter_names(raw: dict[str, Any], where: str) -> tuple[str, ...]:
    """The parameters a stored configuration's model has (what ``/parameters`` must hold)."""
    from ..models.sections import read_sections  # noqa: PLC0415

    try:
        return read_sections(
            {k: v for k, v in raw.items() if k in ("string", "top", "bit")}
        ).model.names
    except DrillmcError as exc:
        raise StoreError(
            f"{where}: its stored model cannot be read by drillmc {__version__}: {exc}"
        ) from None


def _drive(f: h5py.File, raw: dict[str, Any], where: str) -> tuple[np.ndarray, ...] | None:
    """The measured drive's knots a result file stores (``None`` if its run has none)."""
    table = raw.get("drive")
    if not (isinstance(table, dict) and table.get("top_speed")):
        return None
    group = f.get("drive")
    if not isinstance(group, h5py.Group) or not all(
        isinstance(group.get(name), h5py.Dataset) for name in ("time", "top_speed")
    ):
        raise StoreError(
            f"{where} is damaged: its run has a measured drive, but /drive/time "
            "or /drive/top_speed is missing"
        )
    knots = [group["time"][:], group["top_speed"][:]]
    if table.get("wob") is True:
        if not isinstance(group.get("wob"), h5py.Dataset):
            raise StoreError(
                f"{where} is damaged: its run has a measured weight on bit, but "
                "/drive/wob is missing"
            )
        knots.append(group["wob"][:])
    if zlib.crc32(drive_bytes(*knots)) != int(f.attrs.get("drive_crc32", -1)):
        raise StoreError(f"{where} is damaged: /drive does not match its CRC32 (drive_crc32)")
    return tuple(knots)


def check_same_run(file: h5py.File, config: Config, where: Path) -> None:
    """Refuse to continue a file that holds another run, saying what differs."""
    differences = []
    stored = str(file.attrs.get("config", ""))
    try:
        old = flatten(tomllib.loads(stored))
    except tomllib.TOMLDecodeError:
        old = {}
    new = flatten(config.to_dict())
    # a key a stored configuration leaves out (output.speeds = "bit") has its declared default
    declared = flatten({s: t for s, t in DEFAULTS.items() if s != "parameters"})
    for key in sorted((set(old) | set(new)) - set(OPERATIONAL)):
        before, now = old.get(key, declared.get(key)), new.get(key, declared.get(key))
        if before != now:
            differences.append(f"{key} is {before!r} in the file, {now!r} now")
    version = str(file.attrs.get("drillmc_version", "?"))
    if version != __version__:
        differences.append(f"written by drillmc {version}, this is {__version__}")
    if int(file.attrs.get("n_times", -1)) != config.n_times:
        differences.append("the number of output times differs")
    if config.drive is not None and "drive" in file:
        stored_drive = (file["drive"].get("time"), file["drive"].get("top_speed"))
        if not all(isinstance(d, h5py.Dataset) for d in stored_drive) or not (
            np.array_equal(stored_drive[0][:], config.drive.time)
            and np.array_equal(stored_drive[1][:], config.drive.top_speed)
            and (
                config.drive.wob is None
                or np.array_equal(file["drive"].get("wob", [])[:], config.drive.wob)
            )
        ):
            differences.append(
                f"the drive read from {config.drive.file!r} differs from the file's /drive"
            )
    if differences:
        shown = "; ".join(differences[:4]) + ("; ..." if len(differences) > 4 else "")
        raise StoreError(f"{str(where)!r} holds a different run: {shown}")


def flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested configuration as ``{"section.key": value}``."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and not (
            prefix.startswith("parameters") and "distribution" in value
        ):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out

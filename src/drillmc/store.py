"""Where an ensemble's results go: a chunked HDF5 file, or memory (same interface).

HDF5 layout (names are part of the interface; every dataset has ``units`` and ``long_name``)::

    /time                  (time)           float64  s       dimension scale
    /sample                (sample)         int64    1       dimension scale
    /bit_speed             (sample, time)   float32|float64  rad/s   chunked
    /torque_on_bit         (sample, time)   float32|float64  N m     chunked
    /parameters/<name>     (sample)         float64  one per model parameter, fixed ones too
    /summary/<name>        (sample)         int8 flags, int32 counts, float64 otherwise
    /progress/block_done   (block)          int8     1 once a block of samples is written

Root attributes: ``config`` (the effective configuration as TOML), ``drillmc_version``,
``seed``, ``n_samples``, ``n_times``, ``block_size`` and ``complete`` (0 until every sample is
written, then 1). Trajectories are written a block of ``block_size`` samples at a time, a block
being one row of chunks; unwritten values read as NaN (the fill value).
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ._version import __version__
from .config import (
    PARAMETER_LONG_NAMES,
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    Config,
    config_from_dict,
)
from .errors import DrillmcError, StoreError
from .kernel import SUMMARY_NAMES

#: Per-sample summaries: (stored dtype, units, long name).
SUMMARY_META: dict[str, tuple[str, str, str]] = {
    "nonfinite": ("int8", "1", "1 if the state left the finite range (sample excluded)"),
    "stick_slip_before": ("int8", "1", "1 if a stick phase begins in (t_breakaway, t1)"),
    "stick_slip_after": ("int8", "1", "1 if a stick phase begins in [t2, t_end]"),
    "n_stick": ("int32", "1", "number of stick phases after the first break-away"),
    "stuck_fraction": ("float64", "1", "fraction of [0, t_end] spent stuck"),
    "peak_speed": ("float64", "rad/s", "largest bit speed on the output grid"),
    "severity_before": (
        "float64", "1", "stick-slip severity (max w - min w)/(2 Omega) over [t1 - 5 s, t1)",
    ),
    "severity_after": (
        "float64", "1", "stick-slip severity (max w - min w)/(2 Omega) over [t_end - 10 s, t_end]",
    ),
    "int_w2": ("float64", "rad2/s", "integral of w^2 over [0, t_end], trapezoidal"),
    "int_T2": ("float64", "N2 m2 s", "integral of T_fb^2 over [0, t_end], trapezoidal"),
    "t_breakaway": ("float64", "s", "instant of the first break-away"),
}  # fmt: skip
assert tuple(SUMMARY_META) == SUMMARY_NAMES

TRAJECTORIES: dict[str, tuple[str, str]] = {
    "bit_speed": ("rad/s", "bit speed"),
    "torque_on_bit": ("N m", "torque on bit"),
}


def n_blocks(n_samples: int, block_size: int) -> int:
    return -(-n_samples // block_size)


def block_slice(i: int, n_samples: int, block_size: int) -> slice:
    """The samples of block ``i``."""
    return slice(i * block_size, min((i + 1) * block_size, n_samples))


@dataclass
class Result:
    """An ensemble's results, from memory or from an open HDF5 file.

    ``bit_speed`` and ``torque_on_bit`` are ``(sample, time)`` arrays [rad/s], [N m] (h5py
    datasets for a file: index them to read); everything else is read into memory.
    """

    config: Config | None
    config_text: str
    time: np.ndarray
    bit_speed: Any
    torque_on_bit: Any
    parameters: dict[str, np.ndarray]
    summary: dict[str, np.ndarray]
    complete: bool
    path: Path | None = None
    _file: h5py.File | None = field(default=None, repr=False)

    @property
    def n_samples(self) -> int:
        return int(self.bit_speed.shape[0])

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> Result:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MemoryStore:
    """Holds a run in memory; the interface of :class:`HDF5Store`."""

    def __init__(self, config: Config, parameters: np.ndarray) -> None:
        self.config = config
        self.block_size = config.chunk_samples
        n, n_times = config.n_samples, config.n_times
        self.parameters = parameters
        self.arrays = {name: np.full((n, n_times), np.nan, config.dtype) for name in TRAJECTORIES}
        self.summary = np.full((n, len(SUMMARY_NAMES)), np.nan)
        self.done = np.zeros(n_blocks(n, self.block_size), bool)
        self.complete = False

    def write_block(
        self, i: int, bit_speed: np.ndarray, torque_on_bit: np.ndarray, summary: np.ndarray
    ) -> None:
        rows = block_slice(i, self.config.n_samples, self.block_size)
        self.arrays["bit_speed"][rows] = bit_speed
        self.arrays["torque_on_bit"][rows] = torque_on_bit
        self.summary[rows] = summary
        self.done[i] = True

    def done_blocks(self) -> set[int]:
        return set(np.flatnonzero(self.done).tolist())

    def finalize(self) -> None:
        self.complete = bool(self.done.all())

    def close(self) -> None:
        pass

    def result(self) -> Result:
        c = self.config
        return Result(
            config=c,
            config_text=c.to_toml(),
            time=output_times(c),
            bit_speed=self.arrays["bit_speed"],
            torque_on_bit=self.arrays["torque_on_bit"],
            parameters={n: self.parameters[:, j].copy() for j, n in enumerate(PARAMETER_NAMES)},
            summary={
                n: self.summary[:, j].astype(SUMMARY_META[n][0])
                if n in _INTEGER
                else self.summary[:, j].copy()
                for j, n in enumerate(SUMMARY_NAMES)
            },  # fmt: skip
            complete=self.complete,
        )


_INTEGER = {n for n, (dtype, _, _) in SUMMARY_META.items() if dtype.startswith("int")}


def output_times(config: Config) -> np.ndarray:
    """The output grid ``k * output_dt`` [s], 0 and ``t_end`` included."""
    return np.arange(config.n_times) * config.output_dt


class HDF5Store:
    """Writes a run into a chunked HDF5 file, one block of samples at a time.

    The file is created with every dataset (fill value NaN) and the parameters; each
    :meth:`write_block` writes one row of chunks and then marks its block done; :meth:`finalize`
    sets ``complete = 1`` once every block is done.
    """

    def __init__(self, file: h5py.File, config: Config, path: Path) -> None:
        self.file = file
        self.config = config
        self.path = path
        self.block_size = int(file.attrs["block_size"])
        # handles looked up once: h5py resolves a path on every f["..."]
        self._trajectories = [file[name] for name in TRAJECTORIES]
        self._summary = [file["summary"][name] for name in SUMMARY_NAMES]
        self._done = file["progress/block_done"]

    @classmethod
    def create(
        cls, path: str | Path, config: Config, parameters: np.ndarray, *, force: bool = False
    ) -> HDF5Store:
        """Create the file at ``path`` for ``config`` with the parameter matrix ``parameters``.

        Raises
        ------
        StoreError
            The file exists (and ``force`` is false) or cannot be created.
        """
        path = Path(path)
        check_writable(path, force=force)
        try:
            file = h5py.File(path, "w")
        except OSError as exc:
            raise StoreError(f"cannot create {str(path)!r}: {exc}") from None
        try:
            _layout(file, config, parameters)
            file.flush()
        except BaseException:
            file.close()
            path.unlink(missing_ok=True)
            raise
        return cls(file, config, path)

    def write_block(
        self, i: int, bit_speed: np.ndarray, torque_on_bit: np.ndarray, summary: np.ndarray
    ) -> None:
        rows = block_slice(i, self.config.n_samples, self.block_size)
        for ds, data in zip(self._trajectories, (bit_speed, torque_on_bit), strict=True):
            ds[rows] = data
        for j, ds in enumerate(self._summary):
            ds[rows] = summary[:, j]
        self.file.flush()  # the block's data first, then its done record
        self._done[i] = 1
        self.file.flush()

    def done_blocks(self) -> set[int]:
        return set(np.flatnonzero(self._done[:]).tolist())

    def finalize(self) -> None:
        if bool(np.all(self._done[:])):
            self.file.attrs["complete"] = 1
        self.file.flush()

    def close(self) -> None:
        self.file.close()

    def result(self) -> Result:
        """The written file, opened again for reading (call after :meth:`close`)."""
        return open_result(self.path)


def check_writable(path: Path, *, force: bool) -> None:
    """Refuse an existing output without ``force``, and a directory we cannot write into."""
    if path.is_dir():
        raise StoreError(f"cannot write {str(path)!r}: it is a directory; give a file name")
    if path.exists() and not force:
        raise StoreError(f"{str(path)!r} exists; use --force to overwrite it")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise StoreError(f"cannot write {str(path)!r}: directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise StoreError(f"cannot write {str(path)!r}: directory {str(parent)!r} is not writable")


def _layout(f: h5py.File, config: Config, parameters: np.ndarray) -> None:
    n, n_times, block = config.n_samples, config.n_times, config.chunk_samples
    f.attrs["title"] = "drillmc ensemble: drill-string stick-slip through a rock transition"
    f.attrs["config"] = config.to_toml()
    f.attrs["drillmc_version"] = __version__
    f.attrs["seed"] = config.seed
    f.attrs["n_samples"] = n
    f.attrs["n_times"] = n_times
    f.attrs["block_size"] = block
    f.attrs["complete"] = 0

    time = f.create_dataset("time", data=output_times(config))
    _describe(time, "s", "time")
    time.make_scale("time")
    sample = f.create_dataset("sample", data=np.arange(n, dtype=np.int64))
    _describe(sample, "1", "sample index")
    sample.make_scale("sample")

    chunks = (min(block, n), min(config.chunk_times, n_times))
    compression = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
    for name, (units, long_name) in TRAJECTORIES.items():
        ds = f.create_dataset(
            name, shape=(n, n_times), dtype=config.dtype, chunks=chunks, fillvalue=np.nan,
            **(compression if config.compression == "gzip" else {}),
        )  # fmt: skip
        _describe(ds, units, long_name)
        ds.dims[0].attach_scale(sample)
        ds.dims[1].attach_scale(time)

    group = f.create_group("parameters")
    for j, name in enumerate(PARAMETER_NAMES):
        ds = group.create_dataset(name, data=parameters[:, j])
        _describe(ds, PARAMETER_UNITS[name], PARAMETER_LONG_NAMES[name])
        ds.dims[0].attach_scale(sample)

    group = f.create_group("summary")
    for name, (dtype, units, long_name) in SUMMARY_META.items():
        fill = 0 if name in _INTEGER else np.nan
        ds = group.create_dataset(name, shape=(n,), dtype=dtype, fillvalue=fill)
        _describe(ds, units, long_name)
        ds.dims[0].attach_scale(sample)

    group = f.create_group("progress")
    ds = group.create_dataset("block_done", shape=(n_blocks(n, block),), dtype="int8")
    _describe(ds, "1", f"1 once samples [i*{block}, (i+1)*{block}) are written")


def _describe(ds: h5py.Dataset, units: str, long_name: str) -> None:
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name


def open_result(path: str | Path) -> Result:
    """Open a drillmc HDF5 file for reading.

    Raises
    ------
    StoreError
        The file is missing, not HDF5, or not a drillmc result.
    """
    path = Path(path)
    if not path.exists():
        raise StoreError(f"{str(path)!r} does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise StoreError(f"{str(path)!r} is not a readable HDF5 file ({exc})") from None
    try:
        if "config" not in f.attrs or "bit_speed" not in f:
            raise StoreError(f"{str(path)!r} is not a drillmc result file")
        text = str(f.attrs["config"])
        try:
            config = config_from_dict(tomllib.loads(text))
        except (DrillmcError, tomllib.TOMLDecodeError):  # one this version cannot read back
            config = None
        return Result(
            config=config,
            config_text=text,
            time=f["time"][:],
            bit_speed=f["bit_speed"],
            torque_on_bit=f["torque_on_bit"],
            parameters={n: f["parameters"][n][:] for n in PARAMETER_NAMES},
            summary={n: f["summary"][n][:] for n in SUMMARY_NAMES},
            complete=int(f.attrs.get("complete", 0)) == 1,
            path=path,
            _file=f,
        )
    except BaseException:
        f.close()
        raise


@dataclass(frozen=True)
class Variable:
    """A dataset to write into a result file's group: dimension names, data, units, long name.

    A variable whose only dimension is its own name becomes a dimension scale; any other
    dimension names a scale in the same group or at the root (``time``, ``sample``).
    """

    dims: tuple[str, ...]
    data: np.ndarray
    units: str
    long_name: str


def write_group(
    path: str | Path, name: str, variables: dict[str, Variable], attrs: dict[str, Any]
) -> None:
    """(Re)write the group ``name`` of a result file, replacing what was there.

    Raises
    ------
    StoreError
        The file cannot be opened for writing.
    """
    try:
        f = h5py.File(path, "r+")
    except OSError as exc:
        raise StoreError(f"cannot open {str(path)!r} for writing: {exc}") from None
    with f:
        if name in f:
            _delete_group(f[name])
            del f[name]
        group = f.create_group(name)
        for key, value in attrs.items():
            group.attrs[key] = value
        scales = [v for v, var in variables.items() if var.dims == (v,)]
        for v in scales + [v for v in variables if v not in scales]:
            var = variables[v]
            data = np.asarray(var.data)
            if data.dtype.kind == "U":
                data = data.astype(h5py.string_dtype())
            ds = group.create_dataset(v, data=data)
            _describe(ds, var.units, var.long_name)
            if v in scales:
                ds.make_scale(v)
                continue
            for axis, dim in enumerate(var.dims):
                ds.dims[axis].attach_scale(group[dim] if dim in group else f[dim])


def _delete_group(group: h5py.Group) -> None:
    """Detach a group's datasets from their dimension scales, so none is left dangling."""
    for ds in group.values():
        if not isinstance(ds, h5py.Dataset) or ds.is_scale:
            continue
        for axis in range(ds.ndim):
            for scale in list(ds.dims[axis].values()):
                ds.dims[axis].detach_scale(scale)


def read_group(path: str | Path, name: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Every dataset of group ``name`` in memory, and the group's attributes.

    Raises
    ------
    StoreError
        The file is unreadable or has no such group.
    """
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise StoreError(f"{str(path)!r} is not a readable HDF5 file ({exc})") from None
    with f:
        if name not in f:
            raise StoreError(f"{str(path)!r} has no /{name}; run `drillmc post {path}` first")
        group = f[name]
        data = {}
        for key, ds in group.items():
            value = ds[()]
            if ds.dtype.kind == "O":
                value = np.array([v.decode() if isinstance(v, bytes) else v for v in value])
            data[key] = value
        return data, dict(group.attrs)

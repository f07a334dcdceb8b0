"""A run's results to read: :class:`Result`, from memory or an open HDF5 file."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .._version import __version__
from ..config import Config
from ..errors import StoreError
from ..files import H5_ERRORS, open_for_reading, reason
from .layout import PARTIAL, check_layout, drive_bytes, text_attr, trajectory_names


@dataclass
class Result:
    """An ensemble's results, from memory or from an open HDF5 file.

    ``bit_speed`` and ``torque_on_bit`` are ``(sample, time)`` arrays [rad/s], [N m] (h5py
    datasets for a file: index them to read), ``None`` for a summary-only run
    (``output.trajectories = false``); ``trajectories`` holds every stored trajectory by name
    (a chain's motor torque, string torque and speeds too); everything else is read into
    memory.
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
    trajectories: dict[str, Any] = field(default_factory=dict)
    block_crc32: np.ndarray | None = None
    version: str = __version__
    _file: h5py.File | None = field(default=None, repr=False)

    @property
    def identity(self) -> str:
        """A digest naming this result: its configuration, the drillmc version that wrote it,
        every block's CRC32 and a measured drive's knots (what an analysis file records as its
        source)."""
        h = hashlib.sha256()
        h.update(self.config_text.encode() + b"\0" + self.version.encode() + b"\0")
        if self.block_crc32 is not None:
            h.update(np.ascontiguousarray(self.block_crc32, dtype="<u4").tobytes())
        drive = self.config.drive if self.config is not None else None
        if drive is not None:
            h.update(b"drive\0" + drive_bytes(*drive.knots))
        return h.hexdigest()

    @property
    def n_samples(self) -> int:
        return len(self.summary["nonfinite"])

    @property
    def has_trajectories(self) -> bool:
        """Whether the bit speed and torque on bit are stored (not a summary-only run)."""
        return self.bit_speed is not None

    def to_xarray(self, group: str | None = None):
        """This result as an :class:`xarray.Dataset`: what ``xarray.open_dataset(path,
        engine="h5netcdf", group=group)`` gives of the file it is, or would be, written to.

        ``group=None`` is the root: the trajectories ``(sample, [inertia,] time)`` with their
        coordinates and the file's root attributes (``config``, ``seed``, ``complete``, ...);
        ``"parameters"`` and ``"summary"`` are one variable per parameter and per summary over
        ``sample`` (as in the file, without a coordinate there). Every variable has its
        ``units`` and ``long_name``. A file's root attribute ``checksums`` (the CRC32s of its
        stored items: its own integrity record) has no counterpart in memory. A result in
        memory is wrapped without copying its arrays;
        one read from a file is read from it lazily (while the result is open). Needs xarray
        and h5netcdf (``pip install xarray h5netcdf``), imported only here.

        Raises
        ------
        ConfigError
            xarray is not installed, or ``group`` is not one of those above.
        """
        from ..errors import ConfigError  # noqa: PLC0415

        if group not in (None, "parameters", "summary"):
            raise ConfigError("group", f"{group!r} is not None, 'parameters' or 'summary'")
        try:
            import h5netcdf  # noqa: F401, PLC0415  (optional dependencies)
            import xarray as xr  # noqa: PLC0415
        except ImportError:
            raise ConfigError("to_xarray", "needs xarray: pip install xarray h5netcdf") from None
        if self._file is not None:  # the open file itself (HDF5 refuses a second opening
            # with other locking flags in this process); closing the Dataset leaves it open
            import h5netcdf  # noqa: PLC0415

            store = xr.backends.H5NetCDFStore(h5netcdf.File(self._file, "r"), group=group)
            return xr.open_dataset(store)
        if self.path is not None:
            return xr.open_dataset(self.path, engine="h5netcdf", group=group)
        if self.config is None:
            raise ConfigError("to_xarray", "this result has no configuration to describe it")
        from .layout import SCALES, root_attrs, scale_values, trajectory_fields  # noqa: PLC0415

        config = self.config
        if group is not None:
            fields = config.matrix_parameters if group == "parameters" else config.summaries
            values = self.parameters if group == "parameters" else self.summary
            return xr.Dataset(
                {
                    f.name: xr.Variable(
                        ("sample",), np.asarray(values[f.name]), _described(f.units, f.long_name)
                    )
                    for f in fields
                }
            )
        coords = {
            name: xr.Variable((name,), values, _described(*SCALES[name]))
            for name, values in scale_values(config).items()
        }
        data = {
            f.name: xr.Variable(
                ("sample", *f.dims, "time"),
                self.trajectories[f.name],
                _described(f.units, f.long_name),
            )
            for f in trajectory_fields(config)
        }
        attrs = {k: _as_stored(v) for k, v in root_attrs(config, complete=self.complete).items()}
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> Result:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _described(units: str, long_name: str) -> dict[str, str]:
    return {"units": units, "long_name": long_name}


def _as_stored(value: Any) -> Any:
    """An attribute as h5py stores a Python int (int64, uint64 beyond it) and reads it back."""
    if isinstance(value, bool | int):
        return np.int64(value) if value < 2**63 else np.uint64(value)
    return value


def open_result(path: str | Path) -> Result:
    """Open a drillmc HDF5 file for reading (never for writing: a result is immutable).

    Raises
    ------
    StoreError
        The file is missing, not HDF5, not a drillmc result, or structurally damaged (one line
        saying what is wrong where; :func:`check_layout`).
    """
    path = Path(path)
    f = open_for_reading(path)
    try:
        if "drillmc_kind" in f.attrs:
            raise StoreError(
                f"{str(path)!r} is a drillmc {text_attr(f.attrs['drillmc_kind'])!r} analysis "
                f"file, not a result; give the result it names "
                f"({text_attr(f.attrs.get('source'))!r})"
            )
        config, facts = check_layout(f, path)
        try:
            time = f["time"][:]
            parameters = {n: f["parameters"][n][:] for n in config.matrix_names}
            summary = {s.name: f["summary"][s.name][:] for s in config.summaries}
            trajectories = {name: f[name] for name in trajectory_names(config)}
        except H5_ERRORS as exc:
            raise StoreError(f"{str(path)!r} is damaged ({reason(exc)})") from None
        return Result(
            config=config,
            config_text=str(f.attrs["config"]),
            time=time,
            bit_speed=trajectories.get("bit_speed"),
            torque_on_bit=trajectories.get("torque_on_bit"),
            trajectories=trajectories,
            parameters=parameters,
            summary=summary,
            complete=facts.complete and not path.name.endswith(PARTIAL),
            path=path,
            block_crc32=facts.block_crc32,
            version=text_attr(f.attrs["drillmc_version"]),
            _file=f,
        )
    except BaseException:
        f.close()
        raise

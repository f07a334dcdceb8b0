"""Parameter tables: a CSV file of one row a sample and one column a parameter, read once
(:mod:`drillmc.datafile`), and the values of a tabulated parameter given back (a result's
``/parameters/<name>``), checked as a table's column is."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import datafile
from ..errors import ConfigError
from ..schema import PARAMETER_NAMES
from .defaults import UNBOUNDED
from .values import _list, _short


@dataclass(frozen=True)
class _TableFile:
    """A parameter table as read once: its resolved path, its SHA-256 and its columns."""

    path: str
    digest: str
    columns: dict[str, np.ndarray]


def _read_table(
    path: str | Path, key: str, names: tuple[str, ...] = PARAMETER_NAMES
) -> _TableFile:
    """Read a parameter table once (:mod:`drillmc.datafile`; relative: to the working
    directory), its columns checked to be parameters (of ``names``, the model's) and finite,
    read-only views of one array."""
    file = datafile.read(path, key, "a CSV file")
    table = datafile.read_csv(file, key, "parameter names")
    for name in table.names:
        if name not in names:
            raise ConfigError(
                key, f"column {_short(name)} is not a parameter; allowed: {_list(names)}"
            )
    for j, name in enumerate(table.names):
        column = table.values[:, j]
        if name in UNBOUNDED:  # a torque limit may be inf, "none"
            column = np.where(column == math.inf, 0.0, column)
        datafile.check_values(
            column, key, where=table.where, label=f"column {name!r}", largest=sys.float_info.max
        )
    table.values.setflags(write=False)  # the configuration's values
    columns = {name: table.values[:, j] for j, name in enumerate(table.names)}
    return _TableFile(file.path, file.digest, columns)


def read_parameter_table(
    path: str | Path, *, key: str = "parameter_table", names: tuple[str, ...] = PARAMETER_NAMES
) -> dict[str, np.ndarray]:
    """Read a CSV parameter table: a header of parameter names, one row of numbers a sample.

    Parameters
    ----------
    path
        A regular file (a FIFO, a device or a directory is refused unread); relative: to the
        working directory.
    key
        The setting that named the table, for the errors (by default :func:`load_config`'s
        ``parameter_table``).

    Returns
    -------
    dict
        Each column as a float64 array (read-only), by parameter name.

    Raises
    ------
    ConfigError
        Keyed ``key``, in one line naming the first bad line (:func:`drillmc.datafile.read_csv`),
        a column that is not a parameter, or a value that is not a finite number.
    """
    return _read_table(path, key, names).columns


def _stored_column(key: str, file: str, values: Any, unbounded: bool = False) -> np.ndarray:
    """A tabulated parameter's values given to :func:`config_from_dict` (``table_values``),
    checked as a table's column is: one finite number per sample (``unbounded``: or ``inf``,
    a torque limit's "none")."""
    if values is None:
        raise ConfigError(
            key,
            f"is tabulated (from {_short(file)}), but no values were given for it; the table "
            "is not read again",
        )
    try:
        array = np.asarray(values)
    except (TypeError, ValueError) as exc:  # e.g. a ragged list
        raise ConfigError(key, f"the values given are not an array of numbers ({exc})") from None
    if array.dtype.kind not in "iuf":
        raise ConfigError(key, f"the values given are {array.dtype}, not real numbers")
    if array.ndim != 1 or array.size == 0:
        raise ConfigError(
            key, f"the values given have shape {array.shape}; expected one per sample"
        )
    column = array.astype(np.float64)  # a copy: the configuration owns its values
    bad = np.flatnonzero(~(np.isfinite(column) | (unbounded & (column == math.inf))))
    if bad.size:
        raise ConfigError(
            key, f"the value of sample {bad[0]} is {column[bad[0]]}, not a finite number"
        )
    return column

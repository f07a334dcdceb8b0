"""CRC32s of a file's single items, by name: its root attribute ``checksums``.

``verify`` reads every block of a result back against its CRC32, but a result's axes
(``/time``, ``/sample``, ``/inertia``), its parameters, its drive and its attributes are not in
any block; an analysis file's ``content_crc32`` covers its datasets but not its attributes (a
fit's ``cost``). Each such item has its own CRC32 in the root attribute ``checksums``, a JSON
object, so that a flipped bit is refused naming the item it is in:

- ``"/time"``: a dataset's values;
- ``"@config"``: a root attribute's value;
- ``"/time@units"``: a dataset's attribute's value.

A value's CRC32 is over its type and shape and its bytes as HDF5 gives them back (text as
UTF-8, each string ended by a zero byte). The attribute is written once every item it covers is
(a result's at its creation, an analysis file's as it is built); a file written before it has
none, and is checked as before (:func:`check` returns ``None``).
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Iterable
from typing import Any

import h5py
import numpy as np

#: The root attribute.
KEY = "checksums"
#: The attributes of a dataset covered (HDF5's own dimension-scale bookkeeping is not).
DATASET_ATTRS = ("units", "long_name")


def value_crc32(value: Any) -> int:
    """The CRC32 of an item's value as h5py reads it back (see the module)."""
    a = np.asarray(value)
    if a.dtype.kind in "OUS":
        crc = zlib.crc32(f"text{a.shape}".encode())
        for item in a.ravel():
            text = item.decode() if isinstance(item, bytes) else str(item)
            crc = zlib.crc32(text.encode() + b"\0", crc)
        return crc
    crc = zlib.crc32(f"{a.dtype.str}{a.shape}".encode())
    return zlib.crc32(np.ascontiguousarray(a).tobytes(), crc)


def _read(f: h5py.File, item: str) -> Any:
    path, _, attr = item.partition("@")
    obj = f[path] if path else f
    if attr:
        return obj.attrs[attr]
    return obj[()]


def items(
    f: h5py.File, *, skip_data: Iterable[str] = (), skip_attrs: Iterable[str] = ()
) -> list[str]:
    """Every item of ``f``: its root attributes (but ``skip_attrs``), every dataset's values
    (but those whose path, without the leading ``/``, is in ``skip_data`` or under a group
    ending in ``/`` there) and their :data:`DATASET_ATTRS`."""
    skip_data, skip_attrs = tuple(skip_data), {*skip_attrs, KEY}
    out = [f"@{name}" for name in f.attrs if name not in skip_attrs]

    def visit(name: str, obj: Any) -> None:
        if not isinstance(obj, h5py.Dataset):
            return
        if not any(name == s or (s.endswith("/") and name.startswith(s)) for s in skip_data):
            out.append(f"/{name}")
        out.extend(f"/{name}@{a}" for a in DATASET_ATTRS if a in obj.attrs)

    f.visititems(visit)
    return sorted(out)


def table(f: h5py.File, names: Iterable[str]) -> dict[str, int]:
    """The CRC32 of each item ``names`` as ``f`` holds it now."""
    return {name: value_crc32(_read(f, name)) for name in names}


def seal(f: h5py.File, names: Iterable[str]) -> None:
    """Write ``checksums``: the CRC32 of each item ``names`` (``f`` open for writing)."""
    f.attrs[KEY] = json.dumps(table(f, names), sort_keys=True)


def check(f: h5py.File) -> list[str] | None:
    """The items of ``f`` that do not match their CRC32 (or are missing), in words; ``None``
    if ``f`` has no ``checksums`` (a file written before them)."""
    if KEY not in f.attrs:
        return None
    try:
        raw = f.attrs[KEY]
        stored = json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
        if not isinstance(stored, dict):
            raise ValueError
    except (ValueError, TypeError, OSError):
        return [f"its attribute {KEY!r} (the CRC32 of its items)"]
    bad = []
    for name, crc in sorted(stored.items()):
        try:
            ok = value_crc32(_read(f, name)) == crc
        except (KeyError, OSError, ValueError, TypeError, RuntimeError):
            bad.append(f"{describe(name)} (missing or unreadable)")
            continue
        if not ok:
            bad.append(describe(name))
    return bad


def describe(item: str) -> str:
    """An item's name in words: ``/time``, ``the attribute 'cost'``, ``/time's attribute
    'units'``."""
    path, _, attr = item.partition("@")
    if not attr:
        return path
    return f"the attribute {attr!r}" if not path else f"{path}'s attribute {attr!r}"

"""Laws, tops and sensors of other installed packages, found through entry points.

A package adds a bit-rock law, a top boundary or a sensor to drillmc, without an edit to
drillmc, by an entry point in the group of what it adds (as xarray finds its backends)::

    [project.entry-points."drillmc.laws"]       # "drillmc.tops", "drillmc.sensors"
    demo_coulomb = "drillmc_plugin_demo.demo_coulomb"

The entry point names a module, under the name of what the module defines (a law's ``name``, a
top's ``kind``, a sensor's ``name``), and drillmc takes that module's ``LAW`` (``TOP``,
``SENSOR``) as it takes an in-tree module's: a copy of ``drillmc/laws/coulomb.py`` under another
name (the law's ``name`` and its columns class's), with its package-relative imports made
absolute, is a working plugin. A sensor module's ``SENSOR`` is a
:class:`~drillmc.sensors.base.Reading` or an :class:`~drillmc.sensors.base.Instrument`, and
goes into the registry of its kind.

A :class:`Registry` (:data:`drillmc.laws.LAWS`, :data:`drillmc.tops.TOPS`,
:data:`drillmc.sensors.READINGS`, :data:`drillmc.sensors.INSTRUMENTS`) holds the in-tree
entries from the start and reads its group's entry points the first time it is looked in, once
a process: importing drillmc imports no plugin. A plugin that cannot be taken (its module does
not import, lacks the attribute or holds the wrong type, its name is not its entry point's or is
taken) is a :class:`PluginError` at that first look, one line naming the entry point and its
package.
"""

from __future__ import annotations

import importlib
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from typing import Any, Generic, TypeVar

from .errors import ConfigError

T = TypeVar("T")


class PluginError(ConfigError):
    """An entry point of drillmc's groups that cannot be taken.

    Parameters
    ----------
    entry_point
        The entry point (``group``, ``name``, ``value``).
    message
        What is wrong with it and what is expected.

    Attributes
    ----------
    group, name
        The entry point's group (``"drillmc.laws"``) and name.
    package
        The distribution that declares it, with its version (``"drillmc-plugin-demo 0.1.0"``).
    """

    def __init__(self, entry_point: EntryPoint, message: str) -> None:
        self.group = entry_point.group
        self.name = entry_point.name
        self.package = package_of(entry_point)
        super().__init__(f"entry point {self.group}:{self.name} (package {self.package})", message)


def package_of(entry_point: EntryPoint) -> str:
    """The name and version of the distribution that declares ``entry_point``."""
    dist = getattr(entry_point, "dist", None)
    if dist is None:
        return "unknown"
    return f"{dist.name} {dist.version}"


@dataclass(frozen=True)
class Group:
    """An entry-point group and what its modules define.

    Attributes
    ----------
    name
        The group (``"drillmc.laws"``).
    attribute
        The module attribute drillmc takes (``"LAW"``).
    kinds
        The classes that attribute may be an instance of (``(Law,)``; a sensor's: a reading or
        an instrument).
    key
        The attribute of the object that names it, the entry point's name (``"name"``, a top's
        ``"kind"``).
    what
        What the group adds, for messages (``"law"``).
    example
        The in-tree module a plugin's module is written like, as a message ends
        (``"as drillmc/laws/coulomb.py does"``).
    classes
        The columns tuple classes an object brings into the kernel (a law's ``columns``, a
        top's and its modes'): numba tells them apart by their class names, which must be
        distinct across every law and top (:mod:`drillmc.kernel.physics`).
    """

    name: str
    attribute: str
    kinds: tuple[type, ...]
    key: str
    what: str
    example: str
    classes: Callable[[Any], Iterable[type]] = lambda value: ()

    def name_of(self, value: Any) -> str:
        """The name ``value`` is registered by."""
        return getattr(value, self.key)


@dataclass(frozen=True)
class Plugin:
    """One entry point taken: its module's object."""

    entry_point: EntryPoint
    value: Any


# Every columns class name in the registries, with what holds it (``"law 'coulomb'"``).
_CLASSES: dict[str, tuple[type, str]] = {}
# Each group's plugins, by group name, loaded once.
_LOADED: dict[str, tuple[Plugin, ...]] = {}
# Held while a registry is built: importing a plugin's module may build another registry.
_LOCK = threading.RLock()


def _claim(group: Group, value: Any, entry_point: EntryPoint | None = None) -> None:
    """Record the columns classes of ``value``; a plugin's whose name is taken is refused."""
    holder = f"{group.what} {group.name_of(value)!r}"
    for cls in group.classes(value):
        taken = _CLASSES.get(cls.__name__)
        if taken is not None and taken[0] is not cls and entry_point is not None:
            raise PluginError(
                entry_point,
                f"its columns class is named {cls.__name__!r}, as "
                f"the columns class of the {taken[1]} is; numba tells laws and "
                f"tops apart by that name: name the class after the "
                f"{group.what} ({group.name_of(value)!r})",
            )
        _CLASSES.setdefault(cls.__name__, (cls, holder))


def load(group: Group) -> tuple[Plugin, ...]:
    """Every entry point of ``group``, its module imported and its object checked, in the order
    of their names; loaded once a process.

    Raises
    ------
    PluginError
        An entry point names an object rather than a module, its module does not import or
        lacks ``group.attribute``, the attribute is not of ``group.kinds``, or it is not named
        as its entry point.
    """
    with _LOCK:
        if group.name not in _LOADED:
            found = sorted(entry_points(group=group.name), key=lambda ep: (ep.name, ep.value))
            _LOADED[group.name] = tuple(Plugin(ep, _take(group, ep)) for ep in found)
        return _LOADED[group.name]


def _take(group: Group, ep: EntryPoint) -> Any:
    if ep.attr:
        raise PluginError(
            ep,
            f"names {ep.value!r}; an entry point of {group.name} names a "
            f"module, whose {group.attribute} drillmc takes",
        )
    try:
        module = importlib.import_module(ep.module)
    except Exception as exc:  # noqa: BLE001 - any failure of a plugin's import is its package's
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise PluginError(
            ep, f"cannot import {ep.module}: {type(exc).__name__}{': ' + first if first else ''}"
        ) from exc
    kinds = " or ".join(f"{k.__module__}.{k.__qualname__}" for k in group.kinds)
    if not hasattr(module, group.attribute):
        raise PluginError(
            ep,
            f"module {ep.module} has no {group.attribute}: a {group.what} "
            f"plugin's module defines {group.attribute}, a {kinds}, "
            f"{group.example}",
        )
    value = getattr(module, group.attribute)
    if not isinstance(value, group.kinds):
        raise PluginError(
            ep, f"{ep.module}.{group.attribute} is a {type(value).__name__}, not a {kinds}"
        )
    name = group.name_of(value)
    if name != ep.name:
        raise PluginError(
            ep,
            f"{ep.module}.{group.attribute} is the {group.what} {name!r}: "
            f"an entry point is named as the {group.what} it adds (its "
            f"{group.key})",
        )
    return value


class Registry(Mapping[str, T], Generic[T]):
    """drillmc's own objects of one kind by name, and the plugins of their entry-point group,
    read the first time the registry is looked in.

    Parameters
    ----------
    group
        The entry-point group (:class:`Group`).
    accept
        The class of this registry's objects (a group may hold several: a sensor's reading or
        instrument); the group's plugins of another class belong to another registry.
    own
        drillmc's own objects, in their order; the plugins follow, by name.
    """

    def __init__(self, group: Group, accept: type, own: Iterable[T]) -> None:
        self.group = group
        self.accept = accept
        self._own: dict[str, T] = {group.name_of(value): value for value in own}
        self._all: dict[str, T] | None = None
        self._building = False
        for value in self._own.values():
            _claim(group, value)

    def _entries(self) -> dict[str, T]:
        if self._all is not None:
            return self._all
        with _LOCK:
            if self._all is None:
                if self._building:  # a plugin's import looked in: drillmc's own so far
                    return self._own
                self._building = True
                try:
                    self._all = self._build()
                finally:
                    self._building = False
        return self._all

    def _build(self) -> dict[str, T]:
        entries = dict(self._own)
        origin: dict[str, EntryPoint] = {}
        for plugin in load(self.group):
            if not isinstance(plugin.value, self.accept):
                continue
            ep, name = plugin.entry_point, self.group.name_of(plugin.value)
            if name in self._own:
                raise PluginError(
                    ep,
                    f"the {self.group.what} {name!r} is drillmc's own; give "
                    f"the plugin's a name of its own",
                )
            if name in origin:
                raise PluginError(
                    ep,
                    f"the {self.group.what} {name!r} is also the entry point "
                    f"{origin[name].value!r} of package "
                    f"{package_of(origin[name])}",
                )
            _claim(self.group, plugin.value, ep)
            origin[name] = ep
            entries[name] = plugin.value
        return entries

    def __getitem__(self, name: str) -> T:
        return self._entries()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries())

    def __len__(self) -> int:
        return len(self._entries())

    def __contains__(self, name: object) -> bool:
        return name in self._entries()

    def __repr__(self) -> str:
        return f"Registry({self.group.name!r}, {list(self)!r})"


__all__ = ["Group", "Plugin", "PluginError", "Registry", "load", "package_of"]

"""A drill string from its geometry: sections of tube cut into segments and lumped into a chain of
inertias, springs and dampers (``docs/spec.md`` section 7, "From geometry").

A section of length ``L`` [m], outer and inner diameters ``D``, ``d`` [m], shear modulus ``G``
[Pa] and density ``rho`` [kg/m^3] has the polar moment ``I_p = pi (D^4 - d^4) / 32`` [m^4]. Cut
into ``n`` segments of length ``L / n``, each segment is a spring of stiffness ``G I_p n / L``
[N m/rad] (a damper ``c`` [N m s/rad] across it, optional) whose inertia ``rho I_p L / n``
[kg m^2] is split half to each of its two end nodes. Sections are stacked from the top (the drill
pipe) to the bottom (the BHA): the last node of one is the first of the next, and the last node of
all is the bit. So an inner node carries half of each of its two segments and the two end nodes
half a segment each ("half-segment ends": the lumping whose error in the frequencies falls as
``1/n^2``; giving every node a whole segment, "equal lumps", errs as ``1/n``)::

    pipe = Section("pipe", L=1000.0, D=0.127, d=0.1086, G=79.3e9, rho=7850.0, n=20)
    bha = Section("bha", L=200.0, D=0.2286, d=0.0762, G=79.3e9, rho=7850.0, n=4)
    chain = lump([pipe, bha], top_free=False, bit_inertia=0.0)
    chain.J, chain.k, chain.c, chain.d      # for drillmc.models.modes.natural_modes(...)

The top is either free (a top drive or rotary table: an inertia of its own, so the top node is
the chain's first inertia and the drive's ``top_inertia`` is added to it) or clamped (a prescribed
speed: the top node moves as it is told whatever its inertia, so its half-segment is the drive's
and leaves the chain, whose first inertia is then the first node below the clamp, joined to the
clamp by ``k[0]``). This module is ordinary numpy (no numba).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError


@dataclass(frozen=True)
class Section:
    """A section of the string (drill pipe, heavy-weight pipe, BHA): a uniform tube.

    Attributes
    ----------
    name
        What to call it (``"pipe"``, ``"bha"``); it names the section's nodes (:class:`Lumped`).
    L
        Length [m], > 0.
    D
        Outer diameter [m], > 0.
    d
        Inner diameter [m], ``0 <= d < D`` (0: a solid bar).
    G
        Shear modulus [Pa], > 0 (steel: about 79.3e9).
    rho
        Density [kg/m^3], > 0 (steel: about 7850).
    n
        Segments the section is cut into, an integer >= 1.
    c
        Damping across each segment [N m s/rad], >= 0 (default 0): each of the section's
        springs gets a damper ``c`` in parallel. Per segment, not per metre, so cutting finer
        at the same ``c`` changes the string's damping; scale it with ``n`` if that is meant.
    local_damping
        Damping to the surroundings (the mud, the borehole wall) per unit length [N m s/rad per
        m], >= 0 (default 0); lumped like the inertia, ``local_damping L / n`` per segment split
        half to each end node.

    Construction does not validate; :meth:`check` does (and :func:`lump` checks every section),
    so the error can name the section's key in the configuration.
    """

    name: str
    L: float
    D: float
    d: float
    G: float
    rho: float
    n: int
    c: float = 0.0
    local_damping: float = 0.0

    @property
    def polar_moment(self) -> float:
        """``I_p = pi (D^4 - d^4) / 32`` [m^4]."""
        return math.pi * (self.D**4 - self.d**4) / 32.0

    @property
    def segment_inertia(self) -> float:
        """A segment's inertia ``rho I_p L / n`` [kg m^2]."""
        return self.rho * self.polar_moment * self.L / self.n

    @property
    def segment_stiffness(self) -> float:
        """A segment's torsional stiffness ``G I_p n / L`` [N m/rad]."""
        return self.G * self.polar_moment * self.n / self.L

    @property
    def wave_speed(self) -> float:
        """The torsional wave speed ``sqrt(G / rho)`` [m/s] (steel: about 3,180)."""
        return math.sqrt(self.G / self.rho)

    def check(
        self, key: str = "string.sections[0]", names: Mapping[str, str] | None = None
    ) -> None:
        """Validate the section.

        Parameters
        ----------
        key
            The section's dotted key in the configuration; an error names ``KEY.FIELD``.
        names
            The key a configuration gives each field under (``{"L": "length", "D":
            "outer_diameter", ...}``), so that an error names the user's key; by default the
            fields' own names.

        Raises
        ------
        ConfigError
            ``name`` is not a non-empty string; ``L``, ``D``, ``G`` or ``rho`` is not a finite
            number > 0; ``d`` not a finite number >= 0; ``d >= D`` (keyed ``D``); ``n`` not an
            integer >= 1; ``c`` or ``local_damping`` not a finite number >= 0; or the segment's
            inertia or stiffness is not a finite number > 0 in floating point (a diameter of
            1e100 m: keyed ``D``).
        """
        names = dict(names or {})

        def field_key(field: str) -> str:
            return f"{key}.{names.get(field, field)}"

        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(field_key("name"), f"{self.name!r} is not a non-empty string")
        for field, unit in (("L", "m"), ("D", "m"), ("G", "Pa"), ("rho", "kg/m^3")):
            _number(self, field, field_key(field), unit, positive=True)
        for field, unit in (("d", "m"), ("c", "N m s/rad"), ("local_damping", "N m s/rad/m")):
            _number(self, field, field_key(field), unit, positive=False)
        outer, inner = names.get("D", "D"), names.get("d", "d")
        if self.d >= self.D:
            raise ConfigError(
                field_key("D"),
                f"the outer diameter {outer} = {self.D!r} m must "
                f"exceed the inner diameter {inner} = {self.d!r} m",
            )
        n = self.n
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise ConfigError(field_key("n"), f"{n!r} is not a whole number of segments >= 1")
        # What the lumping computes must be a number: D**4 overflows beyond about 1e77 m, and
        # the products rho I_p L / n, G I_p n / L overflow (or underflow to 0) well before.
        try:
            values = (self.polar_moment, self.segment_inertia, self.segment_stiffness)
        except OverflowError:
            values = (math.inf,) * 3
        if not all(math.isfinite(v) and v > 0 for v in values):
            given = ", ".join(
                f"{names.get(f, f)} = {getattr(self, f)!r}"
                for f in ("L", "D", "d", "G", "rho", "n")
            )
            raise ConfigError(
                field_key("D"),
                f"the section ({given}) gives a segment inertia "
                "rho I_p L / n or stiffness G I_p n / L, I_p = pi (D^4 - d^4) / "
                "32, that is not a finite number > 0 in floating point (about "
                "1e-300 to 1e300); give its values in m, Pa and kg/m^3",
            )


def _number(section: Section, field: str, key: str, unit: str, *, positive: bool) -> None:
    value = getattr(section, field)
    bound = "> 0" if positive else ">= 0"
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or not math.isfinite(value)
        or (value <= 0 if positive else value < 0)
    ):
        raise ConfigError(key, f"{value!r} is not a finite number {bound} [{unit}]")


@dataclass(frozen=True)
class Lumped:
    """A string lumped into a chain, top to bottom (the bit last), as :func:`lump` builds it.

    Attributes
    ----------
    J
        The nodes' inertias [kg m^2], ``(N,)``. With a free top ``J[0]`` is the top node (with
        the drive's inertia) and ``N`` is the segments plus one; with a clamped top ``J[0]`` is
        the first node below the clamp and ``N`` is the segments.
    k
        The springs' stiffnesses [N m/rad], one per segment. Free top: ``(N - 1,)``, ``k[i]``
        joins ``J[i]`` to ``J[i + 1]``. Clamped top: ``(N,)``, ``k[0]`` joins the clamp to
        ``J[0]`` and ``k[i]`` joins ``J[i - 1]`` to ``J[i]``.
    c
        The dampers across the springs [N m s/rad], as ``k``.
    d
        The local damping on each node [N m s/rad], as ``J``.
    z
        Each node's distance from the top of the string [m], as ``J`` (the bit's is the string's
        length).
    names
        Each node's name: ``"top"`` (a free top's node), ``"SECTION.i"`` for the node at the
        lower end of the section's ``i``-th segment (``i = 1 .. n``), and ``"bit"`` last.
    top_free
        Whether the top is free (a driven top) or clamped (a prescribed speed).
    """

    J: np.ndarray
    k: np.ndarray
    c: np.ndarray
    d: np.ndarray
    z: np.ndarray
    names: tuple[str, ...]
    top_free: bool


def lump(
    sections: Sequence[Section],
    *,
    top_free: bool,
    bit_inertia: float = 0.0,
    top_inertia: float = 0.0,
    key: str = "string.sections",
    names: Mapping[str, str] | None = None,
) -> Lumped:
    """Lump sections of tube, stacked top (pipe) to bottom (BHA), into a chain of inertias.

    Every segment of every section puts half its inertia ``rho I_p L / n`` (and half its local
    damping ``local_damping L / n``) on each of its two end nodes and a spring ``G I_p n / L``
    with its damper ``c`` between them (see the module).

    Parameters
    ----------
    sections
        The sections, top first; at least one.
    top_free
        ``True``: the top is an inertia (a top drive or rotary table), the chain's first node.
        ``False``: the top is clamped to a prescribed speed; its node's half-segment and local
        damping are the drive's, not the chain's, and the chain starts at the node below.
    bit_inertia
        Added to the last node, the bit [kg m^2], >= 0 (default 0: the bit is the BHA's end).
    top_inertia
        Added to the top node, the drive's own inertia ``J_0`` [kg m^2], >= 0; only with a free
        top (a prescribed speed has no inertia to add to).
    key
        The sections' key in the configuration: an error in section ``i`` names
        ``KEY[i].FIELD``.
    names
        The key a configuration gives each field under (:meth:`Section.check`).

    Returns
    -------
    Lumped
        ``J``, ``k``, ``c``, ``d``, the nodes' depths and names.

    Raises
    ------
    ConfigError
        No sections, a section is not a :class:`Section` or fails :meth:`Section.check`, or
        ``bit_inertia`` / ``top_inertia`` is negative or not finite, or ``top_inertia`` is given
        with a clamped top.
    """
    _check_lump(sections, top_free, bit_inertia, top_inertia, key, names)
    n_segments = sum(int(s.n) for s in sections)
    J = np.zeros(n_segments + 1)
    d = np.zeros(n_segments + 1)
    z = np.zeros(n_segments + 1)
    k = np.empty(n_segments)
    c = np.empty(n_segments)
    names = ["top"]
    j = 0  # the segment's upper node
    for s in sections:
        n = int(s.n)
        half_inertia = 0.5 * s.segment_inertia
        half_damping = 0.5 * s.local_damping * s.L / n
        for i in range(n):
            J[j] += half_inertia
            J[j + 1] += half_inertia
            d[j] += half_damping
            d[j + 1] += half_damping
            k[j] = s.segment_stiffness
            c[j] = s.c
            z[j + 1] = z[j] + s.L / n
            names.append(f"{s.name}.{i + 1}")
            j += 1
    names[-1] = "bit"
    J[-1] += bit_inertia
    for what, values in (("inertia", J), ("local damping", d)):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:  # two huge halves summed at a node, or a huge bit_inertia
            raise ConfigError(
                key,
                f"the lumped {what} of the node {names[bad[0]]!r} is "
                f"{values[bad[0]]!r}: beyond floating point; give the sections' "
                "values in m, Pa and kg/m^3",
            )
    if top_free:
        J[0] += top_inertia
    else:  # the top node is the drive: its half-segment leaves the chain
        J, d, z, names = J[1:], d[1:], z[1:], names[1:]
    return Lumped(J=J, k=k, c=c, d=d, z=z, names=tuple(names), top_free=bool(top_free))


def _check_lump(
    sections: Sequence[Section],
    top_free: bool,
    bit_inertia: float,
    top_inertia: float,
    key: str,
    names: Mapping[str, str] | None,
) -> None:
    """:func:`lump`'s arguments checked (its ``Raises``), before any lumping."""
    if isinstance(sections, Section) or not isinstance(sections, Sequence) or not sections:
        raise ConfigError(key, "needs a list of at least one section, top first")
    for i, section in enumerate(sections):
        if not isinstance(section, Section):
            raise ConfigError(f"{key}[{i}]", f"{section!r} is not a Section")
        section.check(f"{key}[{i}]", names)
    for name, value in (("string.bit_inertia", bit_inertia), ("top.J", top_inertia)):
        if (
            isinstance(value, bool)
            or not isinstance(value, numbers.Real)
            or not math.isfinite(value)
            or value < 0
        ):
            raise ConfigError(name, f"{value!r} is not a finite inertia >= 0 [kg m^2]")
    if top_inertia and not top_free:
        raise ConfigError(
            "top.J",
            "a prescribed (clamped) top speed has no inertia; the top's "
            "inertia needs a free (driven) top",
        )

"""A chain's undamped natural frequencies and mode shapes (``drillmc modes CONFIG``, issue 20
point 6; ``docs/spec.md`` section 7).

The chain of inertias ``J`` [kg m^2] and springs ``k`` [N m/rad], damping left out, vibrates
freely as ``theta(t) = x cos(w t)`` where ``K x = w^2 M x``, ``M = diag(J)`` and ``K`` the
(tridiagonal) stiffness matrix: a generalised symmetric eigenproblem, solved by
:func:`scipy.linalg.eigh`. The top is either

- **clamped** (a prescribed speed: a rotation imposed on the top adds no dynamics of its own, so
  for the modes the top is held still): ``J`` are the inertias below the clamp, ``k[0]`` joins
  ``J[0]`` to the clamp and ``k[i]`` joins ``J[i - 1]`` to ``J[i]`` (``len(k) == len(J)``); or
- **free** (a driven top: a top drive or rotary table is an inertia, and its controller is not a
  spring): ``J[0]`` is the top's inertia and ``k[i]`` joins ``J[i]`` to ``J[i + 1]``
  (``len(k) == len(J) - 1``). The string then also turns as a rigid body: a mode of frequency 0.

For the benchmark string of Navarro-Lopez and Cortes (2007) with the table free::

    modes = natural_modes([930, 2782.25, 750, 471.9698], [698.063, 1080, 907.48], top_free=True)
    modes.frequencies     # 0, 0.1365, 0.1790, 0.3168 Hz
    print(format_table(modes, ["table", "pipes", "bha", "bit"]))

This module is ordinary numpy and scipy (no numba); scipy is imported on the first solve.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

#: Below this (relative to the shape's largest entry) a shape's entry counts as zero when the
#: sign convention looks for the entry to make positive.
ZERO = 1e-9


@dataclass(frozen=True)
class NaturalModes:
    """A chain's undamped natural modes, lowest first.

    Attributes
    ----------
    frequencies
        The natural frequencies [Hz], ``(N,)``, ascending; with a free top the first is the
        rigid rotation's, exactly 0.
    shapes
        The mode shapes, ``(N, N)``: row ``m`` is mode ``m``'s amplitude at each inertia (top
        first, the bit last), scaled so that its largest ``|entry|`` is 1 and signed so that the
        bit's entry is positive (if the bit's entry is zero, the first nonzero entry). A free
        top's rigid mode is exactly all ones. The shapes are orthogonal in the mass inner
        product: ``shapes[i] @ (J * shapes[j]) == 0`` for ``i != j``.
    top_free
        Whether the top is free (a driven top) or clamped (a prescribed speed).
    """

    frequencies: np.ndarray
    shapes: np.ndarray
    top_free: bool

    @property
    def omegas(self) -> np.ndarray:
        """The natural angular frequencies [rad/s]."""
        return 2.0 * np.pi * self.frequencies

    @property
    def periods(self) -> np.ndarray:
        """The periods ``1 / f`` [s]; ``inf`` for a rigid mode."""
        with np.errstate(divide="ignore"):
            return np.where(self.frequencies > 0, 1.0 / self.frequencies, np.inf)

    @property
    def numbers(self) -> np.ndarray:
        """Each mode's number: from 0 (the rigid mode) with a free top, from 1 with a clamped
        one, so that a clamped uniform string's mode ``m`` is the continuum's
        ``f_m = (2m - 1) sqrt(G / rho) / (4 L)`` and a free top's first flexible mode is 1."""
        return np.arange(len(self.frequencies)) + (0 if self.top_free else 1)


def stiffness_matrix(k: np.ndarray, *, top_free: bool) -> np.ndarray:
    """The chain's stiffness matrix ``K`` [N m/rad] (see the module for ``k``'s layout)."""
    k = np.asarray(k, dtype=float)
    n = len(k) + (1 if top_free else 0)
    # each inertia is held by the spring above it and the one below it (a missing one: 0)
    above = np.concatenate([[0.0], k]) if top_free else k
    below = np.concatenate([k, [0.0]]) if top_free else np.concatenate([k[1:], [0.0]])
    coupling = k if top_free else k[1:]
    K = np.diag(above[:n] + below[:n])
    K -= np.diag(coupling, 1) + np.diag(coupling, -1)
    return K


def natural_modes(
    J: Sequence[float] | np.ndarray,
    k: Sequence[float] | np.ndarray,
    *,
    top_free: bool,
    key: str = "string",
) -> NaturalModes:
    """The undamped natural frequencies and mode shapes of a chain of inertias.

    Parameters
    ----------
    J
        The inertias [kg m^2], top first, the bit last, each finite and > 0.
    k
        The springs [N m/rad], each finite and > 0: ``len(J)`` of them with a clamped top
        (``k[0]`` to the clamp), ``len(J) - 1`` with a free one (``k[i]`` between ``J[i]`` and
        ``J[i + 1]``).
    top_free
        ``True`` for a driven top (``J[0]`` is its inertia; a rigid mode at 0 Hz), ``False``
        for a prescribed speed (the top clamped).
    key
        The chain's key in the configuration; an error names ``KEY.J`` or ``KEY.k``.

    Returns
    -------
    NaturalModes
        ``len(J)`` modes, ascending in frequency (see :class:`NaturalModes` for the shapes'
        scale and sign).

    Raises
    ------
    ConfigError
        ``J`` or ``k`` is not 1-D, has a non-finite or non-positive entry, or ``k`` has the
        wrong length for the top.
    """
    J = np.asarray(J, dtype=float)
    k = np.asarray(k, dtype=float)
    if J.ndim != 1 or len(J) == 0:
        raise ConfigError(f"{key}.J", "needs a list of at least one inertia [kg m^2]")
    want = len(J) - 1 if top_free else len(J)
    if k.ndim != 1 or len(k) != want:
        top = "a free (driven) top" if top_free else "a clamped (prescribed-speed) top"
        raise ConfigError(
            f"{key}.k", f"{len(J)} inertias under {top} need {want} springs, not {k.size}"
        )
    for name, values, unit in (("J", J, "kg m^2"), ("k", k, "N m/rad")):
        bad = ~(np.isfinite(values) & (values > 0))
        if bad.any():
            i = int(np.argmax(bad))
            raise ConfigError(
                f"{key}.{name}", f"entry {i} ({values[i]!r}) is not a finite number > 0 [{unit}]"
            )

    from scipy.linalg import eigh  # imported here: reading a result never imports scipy

    K = stiffness_matrix(k, top_free=top_free)
    w2, x = eigh(K, np.diag(J))
    w2 = np.clip(w2, 0.0, None)  # roundoff can put a rigid mode a hair below 0
    shapes = x.T.copy()
    if top_free:  # the rigid rotation, exactly (K's null vector)
        w2[0] = 0.0
        shapes[0] = 1.0
    shapes /= np.abs(shapes).max(axis=1, keepdims=True)
    for shape in shapes:
        nonzero = np.flatnonzero(np.abs(shape) > ZERO)
        pivot = len(shape) - 1 if abs(shape[-1]) > ZERO else nonzero[0]
        if shape[pivot] < 0:
            shape *= -1.0
    return NaturalModes(
        frequencies=np.sqrt(w2) / (2.0 * np.pi), shapes=shapes, top_free=bool(top_free)
    )


def format_table(
    modes: NaturalModes, names: Sequence[str], *, n_modes: int | None = None, digits: int = 4
) -> str:
    """A plain-text table of the modes: number, frequency [Hz], period [s], and the shape's
    entry at each inertia, one row per mode.

    Parameters
    ----------
    modes
        From :func:`natural_modes`.
    names
        The inertias' names, top first (``Lumped.names`` for a string from geometry).
    n_modes
        Show only the lowest this many modes (default all).
    digits
        Significant digits of the frequencies and periods.

    Raises
    ------
    ValueError
        ``names`` is not one name per inertia.
    """
    names = [str(name) for name in names]
    if len(names) != modes.shapes.shape[1]:
        raise ValueError(f"{len(names)} names for {modes.shapes.shape[1]} inertias")
    rows = range(
        len(modes.frequencies) if n_modes is None else min(n_modes, len(modes.frequencies))
    )

    def number(value: float) -> str:
        return "inf" if not np.isfinite(value) else f"{value:#.{digits}g}".rstrip(".")

    header = ["mode", "f [Hz]", "T [s]", *names]
    table = [
        [
            str(modes.numbers[m]),
            number(modes.frequencies[m]),
            number(modes.periods[m]),
            *(f"{x:+.3f}" for x in modes.shapes[m]),
        ]
        for m in rows
    ]
    widths = [max(len(row[i]) for row in [header, *table]) for i in range(len(header))]
    lines = [
        "  ".join(cell.rjust(w) for cell, w in zip(row, widths, strict=True))
        for row in [header, *table]
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append("shapes: amplitude at each inertia (top first), largest 1, the bit's positive")
    if modes.top_free:
        lines.append("mode 0: the free top's rigid rotation")
    return "\n".join(lines) + "\n"

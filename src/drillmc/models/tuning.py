"""A speed controller's gains from the string it drives (``[top] tune``; docs/spec.md section 10).

- ``"impedance"`` (Kyllingstad and Nessjoen 2009, SPE 119660): ``k_p = zeta`` and ``k_i = omega_1^2
  (J - J_c)``, so that the top's impedance ``Z(i omega) = c_r + k_p + i (omega (J - J_c) - k_i /
  omega)`` is the pipe's, with no reactance, at the string's lowest mode ``omega_1`` (top
  clamped, bit free): the torsional wave the bit sends up at that frequency is absorbed instead
  of reflected;
- ``"stiff"``: ``k_p = 50 zeta`` and ``k_i = (5 s^-2) J``, Simulator4nDOF's defaults, a top that
  reflects nearly everything.

``zeta`` is the characteristic impedance ``I_p sqrt(G rho)`` of the pipe just below the top: of
the first geometry section for a string from geometry, and for one given as lists the equivalent
``sqrt(k_1 J_1)`` of its first spring and inertia (a uniform pipe cut into segments of stiffness
``G I_p / dz`` and inertia ``rho I_p dz`` has exactly that). A ``z_torque`` top is tuned the same
way and takes ``zeta`` as its own. The gains replace any the file gives. A top is tunable if
its linear part declares a proportional and an integral gain (:func:`tunable`). Ordinary Python
(no numba).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from ..tops import Top
from .chain import Chain
from .modes import natural_modes

#: ``[top] tune``'s choices.
TUNINGS = ("impedance", "stiff")
#: ``tune = "none"``: the gains as given (in ``[top.kinds.KIND]``, a kind that the ``[top]``'s
#: tuning should not reach; in a grid, ``--grid top.tune=none,impedance``).
NO_TUNING = "none"
#: ``"stiff"``'s factors: ``k_p = 50 zeta``, ``k_i = 5 J`` [1/s^2].
STIFF_GAIN, STIFF_INTEGRAL = 50.0, 5.0


@dataclass(frozen=True)
class Tuning:
    """What a tuning chose, and from what.

    Attributes
    ----------
    how
        ``"impedance"`` or ``"stiff"``.
    gains
        The parameters it sets, by name: ``k_p`` [N m s/rad], ``k_i`` [N m/rad] (and a
        ``z_torque``'s ``zeta`` [N m s/rad]).
    zeta
        The pipe's characteristic impedance below the top [N m s/rad].
    source
        Where ``zeta`` came from, in words.
    f_1
        The string's lowest natural frequency, top clamped and bit free [Hz].
    """

    how: str
    gains: dict[str, float]
    zeta: float
    source: str
    f_1: float


def tunable(top: Top) -> bool:
    """The top is a PI on a speed error (its linear part names both gains)."""
    linear = top.linear
    return linear is not None and linear.gain is not None and linear.integral is not None


def tuned_names(top: Top) -> tuple[str, ...]:
    """The parameters a tuning of the tunable ``top`` sets: its gains (``k_p``, ``k_i``) and, if
    it has one, its ``zeta``."""
    names = (top.linear.gain, top.linear.integral)
    return names + (("zeta",) if "zeta" in {p.name for p in top.parameters} else ())


def pipe_impedance(section: Mapping[str, float]) -> float:
    """``I_p sqrt(G rho)`` [N m s/rad] of a geometry section (its ``outer_diameter``,
    ``inner_diameter`` [m], ``G`` [Pa] and ``rho`` [kg/m3])."""
    D, d = float(section["outer_diameter"]), float(section.get("inner_diameter", 0.0))
    polar = math.pi * (D**4 - d**4) / 32.0
    return polar * math.sqrt(float(section["G"]) * float(section["rho"]))


def tune(
    model: Chain,
    values: Mapping[str, float],
    how: str,
    first_section: Mapping[str, float] | None = None,
) -> Tuning:
    """The gains of ``how`` for ``model``'s top at the parameter values ``values`` (by name;
    the string's and the top's inertia), ``first_section`` the geometry section below the top
    (``None``: a string given as lists)."""
    names = model.string_names
    J = [values[n] for n in names["J"]]
    k = [values[n] for n in names["k"]]
    if first_section is not None:
        zeta = pipe_impedance(first_section)
        source = f"I_p sqrt(G rho) of {first_section.get('name', 'the first section')!s}"
    else:
        zeta = math.sqrt(k[0] * J[0])
        source = "sqrt(k_1 J_1), the lumped string's first spring and inertia"
    f_1 = float(natural_modes(J, k, top_free=False).frequencies[0])
    linear = model.top.linear
    if how == "impedance":
        k_p, k_i = zeta, (2.0 * math.pi * f_1) ** 2 * linear.mass(values)
    else:
        k_p, k_i = STIFF_GAIN * zeta, STIFF_INTEGRAL * values[linear.inertia]
    gains = dict(zip(tuned_names(model.top), (k_p, k_i, zeta), strict=False))
    return Tuning(how=how, gains=gains, zeta=zeta, source=source, f_1=f_1)

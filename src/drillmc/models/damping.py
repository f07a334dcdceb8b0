"""A chain's damped modes with its top and controller in the loop, the top's impedance and the
reflection of a torsional wave at it (``drillmc modes``; docs/spec.md section 10).

**Damped modes.** The chain is linearised about steady rotation at the reference speed ``Omega``
(every inertia at ``Omega``, the controller's states at their steady values): the string's
springs, dampers and local damping, the bit's damping ``c_b + dT_b/dw`` at ``w = Omega`` (the
law's slope in the layer asked for, the lower one by default: negative where friction weakens
with speed, the usual cause of stick-slip), and the top's rows from its own equations. Those are
the top module's ``rates`` (a top with modes: mode 0, its plain equations), differentiated here
with respect to its states and to the string's torque ``S_1``: no second statement of a
controller's physics, so that a new controller has its damped modes with no edit here. Each
complex pair ``lambda`` of the linearised system is a mode of frequency ``Im lambda / 2 pi``
[Hz] and damping ratio ``-Re lambda / |lambda|``; a negative ratio is unstable.

**Impedance and reflection.** With ``w_0 = Y(s) (-S_1)`` the top's speed answering the string's
torque, its impedance is ``Z = 1 / Y``: for a PI, ``Z(i omega) = c_r + k_p + i (omega J -
k_i / omega)``. A speed wave arriving from a pipe of characteristic impedance ``zeta`` is
reflected by ``r = (zeta - Z) / (zeta + Z)``: a top that matches the pipe (``Z = zeta``) absorbs
it, a stiff one (``|Z| >> zeta``) reflects it back down inverted. ``zeta`` is ``I_p sqrt(G rho)``
of the section below the top for a string from geometry, and for a lumped one the equivalent
``sqrt(k_1 J_1)`` of its first spring and inertia (a uniform pipe cut into segments has exactly
that impedance: ``k = G I_p / dz``, ``J = rho I_p dz``).

Ordinary numpy (no numba): the tops' functions are plain Python.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .chain import LAYERS, Chain


@dataclass(frozen=True)
class DampedModes:
    """A linearised chain's oscillatory modes, lowest first.

    Attributes
    ----------
    frequencies
        ``Im lambda / 2 pi`` of each complex pair [Hz], ascending.
    damping
        ``-Re lambda / |lambda|`` of each; negative: unstable.
    eigenvalues
        The pairs' ``lambda`` with ``Im lambda > 0`` [1/s].
    slope
        The bit-rock law's ``dT_b/dw`` at the reference speed [N m s/rad].
    speed
        The reference speed the chain is linearised about [rad/s].
    growing
        The real eigenvalues above 0 [1/s]: modes that grow without oscillating (a controller
        whose loop gain exceeds 1), unstable as a negative damping ratio is.
    """

    frequencies: np.ndarray
    damping: np.ndarray
    eigenvalues: np.ndarray
    slope: float
    speed: float
    growing: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def unstable(self) -> np.ndarray:
        """Each mode grows (a negative damping ratio)."""
        return self.damping < 0.0

    @property
    def stable(self) -> bool:
        """No mode grows, oscillating or not."""
        return not self.unstable.any() and self.growing.size == 0


def _row(specs, values: Mapping[str, float], columns: type) -> tuple[object, np.ndarray]:
    """A columns tuple and a parameter row holding ``values`` of ``specs`` in that order, for a
    law's or a top's plain Python functions."""
    return columns(*range(len(specs))), np.array([float(values[s.name]) for s in specs])


def law_slope(model: Chain, values: Mapping[str, float], speed: float, layer: int = 2) -> float:
    """The bit-rock law's slope ``dT_b/dw`` at ``w = speed > 0`` [N m s/rad], with the layer
    quantities of ``layer`` (1: the upper, 2: the lower), by central differences of its slip
    torque (a smooth function of the speed in slip)."""
    law = model.law
    cols, p = _row(law.parameters, values, law.columns)
    A, B = (values[LAYERS[q][layer - 1].name] for q in (law.layer[0], law.layer[-1]))
    h = 1e-6 * max(1.0, abs(speed))
    return (
        law.slip_torque(cols, p, speed + h, A, B) - law.slip_torque(cols, p, speed - h, A, B)
    ) / (2.0 * h)


def top_jacobian(
    model: Chain, values: Mapping[str, float], speed: float
) -> tuple[np.ndarray, np.ndarray]:
    """The top's linear rows, ``dx/dt = F x + g S_1 + ...`` at the reference speed ``speed``
    [rad/s]: ``F`` ``(m, m)`` and ``g`` ``(m,)`` for its ``m`` states, from its own ``rates``
    (a top with modes: its plain equations, the free mode's), differentiated by unit steps
    (its equations are affine in the state and ``S_1`` where no limit clips)."""
    top = model.top
    m = len(top.states)
    cols, p = _row(top.parameters, values, top.columns)

    def rates(x: np.ndarray, S_1: float) -> np.ndarray:
        return np.array(top.rates(cols, p, tuple(x), speed, S_1), float)

    x0 = np.zeros(m)
    if m:
        x0[0] = speed
    F = np.empty((m, m))
    for j in range(m):
        step = np.zeros(m)
        step[j] = 1.0
        F[:, j] = 0.5 * (rates(x0 + step, 0.0) - rates(x0 - step, 0.0))
    g = 0.5 * (rates(x0, 1.0) - rates(x0, -1.0))
    return F, g


def linearised(
    model: Chain, values: Mapping[str, float], layer: int = 2
) -> tuple[np.ndarray, float]:
    """The matrix of the chain linearised about steady rotation at the top's reference speed,
    over the kernel's state (twists, speeds, the top's rows), and the law's slope there
    [N m s/rad]: :meth:`~drillmc.models.chain.Chain.linear_rates` with the bit's damping at
    that speed and the top's rows from :func:`top_jacobian`."""
    n = model.n
    cols, p = _row(model.top.parameters, values, model.top.columns)
    speed = float(model.top.reference(cols, p))
    A = model.linear_rates(values)
    J_bit = values[model.string_names["J"][-1]]
    slope = law_slope(model, values, speed, layer)
    bit = 2 * n - 1
    A[bit, bit] += (model._law_slope(values) - slope) / J_bit  # the slope at speed, not at 0
    if model.top.inertia:
        top = 2 * n
        F, g = top_jacobian(model, values, speed)
        names = model.string_names
        k_1, c_1 = values[names["k"][0]], values[names["c"][0]]
        A[top:, :] = 0.0
        A[top:, top:] = F
        # S_1 = c_1 (w_0 - w_1) + k_1 phi_1, the top's speed w_0 its first row
        A[top:, 0] += g * k_1
        A[top:, n] -= g * c_1
        A[top:, top] += g * c_1
    return A, slope


def damped_modes(model: Chain, values: Mapping[str, float], layer: int = 2) -> DampedModes:
    """The oscillatory modes of :func:`linearised` (``values``: every parameter by name)."""
    A, slope = linearised(model, values, layer)
    lam = np.linalg.eigvals(A)
    scale = 1e-12 * max(1.0, float(np.abs(lam).max()))
    pairs = lam[lam.imag > scale]
    pairs = pairs[np.argsort(pairs.imag)]
    real = lam[np.abs(lam.imag) <= scale].real
    cols, p = _row(model.top.parameters, values, model.top.columns)
    return DampedModes(
        frequencies=pairs.imag / (2.0 * math.pi),
        damping=-pairs.real / np.abs(pairs),
        eigenvalues=pairs,
        slope=float(slope),
        speed=float(model.top.reference(cols, p)),
        growing=np.sort(real[real > scale])[::-1],
    )


def top_impedance(model: Chain, values: Mapping[str, float], omega: np.ndarray) -> np.ndarray:
    """The top's impedance ``Z(i omega) = -S_1 / w_0`` [N m s/rad] at angular frequencies
    ``omega`` [rad/s], from :func:`top_jacobian` (``w_0 = e_0 (s - F)^-1 g S_1``); infinite for
    a prescribed speed (a clamp)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    if not model.top.inertia:
        return np.full(omega.shape, np.inf + 0j)
    cols, p = _row(model.top.parameters, values, model.top.columns)
    F, g = top_jacobian(model, values, float(model.top.reference(cols, p)))
    eye = np.eye(len(g))
    return np.array([-1.0 / np.linalg.solve(1j * w * eye - F, g)[0] for w in omega])


def reflection(
    model: Chain, values: Mapping[str, float], omega: np.ndarray, zeta: float
) -> np.ndarray:
    """The top's reflection coefficient ``r = (zeta - Z) / (zeta + Z)`` for a speed wave at
    ``omega`` [rad/s] arriving from a pipe of impedance ``zeta`` [N m s/rad] (-1 at a clamp)."""
    Z = top_impedance(model, values, omega)
    with np.errstate(invalid="ignore"):
        return np.where(np.isinf(Z), -1.0 + 0j, (zeta - Z) / (zeta + Z))


def lumped_impedance(model: Chain, values: Mapping[str, float]) -> float:
    """``sqrt(k_1 J_1)`` [N m s/rad]: the characteristic impedance of a uniform pipe whose
    segments are the chain's first spring and first inertia below the top."""
    names = model.string_names
    return math.sqrt(values[names["k"][0]] * values[names["J"][0]])


def format_damped(
    modes: DampedModes,
    r: np.ndarray | None = None,
    *,
    layer: int = 2,
    n_modes: int | None = None,
    digits: int = 4,
) -> str:
    """A plain-text table of the damped modes (the lowest ``n_modes``, by default all):
    frequency [Hz], damping ratio, stability and, given the reflection coefficients ``r`` at
    each mode, ``|r|``."""
    header = ["mode", "f [Hz]", "damping", "", *(["|r|"] if r is not None else [])]
    rows = []
    shown = zip(modes.frequencies[:n_modes], modes.damping[:n_modes], strict=True)
    for m, (f, z) in enumerate(shown):
        label = "unstable" if z < 0 else "stable"
        cells = [str(m + 1), f"{f:#.{digits}g}", f"{z:+#.{digits - 1}g}", label]
        rows.append(cells + ([f"{abs(r[m]):.3f}"] if r is not None else []))
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header))]
    lines = [
        "  ".join(cell.rjust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
        for row in [header, *rows]
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    which = "lower" if layer == 2 else "upper"
    if modes.growing.size:
        rates = ", ".join(f"+{g:.4g}" for g in modes.growing)
        lines.append(f"unstable, growing without oscillating: real eigenvalues {rates} 1/s")
    lines.append(
        f"linearised about steady rotation at {modes.speed:g} rad/s; the bit's law by its slope "
        f"there in the {which} layer, dT/dw = {modes.slope:.4g} N m s/rad"
    )
    lines.append("damping ratio -Re(lambda)/|lambda|: negative grows (unstable)")
    return "\n".join(lines) + "\n"

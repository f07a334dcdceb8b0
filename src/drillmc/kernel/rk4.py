"""The slip equations and one classical Runge-Kutta step (docs/spec.md sections 1, 2 and 5).

In slip the state is the twist ``phi = Omega*t - theta_b`` [rad] and the bit speed ``w`` [rad/s]:

    d(phi)/dt = Omega(t) - w
    J_b dw/dt = T_eb - T_fb
    T_eb      = c*(Omega(t) - w) + k*phi - c_b*w
    T_fb      = s * (T_cb + (T_sb - T_cb) * exp(-gamma_b * s * w))

with the top speed ``Omega(t)`` at each stage's time (constant, or linear on the interval:
:mod:`drillmc.kernel.top_drive`)
with the slip direction ``s = sign(w)`` frozen for the step, so that a stage that overshoots
zero sees the smooth continuation of the decaying slip torque, not a kink.

``m`` holds the sample's constants (:class:`Constants`); ``prof`` the rock profile and the drive
on the current interval (:class:`drillmc.kernel.profile.Profile`), from its start ``tau = 0``.
The stage functions are shared by the kernel's two paths and by the speed-of-light kernel in
``benchmarks/``.
"""

from __future__ import annotations

from typing import NamedTuple

from ._jit import kernel_function
from .fastexp import exp
from .top_drive import drive_at


class Constants(NamedTuple):
    """One sample's constants of the slip equations (a numba named tuple)."""

    inv_J_b: float
    """``1/J_b``, the inverse bottom-hole assembly inertia [1/(kg m2)]."""
    c: float
    """Drill-pipe torsional damping [N m s/rad]."""
    c_b: float
    """Drilling-mud viscous damping at the bit [N m s/rad]."""
    k: float
    """Drill-pipe torsional stiffness [N m/rad]."""
    gamma_b: float
    """Decay rate of the slip torque with bit speed [s/rad]."""


@kernel_function
def slip_decay(w: float, s: float, gamma_b: float, serial: bool = False) -> float:
    """``exp(-gamma_b*s*w)``: how far the slip torque has fallen from ``T_sb`` towards ``T_cb``
    (``serial``: the ``exp`` for one value at a time, :func:`drillmc.kernel.fastexp.exp`)."""
    return exp(-gamma_b * s * w, serial)


@kernel_function
def slip_acceleration(
    tau: float, Omega: float, phi: float, w: float, s: float, m, prof, serial: bool = False
) -> float:
    """``dw/dt`` in slip [rad/s^2], ``tau`` seconds after the interval's start, where the top
    speed is ``Omega`` (:func:`stage_speeds`)."""
    return decayed_acceleration(slip_decay(w, s, m.gamma_b, serial), tau, Omega, phi, w, s, m,
                                prof)  # fmt: skip


@kernel_function
def decayed_acceleration(
    decay: float, tau: float, Omega: float, phi: float, w: float, s: float, m, prof
) -> float:
    """:func:`slip_acceleration` with its :func:`slip_decay` already known [rad/s^2]."""
    T_cb = prof.T_cb + prof.dT_cb * tau
    T_sb = prof.T_sb + prof.dT_sb * tau
    T_eb = m.c * (Omega - w) + m.k * phi - m.c_b * w
    T_fb = s * (T_cb + (T_sb - T_cb) * decay)
    return (T_eb - T_fb) * m.inv_J_b


@kernel_function
def stage2(phi: float, w: float, h: float, Omega_a: float, a1: float) -> tuple[float, float]:
    """RK4's second stage point ``(phi, w) + h/2 * f(stage 1)`` (``Omega_a``: the top speed at
    the step's start)."""
    half = 0.5 * h
    return phi + half * (Omega_a - w), w + half * a1


@kernel_function
def stage3(
    phi: float, w: float, h: float, Omega_m: float, a1: float, a2: float
) -> tuple[float, float]:
    """RK4's third stage point ``(phi, w) + h/2 * f(stage 2)`` (``Omega_m``: the top speed at
    the step's midpoint)."""
    half = 0.5 * h
    return phi + half * (Omega_m - (w + half * a1)), w + half * a2


@kernel_function
def stage4(
    phi: float, w: float, h: float, Omega_m: float, a2: float, a3: float
) -> tuple[float, float]:
    """RK4's fourth stage point ``(phi, w) + h * f(stage 3)``."""
    return phi + h * (Omega_m - (w + 0.5 * h * a2)), w + h * a3


@kernel_function
def combine(
    phi: float,
    w: float,
    h: float,
    Omega_a: float,
    Omega_m: float,
    Omega_e: float,
    a1: float,
    a2: float,
    a3: float,
    a4: float,
) -> tuple[float, float]:
    """The RK4 update from the four stages' accelerations ``a1..a4`` and the top speed at the
    step's start, midpoint and end."""
    half = 0.5 * h
    p1 = Omega_a - w
    p2 = Omega_m - (w + half * a1)
    p3 = Omega_m - (w + half * a2)
    p4 = Omega_e - (w + h * a3)
    sixth = h / 6.0
    return (
        phi + sixth * (p1 + 2.0 * p2 + 2.0 * p3 + p4),
        w + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
    )


@kernel_function
def stage_speeds(prof, tau: float, h: float) -> tuple[float, float, float]:
    """The top speed at a step's start ``tau``, midpoint and end [rad/s]."""
    return (
        drive_at(prof.Omega, prof.dOmega, tau),
        drive_at(prof.Omega, prof.dOmega, tau + 0.5 * h),
        drive_at(prof.Omega, prof.dOmega, tau + h),
    )


@kernel_function
def rk4_step(
    tau: float, phi: float, w: float, h: float, s: float, m, prof, serial: bool = False
) -> tuple[float, float]:
    """Advance ``(phi, w)`` in slip from ``tau`` by ``h`` seconds with classical RK4.

    The stages are the functions above, which the kernel's fast path also calls across lanes,
    one stage at a time: both compute the same values (with ``serial`` false; ``serial`` is for
    steps only the exact path takes, whose latency it shortens).
    """
    Omega_a, Omega_m, Omega_e = stage_speeds(prof, tau, h)
    half = 0.5 * h
    a1 = slip_acceleration(tau, Omega_a, phi, w, s, m, prof, serial)
    phi2, w2 = stage2(phi, w, h, Omega_a, a1)
    a2 = slip_acceleration(tau + half, Omega_m, phi2, w2, s, m, prof, serial)
    phi3, w3 = stage3(phi, w, h, Omega_m, a1, a2)
    a3 = slip_acceleration(tau + half, Omega_m, phi3, w3, s, m, prof, serial)
    phi4, w4 = stage4(phi, w, h, Omega_m, a2, a3)
    a4 = slip_acceleration(tau + h, Omega_e, phi4, w4, s, m, prof, serial)
    return combine(phi, w, h, Omega_a, Omega_m, Omega_e, a1, a2, a3, a4)

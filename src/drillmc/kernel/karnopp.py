"""Karnopp's stick/slip switch (docs/spec.md sections 2 and 5), as exact mode changes.

Literal evaluation of the Karnopp law in each RK4 stage never lands in the band
``|w| < D_v`` (1e-6 rad/s) at a practical step, so the bit chatters through zero. Instead the
integrator keeps a mode:

- slip ends where ``w`` reaches zero inside a step (:func:`locate_zero_speed`, to RK4's
  accuracy); there the bit sticks if ``|T_eb| <= T_sb``, or slips on in the direction of
  ``T_eb``;
- stick is exact (``w = 0``, the twist grows by the drive's turn, ``Omega*t`` for a constant
  drive) and ends where ``|T_eb|`` reaches ``T_sb`` (:func:`breakaway_delay`, in closed form:
  between the profile's breakpoints and the drive's knots ``T_sb`` is linear in time and
  ``T_eb`` linear or, while a measured drive accelerates, quadratic).

Locating the zero-speed instant replaces the band: ``D_v`` shifts that instant by
``D_v / |dw/dt|``, about 1e-8 s, far below the integrator's error, and is not used.
"""

from __future__ import annotations

import math

from ._jit import kernel_function
from .rk4 import rk4_step, slip_acceleration
from .top_drive import drive_at


@kernel_function
def slip_torque(s: float, decay: float, T_cb: float, T_sb: float) -> float:
    """Torque on bit in slip [N m] (Eq. 3): ``T_b * s``, decaying from ``T_sb`` to ``T_cb``
    (``decay``: :func:`drillmc.kernel.rk4.slip_decay`)."""
    return s * (T_cb + (T_sb - T_cb) * decay)


@kernel_function
def stick_torque(T_eb: float, T_sb: float) -> float:
    """Torque on bit at zero speed [N m] (Eq. 2): ``T_eb``, limited to ``+-T_sb``."""
    if abs(T_eb) <= T_sb:
        return T_eb
    return math.copysign(T_sb, T_eb)


@kernel_function
def breakaway_delay(
    T_eb0: float, dT_eb: float, T_sb0: float, dT_sb: float, span: float, q: float = 0.0
) -> float:
    """Seconds until ``|T_eb|`` reaches ``T_sb`` in stick, or -1 if not within ``span``.

    On the interval ``T_sb = T_sb0 + dT_sb * tau`` and ``T_eb = T_eb0 + dT_eb * tau + q * tau^2``:
    linear under a constant drive (``q = 0``, closed form), quadratic while a measured drive
    accelerates (``q = k * dOmega / 2``, :func:`first_root`).
    """
    if abs(T_eb0) > T_sb0:
        return 0.0
    if q != 0.0:
        rising = first_root(-q, dT_sb - dT_eb, T_sb0 - T_eb0, span)  # T_eb rising to +T_sb
        falling = first_root(q, dT_sb + dT_eb, T_sb0 + T_eb0, span)  # T_eb falling to -T_sb
        if rising < 0.0:
            return falling
        return rising if (falling < 0.0 or rising < falling) else falling
    best = -1.0
    rate = dT_eb - dT_sb  # T_eb rising to +T_sb
    if rate > 0.0:
        tau = (T_sb0 - T_eb0) / rate
        if tau <= span:
            best = tau
    rate = -dT_eb - dT_sb  # T_eb falling to -T_sb
    if rate > 0.0:
        tau = (T_sb0 + T_eb0) / rate
        if tau <= span and (best < 0.0 or tau < best):
            best = tau
    return best


@kernel_function
def first_root(a: float, b: float, g0: float, span: float) -> float:
    """The first ``tau`` in ``[0, span]`` where ``g(tau) = g0 + b*tau + a*tau^2`` (``g0 >= 0``)
    falls to zero, or -1 if it stays positive there.

    The roots in the cancellation-free form; a double root (``g`` touching zero) counts.
    """
    if a == 0.0:
        if b < 0.0:
            tau = -g0 / b
            return tau if tau <= span else -1.0
        return -1.0
    if g0 == 0.0:  # at zero now: falling (or level, then falling) breaks now, else at -b/a
        if b < 0.0 or (b == 0.0 and a < 0.0):
            return 0.0
        tau = -b / a
        return tau if 0.0 < tau <= span else -1.0
    disc = b * b - 4.0 * a * g0
    if disc < 0.0:
        return -1.0
    r = math.sqrt(disc)
    big = -0.5 * (b - r if b < 0.0 else b + r)  # |big| = (|b| + r)/2, no cancellation
    x1 = big / a
    x2 = g0 / big if big != 0.0 else x1
    best = -1.0
    for tau in (x1, x2):
        if 0.0 <= tau <= span and (best < 0.0 or tau < best):
            best = tau
    return best


@kernel_function
def locate_zero_speed(
    tau0: float, phi0: float, w0: float, h: float, s: float, w1: float, m, prof
) -> tuple[float, float]:
    """Where a slip step from ``tau0`` carries ``w`` through zero.

    ``s*w0 >= 0`` at the start and ``s*w1 <= 0`` after the full step ``h``. The crossing is
    found by safeguarded Newton iteration on the RK4 step length, so it is as accurate as the
    step itself (the exact path's alone: its steps use the ``serial`` exp).

    Returns
    -------
    (delay, phi)
        Seconds after ``tau0`` at which ``w = 0`` [s], and the twist there [rad].
    """
    if s * w1 == 0.0:
        return h, rk4_step(tau0, phi0, w0, h, s, m, prof, True)[0]
    lo = 0.0
    hi = 1.0
    g_lo = s * w0
    theta = g_lo / (g_lo - s * w1)
    phi = phi0
    for _ in range(60):
        phi, w = rk4_step(tau0, phi0, w0, theta * h, s, m, prof, True)
        g = s * w
        if g > 0.0:
            lo = theta
        else:
            hi = theta
        if abs(g) <= 1e-13 or hi - lo <= 1e-16:
            break
        tau = tau0 + theta * h
        Omega = drive_at(prof.Omega, prof.dOmega, tau)
        slope = s * h * slip_acceleration(tau, Omega, phi, w, s, m, prof, True)
        new = theta - g / slope if slope != 0.0 else -1.0
        if not lo < new < hi:
            new = 0.5 * (lo + hi)
        theta = new
    return theta * h, phi

"""The slip equations and one classical Runge-Kutta step (MODEL.md sections 1, 2 and 5).

In slip the state is the twist ``phi = Omega*t - theta_b`` [rad] and the bit speed ``w`` [rad/s]:

    d(phi)/dt = Omega - w
    J_b dw/dt = T_eb - T_fb
    T_eb      = c*(Omega - w) + k*phi - c_b*w
    T_fb      = s * (T_cb + (T_sb - T_cb) * exp(-gamma_b * s * w))

with the slip direction ``s = sign(w)`` frozen for the step, so that a stage that overshoots
zero sees the smooth continuation of the decaying slip torque, not a kink.

``m`` holds the sample's constants ``(J_b, c, c_b, k, gamma_b, Omega)``; ``prof`` holds the rock
profile on the current interval, ``(T_cb, dT_cb/dt, T_sb, dT_sb/dt)`` at its start ``tau = 0``.
"""

from __future__ import annotations

import math

from ._jit import kernel_function


@kernel_function
def slip_acceleration(tau: float, phi: float, w: float, s: float, m, prof) -> float:
    """``dw/dt`` in slip [rad/s^2], ``tau`` seconds after the interval's start."""
    J_b, c, c_b, k, gamma_b, Omega = m
    T_cb = prof[0] + prof[1] * tau
    T_sb = prof[2] + prof[3] * tau
    T_eb = c * (Omega - w) + k * phi - c_b * w
    T_fb = s * (T_cb + (T_sb - T_cb) * math.exp(-gamma_b * s * w))
    return (T_eb - T_fb) / J_b


@kernel_function
def rk4_step(tau: float, phi: float, w: float, h: float, s: float, m, prof) -> tuple[float, float]:
    """Advance ``(phi, w)`` in slip from ``tau`` by ``h`` seconds with classical RK4."""
    Omega = m[5]
    half = 0.5 * h
    a1 = slip_acceleration(tau, phi, w, s, m, prof)
    p1 = Omega - w
    w2 = w + half * a1
    a2 = slip_acceleration(tau + half, phi + half * p1, w2, s, m, prof)
    p2 = Omega - w2
    w3 = w + half * a2
    a3 = slip_acceleration(tau + half, phi + half * p2, w3, s, m, prof)
    p3 = Omega - w3
    w4 = w + h * a3
    a4 = slip_acceleration(tau + h, phi + h * p3, w4, s, m, prof)
    p4 = Omega - w4
    sixth = h / 6.0
    return (
        phi + sixth * (p1 + 2.0 * p2 + 2.0 * p3 + p4),
        w + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
    )

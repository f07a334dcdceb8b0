"""The speed of light for drillmc's method on this machine.

drillmc's own RK4 slip equations (:mod:`drillmc.rk4`: the same acceleration and stage functions,
the same vectorisable ``exp``) over the same samples at the same step, with no events, no
branches, no output and the upper layer's torques throughout: samples are SIMD lanes and each RK4
stage is computed across all lanes before the next. No correct kernel of this method can beat it
by much; drillmc's kernel is measured against it per sample-step. It is compiled with the kernel's
own numba options (fused multiply-adds included).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from drillmc._jit import OPTIONS
from drillmc.rk4 import combine, slip_acceleration, stage2, stage3, stage4

LANES = 64


@njit(parallel=True, **OPTIONS)
def speed_of_light(P: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """Advance every row of ``P`` (drillmc's column order) ``n_steps`` RK4 steps in slip."""
    n = P.shape[0]
    w_end = np.empty(n)
    for g in prange((n + LANES - 1) // LANES):
        lo = g * LANES
        nl = min(LANES, n - lo)
        inv_J_b = 1.0 / P[lo : lo + nl, 0]
        c, c_b, k = P[lo : lo + nl, 1].copy(), P[lo : lo + nl, 2].copy(), P[lo : lo + nl, 3].copy()
        gamma_b, Omega = P[lo : lo + nl, 5].copy(), P[lo : lo + nl, 6].copy()
        T_cb, T_sb = P[lo : lo + nl, 7].copy(), P[lo : lo + nl, 9].copy()
        phi = (T_cb + c_b * Omega) / k  # the slip equilibrium twist, at w = Omega
        w = Omega.copy()
        a1, a2, a3, a4 = np.empty(nl), np.empty(nl), np.empty(nl), np.empty(nl)
        half = 0.5 * dt
        for _ in range(n_steps):
            for j in range(nl):
                m = (inv_J_b[j], c[j], c_b[j], k[j], gamma_b[j], Omega[j])
                a1[j] = slip_acceleration(0.0, phi[j], w[j], 1.0, m, (T_cb[j], 0.0, T_sb[j], 0.0))
            for j in range(nl):
                m = (inv_J_b[j], c[j], c_b[j], k[j], gamma_b[j], Omega[j])
                p2, w2 = stage2(phi[j], w[j], dt, Omega[j], a1[j])
                a2[j] = slip_acceleration(half, p2, w2, 1.0, m, (T_cb[j], 0.0, T_sb[j], 0.0))
            for j in range(nl):
                m = (inv_J_b[j], c[j], c_b[j], k[j], gamma_b[j], Omega[j])
                p3, w3 = stage3(phi[j], w[j], dt, Omega[j], a1[j], a2[j])
                a3[j] = slip_acceleration(half, p3, w3, 1.0, m, (T_cb[j], 0.0, T_sb[j], 0.0))
            for j in range(nl):
                m = (inv_J_b[j], c[j], c_b[j], k[j], gamma_b[j], Omega[j])
                p4, w4 = stage4(phi[j], w[j], dt, Omega[j], a2[j], a3[j])
                a4[j] = slip_acceleration(dt, p4, w4, 1.0, m, (T_cb[j], 0.0, T_sb[j], 0.0))
            for j in range(nl):
                phi[j], w[j] = combine(phi[j], w[j], dt, Omega[j], a1[j], a2[j], a3[j], a4[j])
        w_end[lo : lo + nl] = w
    return w_end

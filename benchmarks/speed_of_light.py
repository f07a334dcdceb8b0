"""The speed of light for drillmc's method on this machine.

The same RK4 slip equations (MODEL.md sections 1-2, slip direction fixed, the upper layer's
torques) over the same samples, at the same step, with no events, no branches and no output:
samples are SIMD lanes and each RK4 stage is computed across all lanes before the next. It uses
drillmc's vectorisable ``exp`` (with libm's, the floor would be three times lower and flatter the
package). No correct kernel of this method can beat it by much; drillmc's kernel is measured
against it per sample-step.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from drillmc.fastexp import exp

LANES = 64


@njit(inline="always", error_model="numpy")
def _acceleration(phi, w, inv_J_b, c, c_b, k, gamma_b, Omega, T_cb, T_sb):
    T_eb = c * (Omega - w) + k * phi - c_b * w
    T_fb = T_cb + (T_sb - T_cb) * exp(-gamma_b * w)
    return (T_eb - T_fb) * inv_J_b


@njit(parallel=True, error_model="numpy", cache=True)
def speed_of_light(P: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """Advance every row of ``P`` (drillmc's column order) ``n_steps`` RK4 steps in slip."""
    n = P.shape[0]
    w_end = np.empty(n)
    for g in prange((n + LANES - 1) // LANES):
        lo = g * LANES
        nl = min(LANES, n - lo)
        inv_J_b = 1.0 / P[lo : lo + nl, 0]
        c = P[lo : lo + nl, 1].copy()
        c_b = P[lo : lo + nl, 2].copy()
        k = P[lo : lo + nl, 3].copy()
        gamma_b = P[lo : lo + nl, 5].copy()
        Omega = P[lo : lo + nl, 6].copy()
        T_cb = P[lo : lo + nl, 7].copy()
        T_sb = P[lo : lo + nl, 9].copy()
        phi = (T_cb + c_b * Omega) / k  # the slip equilibrium twist, w = Omega
        w = Omega.copy()
        a1 = np.empty(nl)
        a2 = np.empty(nl)
        a3 = np.empty(nl)
        a4 = np.empty(nl)
        h = dt
        half = 0.5 * dt
        sixth = dt / 6.0
        for _ in range(n_steps):
            for j in range(nl):
                a1[j] = _acceleration(phi[j], w[j], inv_J_b[j], c[j], c_b[j], k[j], gamma_b[j],
                                      Omega[j], T_cb[j], T_sb[j])  # fmt: skip
            for j in range(nl):
                a2[j] = _acceleration(phi[j] + half * (Omega[j] - w[j]), w[j] + half * a1[j],
                                      inv_J_b[j], c[j], c_b[j], k[j], gamma_b[j], Omega[j],
                                      T_cb[j], T_sb[j])  # fmt: skip
            for j in range(nl):
                w2 = w[j] + half * a1[j]
                a3[j] = _acceleration(phi[j] + half * (Omega[j] - w2), w[j] + half * a2[j],
                                      inv_J_b[j], c[j], c_b[j], k[j], gamma_b[j], Omega[j],
                                      T_cb[j], T_sb[j])  # fmt: skip
            for j in range(nl):
                w3 = w[j] + half * a2[j]
                a4[j] = _acceleration(phi[j] + h * (Omega[j] - w3), w[j] + h * a3[j],
                                      inv_J_b[j], c[j], c_b[j], k[j], gamma_b[j], Omega[j],
                                      T_cb[j], T_sb[j])  # fmt: skip
            for j in range(nl):
                w2 = w[j] + half * a1[j]
                w3 = w[j] + half * a2[j]
                w4 = w[j] + h * a3[j]
                phi[j] += sixth * ((Omega[j] - w[j]) + 2.0 * (Omega[j] - w2)
                                   + 2.0 * (Omega[j] - w3) + (Omega[j] - w4))  # fmt: skip
                w[j] += sixth * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j])
        w_end[lo : lo + nl] = w
    return w_end

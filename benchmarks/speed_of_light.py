"""The speed of light for drillmc's method on this machine.

drillmc's own RK4 slip equations (:mod:`drillmc.kernel.rk4`: the same acceleration and stage
functions on the same named tuples, the same vectorisable ``exp``) over the same samples at the
same step, with no events, no branches, no output and the upper layer's torques throughout:
samples are SIMD lanes and each RK4 stage is computed across all lanes before the next. No
correct kernel of this method can beat it by much; drillmc's kernel is measured against it per
sample-step. It is compiled with the kernel's own numba options (fused multiply-adds included).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from drillmc.kernel._jit import OPTIONS, cached
from drillmc.kernel.layout import C_B, GAMMA_B, J_B, OMEGA, T_CB1, T_SB1, C, K
from drillmc.kernel.profile import Profile
from drillmc.kernel.rk4 import Constants, combine, slip_acceleration, stage2, stage3, stage4

LANES = 64


@njit(inline="always", **OPTIONS)
def _at(lanes: Constants, j: int) -> Constants:
    """Lane ``j``'s constants, from every lane's (a :class:`Constants` of arrays)."""
    return Constants(
        inv_J_b=lanes.inv_J_b[j],
        c=lanes.c[j],
        c_b=lanes.c_b[j],
        k=lanes.k[j],
        gamma_b=lanes.gamma_b[j],
    )


@njit(inline="always", **OPTIONS)
def _upper(T_cb: np.ndarray, T_sb: np.ndarray, Omega: np.ndarray, j: int) -> Profile:
    """Lane ``j``'s profile: the upper layer's torques and the top speed, constant."""
    return Profile(T_cb=T_cb[j], dT_cb=0.0, T_sb=T_sb[j], dT_sb=0.0, Omega=Omega[j], dOmega=None)


@cached
@njit(parallel=True, **OPTIONS)
def speed_of_light(P: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """Advance every row of ``P`` (drillmc's column order) ``n_steps`` RK4 steps in slip."""
    n = P.shape[0]
    w_end = np.empty(n)
    for g in prange((n + LANES - 1) // LANES):
        lo = g * LANES
        nl = min(LANES, n - lo)
        rows = P[lo : lo + nl]
        lanes = Constants(
            inv_J_b=1.0 / rows[:, J_B],
            c=rows[:, C].copy(),
            c_b=rows[:, C_B].copy(),
            k=rows[:, K].copy(),
            gamma_b=rows[:, GAMMA_B].copy(),
        )
        Omega = rows[:, OMEGA].copy()
        T_cb, T_sb = rows[:, T_CB1].copy(), rows[:, T_SB1].copy()
        phi = (T_cb + lanes.c_b * Omega) / lanes.k  # the slip equilibrium twist, at w = Omega
        w = Omega.copy()
        a1, a2, a3, a4 = np.empty(nl), np.empty(nl), np.empty(nl), np.empty(nl)
        half = 0.5 * dt
        for _ in range(n_steps):
            for j in range(nl):
                m, prof = _at(lanes, j), _upper(T_cb, T_sb, Omega, j)
                a1[j] = slip_acceleration(0.0, Omega[j], phi[j], w[j], 1.0, m, prof)
            for j in range(nl):
                m, prof = _at(lanes, j), _upper(T_cb, T_sb, Omega, j)
                p2, w2 = stage2(phi[j], w[j], dt, Omega[j], a1[j])
                a2[j] = slip_acceleration(half, Omega[j], p2, w2, 1.0, m, prof)
            for j in range(nl):
                m, prof = _at(lanes, j), _upper(T_cb, T_sb, Omega, j)
                p3, w3 = stage3(phi[j], w[j], dt, Omega[j], a1[j], a2[j])
                a3[j] = slip_acceleration(half, Omega[j], p3, w3, 1.0, m, prof)
            for j in range(nl):
                m, prof = _at(lanes, j), _upper(T_cb, T_sb, Omega, j)
                p4, w4 = stage4(phi[j], w[j], dt, Omega[j], a2[j], a3[j])
                a4[j] = slip_acceleration(dt, Omega[j], p4, w4, 1.0, m, prof)
            for j in range(nl):
                phi[j], w[j] = combine(
                    phi[j], w[j], dt, Omega[j], Omega[j], Omega[j], a1[j], a2[j], a3[j], a4[j]
                )
        w_end[lo : lo + nl] = w
    return w_end

"""The speed of light for a chain model (issues 20, 31): plain RK4 of the same chain.

The chain kernel's own equations over the same samples at the same step, in slip throughout: no
events, no mode, no breakpoint, no refinement and no output, the upper layer's torques.

- :func:`speed_of_light`: each sample integrated on its own (:func:`drillmc.kernel.chain_rates.
  rk4`, a chain's state a vector), as the exact path integrates it;
- :func:`lane_speed_of_light`: groups of samples as SIMD lanes (:func:`drillmc.kernel.
  chain_rates.lane_rk4`, one stage at a time across the lanes), as the fast path integrates
  them, in groups of the kernel's size. The chain kernel is measured against it per
  sample-step (issue 31 asks for at least half of it).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from drillmc.kernel._jit import OPTIONS, cached
from drillmc.kernel.chain import CHAIN_LANES
from drillmc.kernel.chain_rates import (
    N_PROFILE_ROWS,
    N_WORK_ROWS,
    R_OMEGA,
    R_T_CB,
    R_T_SB,
    TRIAL,
    Y,
    lane_rk4,
    rk4,
    string_rows,
)
from drillmc.kernel.physics import top_reference
from drillmc.kernel.profile import Profile


@cached
@njit(parallel=True, **OPTIONS)
def speed_of_light(P, n, n_y, cols, rock, law, top, dt, n_steps):
    """Advance every row of ``P`` (the model's columns) ``n_steps`` RK4 steps in slip, from
    every inertia at the reference speed; returns each sample's final bit speed."""
    w_end = np.empty(P.shape[0])
    for j in prange(P.shape[0]):
        p = P[j]
        G = np.empty((5, n))
        string_rows(p, cols, n, G)
        W = np.zeros((N_WORK_ROWS, n_y + 1))  # the kernel's: the last column a mode's
        Omega = top_reference(top, p)
        for i in range(n, 2 * n):
            W[Y, i] = Omega if Omega > 0.0 else 1.0
        prof = Profile(
            T_cb=p[rock.A1], dT_cb=0.0, T_sb=p[rock.B1], dT_sb=0.0, Omega=Omega, dOmega=None
        )
        c_b = p[rock.c_b]
        for _ in range(n_steps):
            rk4(Y, dt, TRIAL, W, n, 1.0, False, G, c_b, law, top, p, prof)
            for i in range(n_y):
                W[Y, i] = W[TRIAL, i]
        w_end[j] = W[Y, 2 * n - 1]
    return w_end


@cached
@njit(parallel=True, **OPTIONS)
def lane_speed_of_light(P, n, n_y, cols, rock, law, top, dt, n_steps):
    """:func:`speed_of_light` with the samples as lanes, :data:`drillmc.kernel.chain.
    CHAIN_LANES` a group: the same steps, the same final bit speeds bit for bit."""
    w_end = np.empty(P.shape[0])
    for g in prange((P.shape[0] + CHAIN_LANES - 1) // CHAIN_LANES):
        lo = g * CHAIN_LANES
        hi = min(lo + CHAIN_LANES, P.shape[0])
        nl = hi - lo
        Pg = P[lo:hi]
        W = np.zeros((N_WORK_ROWS, n_y + 1, nl))
        G = np.empty((5, n, nl))
        R = np.zeros((N_PROFILE_ROWS, nl))
        s, stuck, c_b = np.ones(nl), np.zeros(nl, dtype=np.bool_), np.empty(nl)
        for j in range(nl):
            p = Pg[j]
            Gj = np.empty((5, n))
            string_rows(p, cols, n, Gj)
            for r in range(5):
                for i in range(n):
                    G[r, i, j] = Gj[r, i]
            Omega = top_reference(top, p)
            for i in range(n, 2 * n):
                W[Y, i, j] = Omega if Omega > 0.0 else 1.0
            R[R_T_CB, j], R[R_T_SB, j], R[R_OMEGA, j] = p[rock.A1], p[rock.B1], Omega
            c_b[j] = p[rock.c_b]
        for _ in range(n_steps):
            lane_rk4(dt, W, n, s, stuck, G, c_b, law, top, Pg, None, R)
            for i in range(n_y):
                for j in range(nl):
                    W[Y, i, j] = W[TRIAL, i, j]
        for j in range(nl):
            w_end[lo + j] = W[Y, 2 * n - 1, j]
    return w_end

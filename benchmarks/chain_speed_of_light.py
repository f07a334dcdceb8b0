"""The speed of light for a chain model (issue 20): plain RK4 of the same chain.

The chain kernel's own equations (:func:`drillmc.kernel.chain.rk4`: the same stage arithmetic,
law and top, on the same arrays) over the same samples at the same step, in slip throughout: no
events, no mode, no breakpoint, no refinement and no output, the upper layer's torques. Each
sample is integrated on its own, as the kernel integrates it (a chain's state is a vector); the
chain kernel is measured against it per sample-step.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from drillmc.kernel._jit import OPTIONS, cached
from drillmc.kernel.chain import N_WORK_ROWS, TRIAL, Y, rk4, string_rows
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
        G = string_rows(p, cols, n)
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

"""The chain's equations and its RK4 step (docs/spec.md section 7): for one sample, as the
exact path takes them (:mod:`drillmc.kernel.chain`), and across a group of samples as SIMD lanes,
as the fast path takes them (:mod:`drillmc.kernel.chain_lanes`).

The lane versions compute, lane by lane, exactly what the one-sample versions compute, in the
same order of operations (no contraction: :mod:`drillmc.kernel._jit`), so that a sample's result
is the same bit for bit whichever path took a step and whatever its group. A lane array holds a
quantity's rows with the lane last, ``W[row, column, lane]``, so that the loops over lanes, the
innermost, vectorise; the law's and the top's functions stay functions of one sample's floats,
which the loops over lanes call.
"""

from __future__ import annotations

from ._jit import kernel_function
from .physics import (
    lane_row,
    law_torque,
    top_mode_in,
    top_mode_lane,
    top_rates,
    top_speed,
    top_state,
    top_state_lane,
    top_store,
    top_store_lane,
    top_string,
)
from .top_drive import drive_at, drive_rate, slope_field

# Rows of a sample's string array ``G`` (one column per inertia or spring, top to bottom):
# 1/J_i [1/(kg m2)], k_i [N m/rad], c_i [N m s/rad], local damping d_i [N m s/rad], and the spring
# torques S_i [N m] as scratch.
INV_J, STIFFNESS, DAMPING, LOCAL, SPRING = range(5)
# Rows of a sample's work array ``W`` (one column per state row): the state y, RK4's four
# stages, a stage point and a trial step.
Y, K1, K2, K3, K4, MID, TRIAL = range(7)
N_WORK_ROWS = 7


@kernel_function
def string_rows(p, cols, n, G):
    """Fill the sample's string array ``G`` ``(5, N)`` (rows :data:`INV_J` ... :data:`SPRING`)
    from its parameter row ``p`` and the columns ``cols`` of its ``J_i``, ``k_i``, ``c_i``,
    ``d_i``."""
    for i in range(n):
        G[INV_J, i] = 1.0 / p[cols[0, i]]
        G[STIFFNESS, i] = p[cols[1, i]]
        G[DAMPING, i] = p[cols[2, i]]
        G[LOCAL, i] = p[cols[3, i]] if cols[3, i] >= 0 else 0.0
        G[SPRING, i] = 0.0


@kernel_function
def rates(tau, W, src, dst, n, s, stuck, G, c_b, law, top, p, prof):
    """``dy/dt`` of the chain at the state ``W[src]``, ``tau`` seconds into the interval of
    ``prof``, into ``W[dst]`` (docs/spec.md section 7):

        d(phi_i)/dt = w_(i-1) - w_i
        J_i dw_i/dt = S_i - S_(i+1) - d_i w_i,      S_i = c_i (w_(i-1) - w_i) + k_i phi_i
        J_N dw_N/dt = T_eb - T_fb,  T_eb = S_N - c_b w_N,  T_fb = s T_b(s w_N)   (slip)
        dw_N/dt = 0                                                            (stick)

    and the top's rows (in the top's mode, :func:`top_mode_in`); ``s`` is the slip direction,
    frozen for the step."""
    ref = drive_at(prof.Omega, prof.dOmega, tau)
    x = top_state(top, W, src, n)
    w_above = top_speed(top, p, x, ref)
    for i in range(n):
        w = W[src, n + i]
        W[dst, i] = w_above - w
        G[SPRING, i] = G[DAMPING, i] * (w_above - w) + G[STIFFNESS, i] * W[src, i]
        w_above = w
    for i in range(n - 1):
        W[dst, n + i] = (G[SPRING, i] - G[SPRING, i + 1] - G[LOCAL, i] * W[src, n + i]
                         ) * G[INV_J, i]  # fmt: skip
    bit = 2 * n - 1
    if stuck:
        W[dst, bit] = 0.0  # stick: the bit's row leaves the system
    else:
        w_b = W[src, bit]
        A = prof.T_cb + prof.dT_cb * tau
        B = prof.T_sb + prof.dT_sb * tau
        T_fb = s * law_torque(law, p, s * w_b, A, B)
        W[dst, bit] = (G[SPRING, n - 1] - (c_b + G[LOCAL, n - 1]) * w_b - T_fb) * G[INV_J, n - 1]
    dS = G[STIFFNESS, 0] * W[dst, 0] - G[DAMPING, 0] * W[dst, n]  # S_1's rate but c_1 dw_0
    S = top_string(top, G[SPRING, 0], dS, G[DAMPING, 0])
    top_store(top, W, dst, n, top_rates(top, p, x, ref, drive_rate(prof.dOmega), S,
                                        top_mode_in(top, W, src)))  # fmt: skip


@kernel_function
def rk4(src, h, dst, W, n, s, stuck, G, c_b, law, top, p, prof):
    """One classical RK4 step of the chain from ``W[src]`` at ``tau = 0`` of ``prof`` by ``h``
    seconds into ``W[dst]`` (the stages in :data:`K1` ... :data:`MID`)."""
    n_y = W.shape[1]
    half = 0.5 * h
    rates(0.0, W, src, K1, n, s, stuck, G, c_b, law, top, p, prof)
    for i in range(n_y):
        W[MID, i] = W[src, i] + half * W[K1, i]
    rates(half, W, MID, K2, n, s, stuck, G, c_b, law, top, p, prof)
    for i in range(n_y):
        W[MID, i] = W[src, i] + half * W[K2, i]
    rates(half, W, MID, K3, n, s, stuck, G, c_b, law, top, p, prof)
    for i in range(n_y):
        W[MID, i] = W[src, i] + h * W[K3, i]
    rates(h, W, MID, K4, n, s, stuck, G, c_b, law, top, p, prof)
    sixth = h / 6.0
    for i in range(n_y):
        W[dst, i] = W[src, i] + sixth * (W[K1, i] + 2.0 * W[K2, i] + 2.0 * W[K3, i] + W[K4, i])


@kernel_function
def bit_string_torque(W, row, n, top, p, ref, G):
    """The torque the string applies to the bit at the state ``W[row]`` [N m], ``S_N = c_N
    (w_(N-1) - w_N) + k_N phi_N`` (``T_eb`` of a stuck bit)."""
    w_above = W[row, 2 * n - 2] if n > 1 else top_speed(top, p, top_state(top, W, row, n), ref)
    return G[DAMPING, n - 1] * (w_above - W[row, 2 * n - 1]) + G[STIFFNESS, n - 1] * W[row, n - 1]


@kernel_function
def top_spring_torque(W, row, n, top, p, ref, G):
    """The torque the string takes from the top at the state ``W[row]`` [N m], ``S_1 = c_1
    (w_0 - w_1) + k_1 phi_1``."""
    w_0 = top_speed(top, p, top_state(top, W, row, n), ref)
    return G[DAMPING, 0] * (w_0 - W[row, n]) + G[STIFFNESS, 0] * W[row, 0]


# Rows of a group's lane profile ``R[row, lane]``: each lane's :class:`~drillmc.kernel.profile.
# Profile` on the step (the friction torques and their slopes, the drive's speed and slope), and
# a row of scratch (the speed above an inertia).
R_T_CB, R_DT_CB, R_T_SB, R_DT_SB, R_OMEGA, R_DOMEGA, R_ABOVE = range(7)
N_PROFILE_ROWS = 7


@kernel_function
def lane_rates(tau, W, src, dst, n, s, stuck, G, c_b, law, top, P, drive, R):
    """:func:`rates` across lanes: ``dy/dt`` of every lane at ``W[src]`` into ``W[dst]``, ``tau``
    seconds into each lane's profile ``R``; ``s``, ``stuck`` and ``c_b`` one value a lane, ``G``
    the lanes' string arrays ``(5, N, lanes)`` and ``P`` their parameter rows."""
    nl = W.shape[2]
    for j in range(nl):
        ref = drive_at(R[R_OMEGA, j], slope_field(drive, R[R_DOMEGA, j]), tau)
        R[R_ABOVE, j] = top_speed(top, lane_row(P, j), top_state_lane(top, W, src, n, j), ref)
    for i in range(n):
        for j in range(nl):
            w = W[src, n + i, j]
            w_above = R[R_ABOVE, j]
            W[dst, i, j] = w_above - w
            G[SPRING, i, j] = G[DAMPING, i, j] * (w_above - w) + G[STIFFNESS, i, j] * W[src, i, j]
            R[R_ABOVE, j] = w
    for i in range(n - 1):
        for j in range(nl):
            W[dst, n + i, j] = (G[SPRING, i, j] - G[SPRING, i + 1, j]
                                - G[LOCAL, i, j] * W[src, n + i, j]) * G[INV_J, i, j]  # fmt: skip
    bit = 2 * n - 1
    for j in range(nl):
        w_b = W[src, bit, j]
        A = R[R_T_CB, j] + R[R_DT_CB, j] * tau
        B = R[R_T_SB, j] + R[R_DT_SB, j] * tau
        T_fb = s[j] * law_torque(law, lane_row(P, j), s[j] * w_b, A, B)
        slip = (G[SPRING, n - 1, j] - (c_b[j] + G[LOCAL, n - 1, j]) * w_b - T_fb
                ) * G[INV_J, n - 1, j]  # fmt: skip
        W[dst, bit, j] = 0.0 if stuck[j] else slip  # stick: the bit's row leaves the system
    for j in range(nl):
        dOmega = slope_field(drive, R[R_DOMEGA, j])
        ref = drive_at(R[R_OMEGA, j], dOmega, tau)
        dS = G[STIFFNESS, 0, j] * W[dst, 0, j] - G[DAMPING, 0, j] * W[dst, n, j]
        S = top_string(top, G[SPRING, 0, j], dS, G[DAMPING, 0, j])
        x = top_state_lane(top, W, src, n, j)
        dx = top_rates(top, lane_row(P, j), x, ref, drive_rate(dOmega), S,
                       top_mode_lane(top, W, src, j))  # fmt: skip
        top_store_lane(top, W, dst, n, j, dx)


@kernel_function
def lane_rk4(h, W, n, s, stuck, G, c_b, law, top, P, drive, R):
    """:func:`rk4` across lanes: one classical RK4 step of every lane from ``W[Y]`` by ``h``
    seconds into ``W[TRIAL]``."""
    n_y, nl = W.shape[1], W.shape[2]
    half = 0.5 * h
    lane_rates(0.0, W, Y, K1, n, s, stuck, G, c_b, law, top, P, drive, R)
    for i in range(n_y):
        for j in range(nl):
            W[MID, i, j] = W[Y, i, j] + half * W[K1, i, j]
    lane_rates(half, W, MID, K2, n, s, stuck, G, c_b, law, top, P, drive, R)
    for i in range(n_y):
        for j in range(nl):
            W[MID, i, j] = W[Y, i, j] + half * W[K2, i, j]
    lane_rates(half, W, MID, K3, n, s, stuck, G, c_b, law, top, P, drive, R)
    for i in range(n_y):
        for j in range(nl):
            W[MID, i, j] = W[Y, i, j] + h * W[K3, i, j]
    lane_rates(h, W, MID, K4, n, s, stuck, G, c_b, law, top, P, drive, R)
    sixth = h / 6.0
    for i in range(n_y):
        for j in range(nl):
            W[TRIAL, i, j] = W[Y, i, j] + sixth * (W[K1, i, j] + 2.0 * W[K2, i, j]
                                                   + 2.0 * W[K3, i, j] + W[K4, i, j])  # fmt: skip

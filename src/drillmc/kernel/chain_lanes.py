"""The chain's fast path: a group of samples as SIMD lanes, each nominal step one RK4 step
across the lanes, kept for every lane in which no event falls (docs/spec.md section 7).

A group's samples share the time grid. Their state, string, record and constants are lane
arrays (the lane last: ``WL[row, column, lane]``, ``RL[row, lane]``), so that every loop over
lanes, the innermost, vectorises. Each nominal step is one RK4 step across the lanes
(:func:`drillmc.kernel.chain_rates.lane_rk4`), kept for a lane where the exact path
(:func:`drillmc.kernel.chain.advance_sample`) would have taken that one step and nothing else:

- the lane is eligible: not failed, no breakpoint of its rock profile or knot of the drive
  inside the step, not refined near zero speed, a stuck bit that the string's torque does not
  break away at the step's start already, and a top's mode (:class:`drillmc.tops.base.Modes`)
  that the step's start leaves as it is;
- and the step meets no event: a slipping bit keeps its direction, a stuck bit's ``|T_eb|``
  stays within ``T_sb``, neither of the top's switches fires (the exact path's residuals,
  computed the same way).

Every other lane takes the step through the exact path, from the same state. The lane step
computes what the exact path's first RK4 step computes, bit for bit (:mod:`drillmc.kernel.
chain_rates`), and :func:`lane_record` what its record computes, so a sample's result is the same
whichever path took its steps, whatever its group, the thread count or the window.
"""

from __future__ import annotations

import math

from ._jit import kernel_function
from .bookkeeping import SEVERITY_WINDOW_AFTER, accumulate
from .chain_rates import (
    DAMPING,
    K4,
    R_DOMEGA,
    R_DT_CB,
    R_DT_SB,
    R_OMEGA,
    R_T_CB,
    R_T_SB,
    SPRING,
    STIFFNESS,
    TRIAL,
    Y,
    lane_rates,
    lane_rk4,
)
from .karnopp import stick_torque
from .layout import (
    DIRECTION,
    FAILED,
    MAX_MOTOR_AFTER,
    MIN_MOTOR_AFTER,
    N_TOP_AFTER,
    STUCK,
    SUM_TOP_AFTER,
)
from .physics import (
    lane_row,
    law_torque,
    top_mode_lane,
    top_mode_residual,
    top_mode_settle,
    top_motor_torque,
    top_speed,
    top_state_lane,
    top_string,
    top_string_rate,
    top_switches,
)
from .profile import piece, value_at
from .top_drive import (
    drive_at,
    drive_piece,
    drive_rate,
    knot_index,
    next_piece,
    slope_field,
    wob_piece,
)

# Rows of a group's constants ``KL[row, lane]``: each sample's mud damping [N m s/rad], its
# rock transition (the times t1, t2, the jump's, the breakpoints [s]; both layers' quantities,
# the ramps' slopes) and its reference speed [rad/s].
(K_CB, K_T1, K_T2, K_TS, K_BREAK0, K_BREAK1, K_A1, K_A2, K_B1, K_B2, K_SLOPE_A, K_SLOPE_B,
 K_OMEGA) = range(13)  # fmt: skip
N_CONSTANTS = 13
# Rows of a group's scratch ``O[row, lane]``: at an output time, the drive's speed, the layers'
# quantities, the top's speed, the speed above an inertia, the bit's speed and torque, the motor
# torque; in a step, whether the lane's trial left the finite range.
O_REF, O_A, O_B, O_W0, O_ABOVE, O_W, O_T, O_TM, O_BAD = range(9)
N_SCRATCH = 9


@kernel_function
def lane_profile(t, t_target, run, drive, i_drive, KL, R):
    """Every lane's profile on ``[t, t_target]`` into ``R`` (:func:`drillmc.kernel.profile.
    piece`, a measured drive's and WOB's piece); returns until when it holds and whether a
    drive knot lies inside the step (then no lane takes the fast path).

    Off the ramps the rock profile is constant and :func:`~drillmc.kernel.profile.piece` gives
    every step up to the next breakpoint the same value and slope (as the paper model's
    :func:`drillmc.kernel.driver.fast_profile`): the rows are recomputed for a step that ends
    past the earliest of the lanes' next breakpoints, and every step of a measured drive."""
    fresh = math.inf
    knotted = False
    for j in range(R.shape[1]):
        i_d = next_piece(drive, i_drive[j], t)
        Omega, dOmega, t_knot = drive_piece(drive, KL[K_OMEGA, j], i_d, t)
        knotted |= t < t_knot < t_target
        t1, t2, t_s = KL[K_T1, j], KL[K_T2, j], KL[K_TS, j]
        A, dA = piece(t, t_target, KL[K_A1, j], KL[K_A2, j], KL[K_SLOPE_A, j], run.shape, t1, t2,
                      t_s)  # fmt: skip
        B, dB = piece(t, t_target, KL[K_B1, j], KL[K_B2, j], KL[K_SLOPE_B, j], run.shape, t1, t2,
                      t_s)  # fmt: skip
        A, dA = wob_piece(drive, i_d, t, A, dA)  # a measured WOB: linear between knots
        B, dB = wob_piece(drive, i_d, t, B, dB)
        R[R_T_CB, j], R[R_DT_CB, j], R[R_T_SB, j], R[R_DT_SB, j] = A, dA, B, dB
        R[R_OMEGA, j], R[R_DOMEGA, j] = Omega, dOmega
        b0, b1 = KL[K_BREAK0, j], KL[K_BREAK1, j]
        holds = b0 if t_target <= b0 else (math.inf if t >= b1 else t)
        fresh = min(fresh, holds)
    if drive is not None:
        fresh = t
    return fresh, knotted


@kernel_function
def lane_bit_string_torque(W, row, n, top, P, j, ref, G):
    """:func:`drillmc.kernel.chain_rates.bit_string_torque` of lane ``j`` of ``W[row]``: the
    string's torque on the bit ``S_N`` [N m]."""
    if n > 1:
        w_above = W[row, 2 * n - 2, j]
    else:
        w_above = top_speed(top, lane_row(P, j), top_state_lane(top, W, row, n, j), ref)
    return (
        G[DAMPING, n - 1, j] * (w_above - W[row, 2 * n - 1, j])
        + G[STIFFNESS, n - 1, j] * W[row, n - 1, j]
    )


@kernel_function
def lane_string_at(W, row, tau, n, top, P, j, R, G, drive):
    """:func:`drillmc.kernel.chain.string_at` of lane ``j`` of ``W[row]``, ``tau`` seconds into
    its profile ``R``: what the top's mode functions take of the string (for a top that takes
    the string's torque rate, the lanes' rates at ``W[row]`` are in ``W[K4]``)."""
    ref = drive_at(R[R_OMEGA, j], slope_field(drive, R[R_DOMEGA, j]), tau)
    w_0 = top_speed(top, lane_row(P, j), top_state_lane(top, W, row, n, j), ref)
    S_1 = G[DAMPING, 0, j] * (w_0 - W[row, n, j]) + G[STIFFNESS, 0, j] * W[row, 0, j]
    dS = 0.0
    if top_string_rate(top):
        dS = G[STIFFNESS, 0, j] * W[K4, 0, j] - G[DAMPING, 0, j] * W[K4, n, j]
    return top_string(top, S_1, dS, G[DAMPING, 0, j])


@kernel_function
def fast_step(t, t_target, t_fresh, knotted, run, drive, P, law, top, KL, i_drive, WL, GL, RL,
              R, X, stuck, done):  # fmt: skip
    """The fast path over the nominal step ``[t, t_target]``: ``done[j]`` for every lane it
    advanced (its state, record and drive piece updated as the exact path would), the others
    untouched. The profile rows ``R`` hold for steps ending by ``t_fresh`` (``knotted``: a
    drive knot inside the step); returns the count advanced and the new ``t_fresh``,
    ``knotted``."""
    nl = P.shape[0]
    n_y = WL.shape[1]
    n = run.n
    bit = 2 * n - 1
    for j in range(nl):
        done[j] = False
    if not run.vector:
        return 0, t_fresh, knotted
    span = t_target - t
    h = run.dt
    if h >= span * (1.0 - 1e-9):
        h = span
    if h != span:
        return 0, t_fresh, knotted
    if t_target > t_fresh:
        t_fresh, knotted = lane_profile(t, t_target, run, drive, i_drive, KL, R)
    if knotted:
        return 0, t_fresh, knotted
    eligible = 0
    for j in range(nl):
        stuck[j] = RL[STUCK, j] != 0.0
        ok = RL[FAILED, j] == 0.0
        ok &= not (t < KL[K_BREAK0, j] < t_target) and not (t < KL[K_BREAK1, j] < t_target)
        T_eb = lane_bit_string_torque(WL, Y, n, top, P, j, R[R_OMEGA, j], GL)
        # stuck: the string breaks the bit away at the step's start already; slipping: refined
        breaks = abs(T_eb) - R[R_T_SB, j] > 0.0
        refined = run.refine > 1 and abs(WL[Y, bit, j]) < run.refine_speed
        ok &= not (breaks if stuck[j] else refined)
        done[j] = ok
        eligible += ok
    if top_switches(top):
        # a top's mode at the step's start: the lane's own, or the exact path settles it
        if top_string_rate(top):
            lane_rates(0.0, WL, Y, K4, n, RL[DIRECTION], stuck, GL, KL[K_CB], law, top, P, drive,
                       R)  # fmt: skip
        for j in range(nl):
            S = lane_string_at(WL, Y, 0.0, n, top, P, j, R, GL, drive)
            mode = top_mode_lane(top, WL, Y, j)
            x = top_state_lane(top, WL, Y, n, j)
            settled = top_mode_settle(top, lane_row(P, j), x, R[R_OMEGA, j], R[R_DOMEGA, j], S,
                                      mode)  # fmt: skip
            done[j] &= settled == mode
    if eligible == 0:
        return 0, t_fresh, knotted
    lane_rk4(h, WL, n, RL[DIRECTION], stuck, GL, KL[K_CB], law, top, P, drive, R)
    if top_switches(top):
        # neither of the top's switches fires in the step (the exact path's residuals)
        if top_string_rate(top):
            lane_rates(h, WL, TRIAL, K4, n, RL[DIRECTION], stuck, GL, KL[K_CB], law, top, P, drive,
                       R)  # fmt: skip
        for j in range(nl):
            S = lane_string_at(WL, TRIAL, h, n, top, P, j, R, GL, drive)
            dOmega = slope_field(drive, R[R_DOMEGA, j])
            ref = drive_at(R[R_OMEGA, j], dOmega, h)
            x = top_state_lane(top, WL, TRIAL, n, j)
            mode = top_mode_lane(top, WL, TRIAL, j)
            row = lane_row(P, j)
            g_a = top_mode_residual(top, row, x, ref, drive_rate(dOmega), S, mode, 0)
            g_b = top_mode_residual(top, row, x, ref, drive_rate(dOmega), S, mode, 1)
            done[j] &= g_a <= 0.0 and g_b <= 0.0
    for j in range(nl):
        ref = drive_at(R[R_OMEGA, j], slope_field(drive, R[R_DOMEGA, j]), h)
        T_eb = lane_bit_string_torque(WL, TRIAL, n, top, P, j, ref, GL)
        # stick -> stick: T_sb holds |T_eb| over the step
        holds = abs(T_eb) - (R[R_T_SB, j] + R[R_DT_SB, j] * h) <= 0.0
        # slip -> slip: w_N keeps its sign over the step (a law without stick: always)
        keeps = not run.sticks or RL[DIRECTION, j] * WL[TRIAL, bit, j] > 0.0
        done[j] &= holds if stuck[j] else keeps
        X[O_BAD, j] = 0.0
    for i in range(n_y):
        for j in range(nl):
            y = WL[TRIAL, i, j]
            X[O_BAD, j] += 0.0 if math.isfinite(y) else 1.0
            WL[Y, i, j] = y if done[j] else WL[Y, i, j]
    advanced = 0
    for j in range(nl):
        if done[j]:
            RL[FAILED, j] = 1.0 if X[O_BAD, j] != 0.0 else RL[FAILED, j]
            i_drive[j] = next_piece(drive, i_drive[j], t)
            advanced += 1
    return advanced, t_fresh, knotted


@kernel_function
def lane_record(col, t_k, weight, t2_first, run, drive, i_drive, P, law, top, KL, WL, GL, RL, X,
                out, out32):  # fmt: skip
    """Every lane's right-continuous outputs at ``t_k`` into column ``col``, and the summaries'
    running extremes and trapezoidal sums (docs/spec.md section 6;
    :func:`drillmc.kernel.bookkeeping.accumulate`, each lane its own ``t1``, ``t2``;
    ``t2_first`` the group's earliest)."""
    nl = P.shape[0]
    n = run.n
    bit = 2 * n - 1
    shape = run.shape
    for j in range(nl):
        i_drive[j] = knot_index(drive, t_k, i_drive[j])
        t1, t2, t_s = KL[K_T1, j], KL[K_T2, j], KL[K_TS, j]
        X[O_REF, j] = drive_piece(drive, KL[K_OMEGA, j], i_drive[j], t_k)[0]
        A = value_at(t_k, KL[K_A1, j], KL[K_A2, j], KL[K_SLOPE_A, j], shape, t1, t2, t_s)
        B = value_at(t_k, KL[K_B1, j], KL[K_B2, j], KL[K_SLOPE_B, j], shape, t1, t2, t_s)
        X[O_A, j] = wob_piece(drive, i_drive[j], t_k, A, 0.0)[0]  # a measured WOB's
        X[O_B, j] = wob_piece(drive, i_drive[j], t_k, B, 0.0)[0]
        w0 = top_speed(top, lane_row(P, j), top_state_lane(top, WL, Y, n, j), X[O_REF, j])
        X[O_W0, j] = w0
        X[O_ABOVE, j] = w0
    for i in range(n):
        for j in range(nl):
            w = WL[Y, n + i, j]
            GL[SPRING, i, j] = (
                GL[DAMPING, i, j] * (X[O_ABOVE, j] - w) + GL[STIFFNESS, i, j] * WL[Y, i, j]
            )
            X[O_ABOVE, j] = w
    for j in range(nl):
        stuck = RL[STUCK, j] != 0.0
        s = RL[DIRECTION, j]
        A, B = X[O_A, j], X[O_B, j]
        X[O_W, j] = 0.0 if stuck else WL[Y, bit, j]
        slip = s * law_torque(law, lane_row(P, j), s * WL[Y, bit, j], A, B)
        X[O_T, j] = stick_torque(GL[SPRING, n - 1, j], B) if stuck else slip
        x = top_state_lane(top, WL, Y, n, j)
        X[O_TM, j] = top_motor_torque(top, lane_row(P, j), x, X[O_REF, j], GL[SPRING, 0, j],
                                      top_mode_lane(top, WL, Y, j))  # fmt: skip
    if run.single:  # the outputs' dtype (one compile for both)
        lane_store(out32, col, run, X, GL, WL)
    else:
        lane_store(out, col, run, X, GL, WL)
    accumulate(RL, X[O_W], X[O_T], KL[K_T1], KL[K_T2], t_k, weight, t2_first, run.t_end)
    if t_k >= run.t_end - SEVERITY_WINDOW_AFTER:  # the chain's own: the motor torque's swing
        for j in range(nl):
            RL[MAX_MOTOR_AFTER, j] = max(RL[MAX_MOTOR_AFTER, j], X[O_TM, j])
            RL[MIN_MOTOR_AFTER, j] = min(RL[MIN_MOTOR_AFTER, j], X[O_TM, j])
            RL[SUM_TOP_AFTER, j] += X[O_W0, j]
            RL[N_TOP_AFTER, j] += 1.0


@kernel_function
def lane_store(out, col, run, X, GL, WL):
    """Every lane's outputs at column ``col`` into ``out`` (the group's samples of
    :func:`drillmc.kernel.chain.simulate_chain`'s tuple), from :func:`lane_record`'s ``X``."""
    w_out, T_out, Tm_out, S_out, speeds = out
    n = run.n
    nl = X.shape[1]
    for j in range(nl):
        w_out[j, col] = X[O_W, j]
        T_out[j, col] = X[O_T, j]
        Tm_out[j, col] = X[O_TM, j]
        S_out[j, col] = GL[SPRING, n - 1, j]
    if run.all_speeds:
        first = 1 if run.top_inertia else 0
        for j in range(nl):
            if run.top_inertia:
                speeds[j, 0, col] = X[O_W0, j]
            for i in range(n):
                speeds[j, first + i, col] = WL[Y, n + i, j]

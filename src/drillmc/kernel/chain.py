"""The chain driver: strings of N inertias under any top and any bit-rock law (docs/spec.md
sections 7 and 8), every sample of a block over a window of output times.

:func:`simulate_chain` is the chain models' single ``@njit(parallel=True)`` entry point, as
:func:`drillmc.kernel.driver.simulate_block` is the paper model's; it threads over samples, each
integrated on its own (a chain's state is a vector, ``2N`` rows and the top's own).

The state vector ``y``: the twists ``phi_1 .. phi_N`` [rad], the speeds ``w_1 .. w_N`` [rad/s]
(``w_N`` the bit's), then the top's rows (:attr:`drillmc.tops.base.Top.states`: a driven top's
speed ``w_0``, a PI controller's integral). In slip every row moves; in stick the bit's row
leaves the system (``w_N = 0``, ``dw_N/dt = 0``) and the rest moves on, so, unlike the 1-DOF
model, a stick phase is integrated too. Per nominal step:

- the interval ends at the rock profile's breakpoints and the drive's knots, as in the paper
  model's driver (a measured weight on bit, the drive's third row, is linear on it and replaces
  the field law's profile: :func:`drillmc.kernel.top_drive.wob_piece`);
- slip: one RK4 step with the slip direction ``s`` frozen (the law's smooth continuation through
  zero), cut in ``refine`` while ``|w_N| < refine_speed``; if it carries ``w_N`` through zero,
  the instant is located on the step's own RK4 solution (:func:`locate`: RK4 over a fraction of
  the step, root-found in the fraction), so the event is as accurate as the step;
- at the zero-speed instant the bit sticks if ``|T_eb| <= T_sb``, else slips on along ``T_eb``;
- stick: one RK4 step of the reduced system; where ``|T_eb|`` (which now moves with the inertias
  above) passes ``T_sb`` inside it, break-away is located the same way, and the bit slips the
  way ``T_eb`` pulls;
- a top with modes (:class:`drillmc.tops.base.Modes`: a PI controller under a torque limit,
  free, clipped or held at the limit) carries its mode as the sample's state, as the bit its
  stick; a switch whose residual turns positive inside the step is located the same way, and
  the earliest event of the step, the bit's or the top's, is taken: the step restarts there in
  the new mode. A top without modes (or a PI whose every limit is infinite) compiles none of
  this (:mod:`drillmc.kernel.physics`).

A law without a static torque (``field``) never sticks: the run has no events.
Outputs are the right-continuous state on the output grid; the summaries are the paper model's
(:mod:`drillmc.kernel.bookkeeping`, which both drivers share) and the motor torque's swing.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import prange

from ._jit import kernel_entry, kernel_function
from .bookkeeping import (
    MAX_EVENTS_PER_STEP,
    SEVERITY_WINDOW_AFTER,
    accumulate_one,
    finish_lane,
)
from .chain_lanes import (
    K_A1,
    K_A2,
    K_B1,
    K_B2,
    K_BREAK0,
    K_BREAK1,
    K_CB,
    K_OMEGA,
    K_SLOPE_A,
    K_SLOPE_B,
    K_T1,
    K_T2,
    K_TS,
    N_CONSTANTS,
    N_SCRATCH,
    fast_step,
    lane_record,
)
from .chain_rates import (
    DAMPING,
    K4,
    N_PROFILE_ROWS,
    N_WORK_ROWS,
    SPRING,
    STIFFNESS,
    TRIAL,
    Y,
    bit_string_torque,
    rates,
    rk4,
    string_rows,
    top_spring_torque,
)
from .karnopp import stick_torque
from .layout import (
    DIRECTION,
    DRIVE_PIECE,
    EXACT_STEPS,
    FAILED,
    FIRST_STICK_AFTER,
    MAX_MOTOR_AFTER,
    MIN_MOTOR_AFTER,
    N_RECORD,
    N_STICK,
    N_STICK_AFTER,
    N_SUMMARIES,
    N_TOP_AFTER,
    STICK_BEFORE,
    STUCK,
    STUCK_TIME,
    STUCK_TIME_AFTER,
    SUM_TOP_AFTER,
    T_BREAKAWAY,
    T_STICK,
    TOP_MODE,
)
from .physics import (
    law_torque,
    top_mode_in,
    top_mode_residual,
    top_mode_settle,
    top_mode_start,
    top_mode_switch,
    top_motor_torque,
    top_reference,
    top_speed,
    top_state,
    top_string,
    top_string_rate,
    top_switches,
)
from .profile import Profile, breakpoints, jump_time, piece, ramp_slope, value_at
from .top_drive import (
    drive_at,
    drive_piece,
    drive_rate,
    knot_index,
    next_piece,
    slope_field,
    wob_piece,
)

#: The chain's summary columns beyond the paper model's.
S_MOTOR_TORQUE_SWING = N_SUMMARIES
N_CHAIN_SUMMARIES = N_SUMMARIES + 1
#: Event kinds for :func:`locate`: the bit's speed reaching zero; ``|T_eb|`` reaching ``T_sb``;
#: the top's mode switches 0 and 1 (``TOP_SWITCH + which``, :class:`drillmc.tops.base.Modes`).
ZERO_SPEED = 0
BREAKAWAY = 1
TOP_SWITCH = 2
#: Samples a group advances as SIMD lanes (:mod:`drillmc.kernel.chain_lanes`); the groups are
#: threaded.
CHAIN_LANES = 64
#: The fraction of a step returned for "no event in it".
NO_EVENT = 2.0
#: Relative tolerance of an event's residual (its speed [rad/s] or torque [N m]).
EVENT_TOLERANCE = 1e-13


class Rock(NamedTuple):
    """Columns of the parameter matrix: the mud damping at the bit and the rock transition's
    two quantities in each layer (``T_cb``, ``T_sb``; a one-quantity law's twice) and times."""

    c_b: int
    A1: int
    A2: int
    B1: int
    B2: int
    t1: int
    t2: int


@kernel_entry
def simulate_chain(P, run, cols, rock, law, top, drive, state, k0, k1, out, out32, summary):
    """Integrate every row of ``P`` over the output times ``k0 <= k < k1``, samples in
    parallel.

    Parameters
    ----------
    P
        ``(n, n_parameters)`` parameter rows in the model's column order.
    run
        The run's :class:`drillmc.kernel.bookkeeping.Numerics`.
    cols
        ``(4, N)`` int64: the columns of ``J_i``, ``k_i``, ``c_i`` and ``d_i`` (``-1``: none).
    rock, law, top
        The columns of the rock transition (:class:`Rock`), the law's and the top's parameters
        (their ``columns`` tuples: the law and the top are compiled in by their types).
    drive
        The measured reference speed's knots, ``None`` for ``parameters.Omega``.
    state
        ``(n, n_y + N_RECORD)``, carried from one window to the next.
    out, out32
        The outputs, as float64 and as float32 arrays: ``(w_out, T_out, Tm_out, S_out,
        speeds)``, the first four ``(n, >= k1 - k0)`` (bit speed [rad/s], torque on bit, motor
        torque and the string's torque above the bit [N m]), ``speeds`` ``(n, n_inertias, >= k1
        - k0)`` every inertia's speed, top first (``all_speeds``). The run writes the tuple of
        its dtype (``run.single``: ``out32``); the other holds placeholders with no columns
        (:func:`drillmc.kernel.bookkeeping.output_tuples`), so that one compile serves both.
    summary
        ``(n, N_CHAIN_SUMMARIES)``, filled by the run's last window.
    """
    n = P.shape[0]
    size = run.group  # group_size's, for the caller's threads
    for g in prange((n + size - 1) // size):
        lo = g * size
        hi = min(lo + size, n)
        simulate_group(P[lo:hi], run, cols, rock, law, top, drive, state[lo:hi], k0, k1,
                       samples(out, lo, hi), samples(out32, lo, hi), summary[lo:hi])  # fmt: skip


@kernel_function
def samples(out, lo, hi):
    """The outputs ``out`` (:func:`simulate_chain`'s tuple) of samples ``lo:hi``."""
    return out[0][lo:hi], out[1][lo:hi], out[2][lo:hi], out[3][lo:hi], out[4][lo:hi]


@kernel_function
def sample(out, j):
    """The outputs ``out`` (:func:`simulate_chain`'s tuple) of sample ``j``."""
    return out[0][j], out[1][j], out[2][j], out[3][j], out[4][j]


@kernel_function
def simulate_group(P, run, cols, rock, law, top, drive, state, k0, k1, out, out32, summary):
    """One group of samples over a window as lanes (:mod:`drillmc.kernel.chain_lanes`): each
    nominal step through the fast path across lanes where it holds and through the exact path
    (:func:`advance_sample`) for the other lanes; see :func:`simulate_chain` for the
    arguments."""
    nl = P.shape[0]
    n, n_y = run.n, run.n_y
    # The group's lane arrays. A state has one more column, the last: a top's mode
    # (:func:`top_mode_in`), which RK4 carries through every stage unchanged (its rates are never
    # written: 0).
    WL = np.zeros((N_WORK_ROWS, n_y + 1, nl))
    GL = np.empty((5, n, nl))
    RL = np.empty((N_RECORD, nl))
    KL = np.empty((N_CONSTANTS, nl))
    R = np.zeros((N_PROFILE_ROWS, nl))
    X = np.zeros((N_SCRATCH, nl))
    i_drive = np.empty(nl, dtype=np.int64)
    stuck, done = np.zeros(nl, dtype=np.bool_), np.zeros(nl, dtype=np.bool_)
    W, G, rec, k = sample_arrays(n, n_y)  # one sample's, for the exact path
    dt, steps, output_dt = run.dt, run.steps_per_output, run.output_dt
    t = (k0 - 1) * output_dt if k0 > 0 else 0.0
    t2_first = math.inf  # no output before it is in any lane's [t2, t_end]
    for j in range(nl):
        i_drive[j] = start_sample(P[j], run, cols, rock, law, top, drive, state[j], k0, t, W, rec,
                                  G, k)  # fmt: skip
        to_lane(j, W, G, rec, WL, GL, RL)
        for r in range(N_CONSTANTS):
            KL[r, j] = k[r]
        t2_first = min(t2_first, k[K_T2])
    t_fresh, knotted = -math.inf, False
    for kk in range(k0, k1):
        t_k = kk * output_dt
        if kk > 0:
            for ii in range(1, steps + 1):
                t_target = t_k if ii == steps else (kk - 1) * output_dt + ii * dt
                n_fast, t_fresh, knotted = fast_step(t, t_target, t_fresh, knotted, run, drive,
                                                     P, law, top, KL, i_drive, WL, GL, RL, R, X,
                                                     stuck, done)  # fmt: skip
                if n_fast < nl:
                    for j in range(nl):
                        if not done[j]:
                            from_lane(j, WL, GL, RL, KL, W, G, rec, k)
                            rec[EXACT_STEPS, 0] += 1.0
                            i_drive[j] = advance_sample(t, t_target, run, drive, i_drive[j],
                                                        P[j], G, law, top, W, rec, k)  # fmt: skip
                            to_lane(j, W, G, rec, WL, GL, RL)
                t = t_target
        weight = 0.5 if kk == 0 or kk == run.n_times - 1 else 1.0  # the trapezoidal rule's
        lane_record(kk - k0, t_k, weight, t2_first, run, drive, i_drive, P, law, top, KL, WL, GL,
                    RL, X, out, out32)  # fmt: skip
    for j in range(nl):
        from_lane(j, WL, GL, RL, KL, W, G, rec, k)
        end_sample(run, top, i_drive[j], W, rec, k, state[j], k1, summary[j])


@kernel_entry
def simulate_chain_exact(P, run, cols, rock, law, top, drive, state, k0, k1, out, out32, summary):
    """:func:`simulate_chain` with every step through the exact path, one sample at a time:
    the same results bit for bit, for a run of fewer samples than a group of lanes, whose
    kernel compiles in half the time (no lanes to compile; :func:`drillmc.kernel.chain_run.
    chain_entry`)."""
    for j in prange(P.shape[0]):
        simulate_sample(P[j], run, cols, rock, law, top, drive, state[j], k0, k1,
                        sample(out, j), sample(out32, j), summary[j])  # fmt: skip


@kernel_function
def simulate_sample(p, run, cols, rock, law, top, drive, state, k0, k1, out, out32, summary):
    """One sample over a window through the exact path; see :func:`simulate_chain`."""
    W, G, rec, k = sample_arrays(run.n, run.n_y)
    dt, steps, output_dt = run.dt, run.steps_per_output, run.output_dt
    t = (k0 - 1) * output_dt if k0 > 0 else 0.0
    i_drive = start_sample(p, run, cols, rock, law, top, drive, state, k0, t, W, rec, G, k)
    shape, t1, t2, t_s = run.shape, k[K_T1], k[K_T2], k[K_TS]
    for kk in range(k0, k1):
        t_k = kk * output_dt
        if kk > 0:
            for ii in range(1, steps + 1):
                t_target = t_k if ii == steps else (kk - 1) * output_dt + ii * dt
                rec[EXACT_STEPS, 0] += 1.0
                i_drive = advance_sample(t, t_target, run, drive, i_drive, p, G, law, top, W,
                                         rec, k)  # fmt: skip
                t = t_target
        i_drive = knot_index(drive, t_k, i_drive)
        ref = drive_piece(drive, k[K_OMEGA], i_drive, t_k)[0]
        A = wob_piece(drive, i_drive, t_k,
                      value_at(t_k, k[K_A1], k[K_A2], k[K_SLOPE_A], shape, t1, t2, t_s),
                      0.0)[0]  # fmt: skip  # a measured WOB replaces the profile's
        B = wob_piece(drive, i_drive, t_k,
                      value_at(t_k, k[K_B1], k[K_B2], k[K_SLOPE_B], shape, t1, t2, t_s),
                      0.0)[0]  # fmt: skip
        weight = 0.5 if kk == 0 or kk == run.n_times - 1 else 1.0
        record(kk - k0, t_k, weight, run, p, G, law, top, W, rec, ref, A, B, t1, t2, out,
               out32)  # fmt: skip
    end_sample(run, top, i_drive, W, rec, k, state, k1, summary)


@kernel_function
def record(col, t_k, weight, run, p, G, law, top, W, rec, ref, A, B, t1, t2, out, out32):
    """The right-continuous outputs at ``t_k`` into column ``col``, and the summaries' running
    extremes and trapezoidal sums (docs/spec.md section 6;
    :func:`drillmc.kernel.bookkeeping.accumulate_one`)."""
    n = run.n
    bit = 2 * n - 1
    stuck = rec[STUCK, 0] != 0.0
    s = rec[DIRECTION, 0]
    x = top_state(top, W, Y, n)
    w0 = top_speed(top, p, x, ref)
    w_above = w0
    for i in range(n):
        G[SPRING, i] = G[DAMPING, i] * (w_above - W[Y, n + i]) + G[STIFFNESS, i] * W[Y, i]
        w_above = W[Y, n + i]
    w_k = 0.0 if stuck else W[Y, bit]
    if stuck:
        T_k = stick_torque(G[SPRING, n - 1], B)
    else:
        T_k = s * law_torque(law, p, s * W[Y, bit], A, B)
    T_m = top_motor_torque(top, p, x, ref, G[SPRING, 0], top_mode_in(top, W, Y))
    if run.single:  # the outputs' dtype (one compile for both)
        store(out32, col, run, w_k, T_k, T_m, G[SPRING, n - 1], w0, W)
    else:
        store(out, col, run, w_k, T_k, T_m, G[SPRING, n - 1], w0, W)
    accumulate_one(rec, w_k, T_k, t1, t2, t_k, weight, run.t_end)
    if t_k >= run.t_end - SEVERITY_WINDOW_AFTER:  # the chain's own: the motor torque's swing
        rec[MAX_MOTOR_AFTER, 0] = max(rec[MAX_MOTOR_AFTER, 0], T_m)
        rec[MIN_MOTOR_AFTER, 0] = min(rec[MIN_MOTOR_AFTER, 0], T_m)
        rec[SUM_TOP_AFTER, 0] += w0
        rec[N_TOP_AFTER, 0] += 1.0


@kernel_function
def store(out, col, run, w_k, T_k, T_m, S, w0, W):
    """One sample's outputs at column ``col`` into ``out`` (its :func:`sample`): the bit speed
    ``w_k``, the torques ``T_k``, ``T_m``, ``S`` and, with ``all_speeds``, every inertia's speed
    (the top's ``w0`` first if it has one, then the state's)."""
    w_out, T_out, Tm_out, S_out, speeds = out
    w_out[col] = w_k
    T_out[col] = T_k
    Tm_out[col] = T_m
    S_out[col] = S
    if run.all_speeds:
        first = 0
        if run.top_inertia:
            speeds[0, col] = w0
            first = 1
        for i in range(run.n):
            speeds[first + i, col] = W[Y, run.n + i]


@kernel_function
def to_lane(j, W, G, rec, WL, GL, RL):
    """One sample's state, string and record into lane ``j`` of the group's arrays."""
    for i in range(W.shape[1]):
        WL[Y, i, j] = W[Y, i]
    for r in range(G.shape[0]):
        for i in range(G.shape[1]):
            GL[r, i, j] = G[r, i]
    for r in range(rec.shape[0]):
        RL[r, j] = rec[r, 0]


@kernel_function
def from_lane(j, WL, GL, RL, KL, W, G, rec, k):
    """Lane ``j`` of the group's arrays into one sample's (for the exact path)."""
    for i in range(W.shape[1]):
        W[Y, i] = WL[Y, i, j]
    for r in range(G.shape[0]):
        for i in range(G.shape[1]):
            G[r, i] = GL[r, i, j]
    for r in range(rec.shape[0]):
        rec[r, 0] = RL[r, j]
    for r in range(k.shape[0]):
        k[r] = KL[r, j]


@kernel_function
def sample_arrays(n, n_y):
    """One sample's arrays for the exact path: its work array ``W`` (a state has one more
    column, the last: a top's mode, :func:`top_mode_in`, which RK4 carries through every stage
    unchanged), string array ``G``, record ``rec`` (the paper model's record rows, one lane)
    and constants ``k``."""
    W = np.zeros((N_WORK_ROWS, n_y + 1))
    G = np.empty((5, n))
    rec = np.empty((N_RECORD, 1))
    k = np.empty(N_CONSTANTS)
    return W, G, rec, k


@kernel_function
def start_sample(p, run, cols, rock, law, top, drive, state, k0, t, W, rec, G, k):
    """One sample's arrays at the window's start ``t`` from its parameter row ``p`` and carried
    ``state``: its work array ``W``, record ``rec``, string array ``G`` and constants ``k``
    (:data:`drillmc.kernel.chain_lanes.K_CB` ...); returns its drive piece."""
    n, n_y = run.n, run.n_y
    string_rows(p, cols, n, G)
    c_b = p[rock.c_b]
    t1, t2 = p[rock.t1], p[rock.t2]
    t_s = jump_time(run.step_at, t1, t2)
    b0, b1 = breakpoints(run.shape, t1, t2, t_s)
    A1, A2, B1, B2 = p[rock.A1], p[rock.A2], p[rock.B1], p[rock.B2]
    k[K_CB], k[K_T1], k[K_T2], k[K_TS], k[K_BREAK0], k[K_BREAK1] = c_b, t1, t2, t_s, b0, b1
    k[K_A1], k[K_A2], k[K_B1], k[K_B2] = A1, A2, B1, B2
    k[K_SLOPE_A], k[K_SLOPE_B] = ramp_slope(A1, A2, t1, t2), ramp_slope(B1, B2, t1, t2)
    Omega_c = top_reference(top, p)
    k[K_OMEGA] = Omega_c
    for r in range(W.shape[0]):  # loops: a slice assignment compiles numba's shape messages
        for i in range(W.shape[1]):
            W[r, i] = 0.0
    for i in range(n_y):
        W[Y, i] = state[i]
    for r in range(N_RECORD):
        rec[r, 0] = state[n_y + r]
    i_drive = knot_index(drive, t, int(rec[DRIVE_PIECE, 0]))
    if top_switches(top) and k0 == 0:
        Omega, dOmega, _ = drive_piece(drive, Omega_c, i_drive, 0.0)
        A = wob_piece(drive, i_drive, 0.0, A1, 0.0)[0]  # the rock at t = 0
        B = wob_piece(drive, i_drive, 0.0, B1, 0.0)[0]
        prof = Profile(T_cb=A, dT_cb=0.0, T_sb=B, dT_sb=0.0, Omega=Omega,
                       dOmega=slope_field(drive, dOmega))  # fmt: skip
        S = string_at(Y, 0.0, W, n, rec[DIRECTION, 0], rec[STUCK, 0] != 0.0, G, c_b, law, top,
                      p, prof)  # fmt: skip
        rec[TOP_MODE, 0] = top_mode_start(top, p, top_state(top, W, Y, n), Omega, dOmega, S)
    if top_switches(top):
        W[Y, W.shape[1] - 1] = rec[TOP_MODE, 0]  # the mode rides in W's last column
    return i_drive


@kernel_function
def end_sample(run, top, i_drive, W, rec, k, state, k1, summary):
    """One sample's state carried to the next window, and its summaries after the last."""
    n_y = run.n_y
    rec[DRIVE_PIECE, 0] = i_drive
    if top_switches(top):
        rec[TOP_MODE, 0] = W[Y, W.shape[1] - 1]
    for i in range(n_y):
        state[i] = W[Y, i]
    for r in range(N_RECORD):
        state[n_y + r] = rec[r, 0]
    if k1 == run.n_times:
        finish_chain(run, rec, k[K_T2], k[K_OMEGA], summary)


@kernel_function
def event_value(kind, W, row, h, n, s, stuck, G, c_b, law, top, p, prof):
    """The event's residual at the state ``W[row]``, ``h`` seconds into the interval of
    ``prof``: ``s w_N`` (:data:`ZERO_SPEED`), ``|T_eb| - T_sb`` (:data:`BREAKAWAY`) or the
    top's switch residual in its mode (:data:`TOP_SWITCH` + which)."""
    if kind == ZERO_SPEED:
        return s * W[row, 2 * n - 1]
    ref = drive_at(prof.Omega, prof.dOmega, h)
    if kind >= TOP_SWITCH:
        return top_mode_residual(top, p, top_state(top, W, row, n), ref, drive_rate(prof.dOmega),
                                 string_at(row, h, W, n, s, stuck, G, c_b, law, top, p, prof),
                                 top_mode_in(top, W, row),
                                 kind - TOP_SWITCH)  # fmt: skip
    return abs(bit_string_torque(W, row, n, top, p, ref, G)) - (prof.T_sb + prof.dT_sb * h)


@kernel_function
def string_at(row, tau, W, n, s, stuck, G, c_b, law, top, p, prof):
    """What the top's mode functions take of the string at the state ``W[row]``, ``tau``
    seconds into the interval of ``prof`` (:func:`~drillmc.kernel.physics.top_string`): for a
    top that takes the string's torque rate, the chain's rates there are computed (into
    ``W[K4]``, free between steps) for ``dw_1/dt``."""
    ref = drive_at(prof.Omega, prof.dOmega, tau)
    S_1 = top_spring_torque(W, row, n, top, p, ref, G)
    dS = 0.0
    if top_string_rate(top):
        rates(tau, W, row, K4, n, s, stuck, G, c_b, law, top, p, prof)
        dS = G[STIFFNESS, 0] * W[K4, 0] - G[DAMPING, 0] * W[K4, n]
    return top_string(top, S_1, dS, G[DAMPING, 0])


@kernel_function
def locate(kind, h, g0, g1, W, n, s, stuck, G, c_b, law, top, p, prof):
    """The fraction ``theta`` of the step ``h`` (from ``W[Y]`` at ``tau = 0`` of ``prof``) where
    the event's residual (:func:`event_value`), ``g0`` at the start and ``g1`` of the other sign
    after the step, reaches zero on the step's own RK4 solution: RK4 over ``theta h``,
    regula falsi with the Illinois modification (superlinear, bracketed). ``W[TRIAL]`` is left
    holding that solution at the returned fraction."""
    lo, hi = 0.0, 1.0
    g_lo, g_hi = g0, g1
    tolerance = EVENT_TOLERANCE * max(abs(g0), abs(g1), 1.0)
    side = 0
    theta = 1.0
    for _ in range(100):
        theta = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        if not lo < theta < hi:
            theta = 0.5 * (lo + hi)
        rk4(Y, theta * h, TRIAL, W, n, s, stuck, G, c_b, law, top, p, prof)
        g = event_value(kind, W, TRIAL, theta * h, n, s, stuck, G, c_b, law, top, p, prof)
        if abs(g) <= tolerance or hi - lo <= 1e-15:
            break
        if (g > 0.0) == (g_hi > 0.0):
            hi, g_hi = theta, g
            if side == 1:
                g_lo *= 0.5
            side = 1
        else:
            lo, g_lo = theta, g
            if side == -1:
                g_hi *= 0.5
            side = -1
    return theta


@kernel_function
def top_event(h, W, n, s, stuck, G, c_b, law, top, p, prof):
    """The top's first mode switch inside the step ``h`` whose trial is ``W[TRIAL]``:
    ``(theta, which)``, the fraction of the step and the switch; ``(NO_EVENT, -1)`` if none
    fires (``W[TRIAL]`` then untouched; a top without modes: always, at compile time)."""
    if not top_switches(top):
        return NO_EVENT, -1
    g1_a = event_value(TOP_SWITCH, W, TRIAL, h, n, s, stuck, G, c_b, law, top, p, prof)
    g1_b = event_value(TOP_SWITCH + 1, W, TRIAL, h, n, s, stuck, G, c_b, law, top, p, prof)
    theta, which = NO_EVENT, -1
    if g1_a <= 0.0 and g1_b <= 0.0:
        return theta, which
    for k in range(2):  # one call site of the search, however many switches fire
        g1 = g1_a if k == 0 else g1_b
        if g1 > 0.0:
            theta_k = _switch_at(TOP_SWITCH + k, h, g1, W, n, s, stuck, G, c_b, law, top, p,
                                 prof)  # fmt: skip
            if theta_k < theta:
                theta, which = theta_k, k
    return theta, which


@kernel_function
def _switch_at(kind, h, g1, W, n, s, stuck, G, c_b, law, top, p, prof):
    """The fraction of the step where the switch ``kind``, ``g1 > 0`` after it, fires: 0 if its
    residual is not negative at the start already."""
    g0 = event_value(kind, W, Y, 0.0, n, s, stuck, G, c_b, law, top, p, prof)
    if g0 >= 0.0:
        return 0.0
    return locate(kind, h, g0, g1, W, n, s, stuck, G, c_b, law, top, p, prof)


@kernel_function
def _switch_top(t, t_b, span, theta, which, h, W, n, s, stuck, G, c_b, law, top, p, prof):
    """Move the state to the top's switch ``which`` at the fraction ``theta`` of the step ``h``
    from ``t``, into the mode it enters: ``(the time there, whether the state is finite)``."""
    tau = theta * h
    rk4(Y, tau, TRIAL, W, n, s, stuck, G, c_b, law, top, p, prof)
    if not _accept(W):
        return t, False
    ref = drive_at(prof.Omega, prof.dOmega, tau)
    W[Y, W.shape[1] - 1] = top_mode_switch(top, p, top_state(top, W, Y, n), ref,
                                           drive_rate(prof.dOmega),
                                           string_at(Y, tau, W, n, s, stuck, G, c_b, law, top, p,
                                                     prof),
                                           top_mode_in(top, W, Y), which)  # fmt: skip
    return (t_b if (h == span and theta >= 1.0) else t + tau), True


@kernel_function
def advance_sample(t, t_target, run, drive, i_drive, p, G, law, top, W, rec, k):
    """One sample from ``t`` to ``t_target``, through every mode change; returns the drive's
    piece at ``t_target``. ``k`` is the sample's constants (:data:`drillmc.kernel.chain_lanes.
    K_CB` ...)."""
    # One function, over 100 lines: the step loop's state (the time, the mode, the drive's
    # piece, the event's bracket) is a dozen scalars that numba keeps in registers only while
    # they stay local; split into functions, each piece would take and return them all.
    if rec[FAILED, 0] != 0.0:
        return i_drive
    c_b, b0, b1, shape = k[K_CB], k[K_BREAK0], k[K_BREAK1], run.shape
    t1, t2, t_s, Omega_c = k[K_T1], k[K_T2], k[K_TS], k[K_OMEGA]
    A1, A2, B1, B2, slope_A, slope_B = (k[K_A1], k[K_A2], k[K_B1], k[K_B2], k[K_SLOPE_A],
                                        k[K_SLOPE_B])  # fmt: skip
    n = run.n
    bit = 2 * n - 1
    h_small = run.dt / run.refine
    s = rec[DIRECTION, 0]
    stuck = rec[STUCK, 0] != 0.0
    events = 0
    while t < t_target:
        if events > MAX_EVENTS_PER_STEP:  # checked here: an event's path may continue the loop
            rec[FAILED, 0] = 1.0
            return i_drive
        # The interval up to the next breakpoint, drive knot or the end of the nominal step.
        i_drive = next_piece(drive, i_drive, t)
        Omega, dOmega, t_knot = drive_piece(drive, Omega_c, i_drive, t)
        t_b = t_target
        if t < b0 < t_b:
            t_b = b0
        if t < b1 < t_b:
            t_b = b1
        if t < t_knot < t_b:
            t_b = t_knot
        span = t_b - t
        A, dA = piece(t, t_b, A1, A2, slope_A, shape, t1, t2, t_s)
        B, dB = piece(t, t_b, B1, B2, slope_B, shape, t1, t2, t_s)
        A, dA = wob_piece(drive, i_drive, t, A, dA)  # a measured WOB: linear between knots
        B, dB = wob_piece(drive, i_drive, t, B, dB)
        prof = Profile(T_cb=A, dT_cb=dA, T_sb=B, dT_sb=dB, Omega=Omega,
                       dOmega=slope_field(drive, dOmega))  # fmt: skip
        if top_switches(top):
            S = string_at(Y, 0.0, W, n, s, stuck, G, c_b, law, top, p, prof)
            x = top_state(top, W, Y, n)
            W[Y, W.shape[1] - 1] = top_mode_settle(top, p, x, Omega, dOmega, S,
                                                   top_mode_in(top, W, Y))  # fmt: skip
        refined = not stuck and abs(W[Y, bit]) < run.refine_speed
        h = h_small if refined else run.dt
        if h >= span * (1.0 - 1e-9):
            h = span
        if stuck:
            T_eb = bit_string_torque(W, Y, n, top, p, Omega, G)
            g0 = abs(T_eb) - B
            if g0 > 0.0:
                # Stick -> slip at the interval's start (T_sb fell at a breakpoint).
                s = 1.0 if T_eb >= 0.0 else -1.0
                stuck = False
                _broke_away(rec, t, t2)
                events += 1
                continue
            rk4(Y, h, TRIAL, W, n, s, True, G, c_b, law, top, p, prof)
            g1 = event_value(BREAKAWAY, W, TRIAL, h, n, s, True, G, c_b, law, top, p, prof)
            theta_top, which = top_event(h, W, n, s, True, G, c_b, law, top, p, prof)
            if g1 <= 0.0 and theta_top == NO_EVENT:  # a top without modes: g1 <= 0 alone
                # Stick -> stick: T_sb holds |T_eb| over the step.
                if not _accept(W):
                    rec[FAILED, 0] = 1.0
                    return i_drive
                t = t_b if h == span else t + h
                continue
            theta = NO_EVENT
            if not g1 <= 0.0:
                # |T_eb| reaches T_sb inside the step (W[TRIAL] left at that instant).
                theta = locate(BREAKAWAY, h, g0, g1, W, n, s, True, G, c_b, law, top, p, prof)
            if top_switches(top) and theta_top < theta:
                # The top's mode switches first: the step restarts there in the new mode.
                t, ok = _switch_top(t, t_b, span, theta_top, which, h, W, n, s, True, G, c_b,
                                    law, top, p, prof)  # fmt: skip
                if not ok:
                    rec[FAILED, 0] = 1.0
                    return i_drive
                events += 1
                continue
            # Stick -> slip inside the step: |T_eb| reaches T_sb; the bit slips along T_eb.
            ref = drive_at(Omega, prof.dOmega, theta * h)
            s = 1.0 if bit_string_torque(W, TRIAL, n, top, p, ref, G) >= 0.0 else -1.0
            _accept(W)
            W[Y, bit] = 0.0
            t = t + theta * h
            stuck = False
            _broke_away(rec, t, t2)
            events += 1
        else:
            rk4(Y, h, TRIAL, W, n, s, False, G, c_b, law, top, p, prof)
            w1 = W[TRIAL, bit]
            theta_top, which = top_event(h, W, n, s, False, G, c_b, law, top, p, prof)
            if (not run.sticks or s * w1 > 0.0) and theta_top == NO_EVENT:
                # Slip -> slip: w_N keeps its sign over the step (a smooth law: always).
                if not _accept(W):
                    rec[FAILED, 0] = 1.0
                    return i_drive
                t = t_b if h == span else t + h
                continue
            theta = NO_EVENT
            if run.sticks and not s * w1 > 0.0:
                # Slip -> zero speed inside the step: locate the instant, w_N = 0 there.
                theta = 1.0
                if w1 != 0.0:
                    theta = locate(ZERO_SPEED, h, s * W[Y, bit], s * w1, W, n, s, False, G, c_b,
                                   law, top, p, prof)  # fmt: skip
                elif theta_top != NO_EVENT:  # the top's search moved the trial: anew
                    rk4(Y, h, TRIAL, W, n, s, False, G, c_b, law, top, p, prof)
            if top_switches(top) and theta_top < theta:
                # The top's mode switches first: the step restarts there in the new mode.
                t, ok = _switch_top(t, t_b, span, theta_top, which, h, W, n, s, False, G, c_b,
                                    law, top, p, prof)  # fmt: skip
                if not ok:
                    rec[FAILED, 0] = 1.0
                    return i_drive
                events += 1
                continue
            if not _accept(W):
                rec[FAILED, 0] = 1.0
                return i_drive
            W[Y, bit] = 0.0
            t = t_b if (h == span and theta >= 1.0) else t + theta * h
            ref = drive_at(Omega, prof.dOmega, theta * h)
            T_eb = bit_string_torque(W, Y, n, top, p, ref, G)
            if abs(T_eb) <= B + dB * theta * h:
                # Slip -> stick: static friction holds the string's torque.
                stuck = True
                rec[T_STICK, 0] = t
                rec[N_STICK, 0] += 1.0
                if t < t1:
                    rec[STICK_BEFORE, 0] = 1.0
                if t >= t2:
                    if rec[N_STICK_AFTER, 0] == 0.0:
                        rec[FIRST_STICK_AFTER, 0] = t
                    rec[N_STICK_AFTER, 0] += 1.0
            else:
                # Reversal: T_eb exceeds T_sb the other way; slip on along T_eb.
                s = 1.0 if T_eb >= 0.0 else -1.0
            events += 1
    if events > MAX_EVENTS_PER_STEP:
        rec[FAILED, 0] = 1.0
        return i_drive
    rec[DIRECTION, 0] = s
    rec[STUCK, 0] = 1.0 if stuck else 0.0
    return i_drive


@kernel_function
def _broke_away(rec, t, t2):
    """Record a break-away at ``t``: the stick phase's time, its part from ``t2`` on."""
    t_stick = rec[T_STICK, 0]
    rec[STUCK_TIME, 0] += t - t_stick
    rec[STUCK_TIME_AFTER, 0] += max(t - max(t_stick, t2), 0.0)
    if math.isnan(rec[T_BREAKAWAY, 0]):
        rec[T_BREAKAWAY, 0] = t


@kernel_function
def _accept(W):
    """The trial step becomes the state; ``False`` if it left the finite range."""
    finite = True
    for i in range(W.shape[1]):
        W[Y, i] = W[TRIAL, i]
        finite &= math.isfinite(W[TRIAL, i])
    return finite


@kernel_function
def finish_chain(run, rec, t2, Omega_c, out):
    """The paper model's summaries (:func:`drillmc.kernel.bookkeeping.finish_lane`), the severity
    scaled by the reference speed (a torque-driven top's: its mean speed over the last window),
    and the motor torque's swing over ``[t_end - 10 s, t_end]``."""
    if run.measured:
        reference = run.drive_mean
    elif run.referenced:
        reference = Omega_c
    else:
        reference = rec[SUM_TOP_AFTER, 0] / max(rec[N_TOP_AFTER, 0], 1.0)
    if finish_lane(rec, 0, run.t_end, run.output_dt, run.limit, t2, 2.0 * abs(reference), out):
        swing = rec[MAX_MOTOR_AFTER, 0] - rec[MIN_MOTOR_AFTER, 0]
        out[S_MOTOR_TORQUE_SWING] = swing if swing >= 0.0 else 0.0
    else:
        out[S_MOTOR_TORQUE_SWING] = math.nan

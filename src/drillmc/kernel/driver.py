"""The ensemble driver: every sample of a block over a window of output times (docs/spec.md
section 5).

:func:`simulate_block` is the single ``@njit(parallel=True)`` entry point; :func:`advance` calls
it for one window of the output grid, carrying the state (:func:`start`) from window to window
(:func:`drillmc.kernel.blocks.integrate` runs the whole grid at once), and builds the run's
:class:`~drillmc.kernel.bookkeeping.Numerics` from the configuration once. The block threads
over groups of :data:`LANES` samples (:func:`simulate_lanes`); within a group the samples are
SIMD lanes, their state held as rows of small arrays (structure of arrays,
:mod:`drillmc.kernel.layout`). Each sample is independent of
the others, so a result does not depend on the thread count, the block size or which samples
share a group.

Per nominal step ``[t, t + dt]`` of the grid ``t = k*output_dt + i*dt``:

- fast path (:func:`fast_steps`, vectorised across lanes, one RK4 stage at a time): a lane in
  slip with ``|w| >= refine_speed`` and no profile breakpoint inside the step takes one RK4 step,
  kept if the bit speed keeps its sign; a stuck lane whose break-away is known to lie beyond the
  step (``T_RELEASE``) just twists, exactly;
- exact path (:func:`advance_lane`, one lane at a time) for every other lane: stick phases
  (exact, no integration), break-away and zero-speed instants located inside the step
  (:mod:`drillmc.kernel.karnopp`), profile breakpoints as step boundaries, and the step cut in
  ``refine`` while ``|w| < refine_speed``, where the decaying slip torque is a negative damping of
  up to ~160 1/s and plain RK4's error concentrates.

The fast path computes exactly what the exact path would for such a step (the same functions on
the same values), so it changes the speed, never a result (``vector=False`` runs every lane
through the exact path; the tests compare the two bit for bit).

Outputs are the right-continuous state on the output grid (:func:`record`); the summaries follow
docs/spec.md section 6 (:func:`finish`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from ..config import Config
from ..schema import SUMMARY_NAMES
from ._jit import kernel_entry, kernel_function
from .bookkeeping import (
    MAX_EVENTS_PER_STEP,
    Numerics,
    accumulate,
    blank_failed,
    finish_lane,
    numerics,
    output_tuples,
    start_record,
)
from .karnopp import breakaway_delay, locate_zero_speed, slip_torque, stick_torque
from .layout import (
    ACCEL1,
    ACCEL2,
    ACCEL3,
    ACCEL4,
    BIT_SPEED,
    C_B,
    DIRECTION,
    FAILED,
    FIRST_BREAK,
    FIRST_STICK_AFTER,
    GAMMA_B,
    INV_J_B,
    J_B,
    LANES,
    LAST_BREAK,
    N_PARAMETER_ROWS,
    N_PARAMETERS,
    N_STATE,
    N_STICK,
    N_STICK_AFTER,
    N_SUMMARIES,
    N_WORK,
    OMEGA,
    OUTPUT_DECAY,
    SLOPE_CB,
    SLOPE_SB,
    STEP_DOMEGA,
    STEP_DT_CB,
    STEP_DT_SB,
    STEP_OMEGA,
    STEP_OMEGA_END,
    STEP_OMEGA_MID,
    STEP_T_CB,
    STEP_T_SB,
    STICK_BEFORE,
    STUCK,
    STUCK_TIME,
    STUCK_TIME_AFTER,
    T1,
    T2,
    T_BREAKAWAY,
    T_CB1,
    T_CB2,
    T_JUMP,
    T_RELEASE,
    T_SB1,
    T_SB2,
    T_STICK,
    TWIST,
    TWIST_AT_STICK,
    C,
    K,
)
from .profile import (
    Profile,
    breakpoints,
    jump_time,
    piece,
    ramp_slope,
    value_at,
)
from .rk4 import (
    Constants,
    combine,
    decayed_acceleration,
    rk4_step,
    slip_acceleration,
    slip_decay,
    stage2,
    stage3,
    stage4,
    stage_speeds,
)
from .top_drive import (
    drive_at,
    drive_piece,
    knot_index,
    lane_speed,
    next_piece,
    slope_field,
    stick_twist,
)

#: Output times staged in a lane-contiguous tile before they are copied to the output rows.
TILE = 64
#: A stuck lane takes the fast path only for steps ending this long before its release [s].
RELEASE_MARGIN = 1e-9
#: A slip step that overflows is retaken refined, then halved at most this many times more.
MAX_HALVINGS = 8


def drive_table(config: Config) -> np.ndarray | None:
    """The kernel's form of ``config``'s measured drive: knot times [s] and speeds [rad/s] as
    the two rows of a C-ordered float64 array, and a third, the weight on bit [N], with
    ``drive.wob`` (:func:`drillmc.kernel.top_drive.wob_piece`); ``None`` for a constant drive
    (numba compiles that case with the drive's code pruned: :mod:`drillmc.kernel.top_drive`)."""
    if config.drive is None:
        return None
    return np.ascontiguousarray(np.stack(config.drive.knots))


def start(
    n: int, bit_speed: float | np.ndarray = 0.0, twist: float | np.ndarray = 0.0
) -> np.ndarray:
    """The kernel's state of ``n`` samples at ``t = 0``. One ``(N_STATE, LANES)`` slab per group
    of lanes; :func:`advance` carries it on.

    Parameters
    ----------
    n
        Samples.
    bit_speed, twist
        The state at ``t = 0`` [rad/s], [rad], one value or one per sample: by default at rest
        and untwisted, stuck (the start-up stick). A sample that starts at ``w = 0`` starts
        stuck (and breaks away at once if ``|T_eb| > T_sb``); one that starts turning starts in
        slip, its first break-away at ``t = 0``.
    """
    state = np.zeros(((n + LANES - 1) // LANES, N_STATE, LANES))
    w0 = np.zeros(state.shape[0] * LANES)
    phi0 = np.zeros_like(w0)
    w0[:n] = np.broadcast_to(np.asarray(bit_speed, dtype=np.float64), (n,))
    phi0[:n] = np.broadcast_to(np.asarray(twist, dtype=np.float64), (n,))
    w0, phi0 = w0.reshape(-1, LANES), phi0.reshape(-1, LANES)
    state[:, BIT_SPEED] = w0
    state[:, TWIST] = phi0
    state[:, TWIST_AT_STICK] = phi0
    start_record(state, w0)
    return state


def advance(
    config: Config,
    P: np.ndarray,
    state: np.ndarray,
    window: tuple[int, int],
    bit_speed: np.ndarray,
    torque_on_bit: np.ndarray,
    summary: np.ndarray,
    *,
    vector: bool = True,
) -> None:
    """Integrate the samples ``P`` over the output times ``k0 <= k < k1`` of ``window``.

    A run is a sequence of windows from ``k0 = 0`` to ``k1 = config.n_times``; each continues
    from the ``state`` the one before left (:func:`start` for the first), so the result does
    not depend on how the output grid is cut. A window's outputs fit in cache where a whole
    run's do not; a run streams them out chunk by chunk.

    Parameters
    ----------
    config
        Supplies the transition, ``t_end``, ``dt``, ``output_dt`` and the refinement.
    P
        ``(n, 13)`` parameter rows (:func:`drillmc.sampling.parameter_matrix`), C-ordered float64.
    state
        :func:`start` ``(n)``, advanced in place.
    window
        ``(k0, k1)``, output-time indices.
    bit_speed, torque_on_bit
        At least ``(n, k1 - k0)``: column ``k - k0`` gets output time ``k`` [rad/s], [N m].
    summary
        ``(n, len(SUMMARY_NAMES))``: the per-sample summaries, filled by the last window.
    vector
        Use the vectorised fast path (``False``: every step through the exact path; slower,
        bit-for-bit the same result).
    """
    _check_rows(P)
    n = P.shape[0]
    k0, k1 = window
    if state.shape != ((n + LANES - 1) // LANES, N_STATE, LANES):
        raise ValueError(f"state {state.shape} is not the state of {n} samples")
    if not 0 <= k0 < k1 <= config.n_times:
        raise ValueError(f"window {window} is not within 0..{config.n_times}")
    for a in (bit_speed, torque_on_bit):
        if a.ndim != 2 or a.shape[0] < n or a.shape[1] < k1 - k0:
            raise ValueError(f"an output of shape {a.shape} cannot hold {n} x {k1 - k0}")
    if summary.ndim != 2 or summary.shape[0] < n or summary.shape[1] != N_SUMMARIES:
        raise ValueError(f"a summary of shape {summary.shape} cannot hold {n} x {N_SUMMARIES}")
    run = numerics(config, bit_speed.dtype, vector=vector)
    out, out32 = output_tuples(run, (bit_speed[:n], torque_on_bit[:n]))
    simulate_block(P, run, drive_table(config), state, k0, k1, out, out32, summary)
    if k1 == run.n_times:
        outputs = {"bit_speed": bit_speed[:n], "torque_on_bit": torque_on_bit[:n]}
        blank_failed(summary[:n], outputs, k1 - k0)


def summarize(config: Config, P: np.ndarray, *, vector: bool = True) -> np.ndarray:
    """The summaries of the samples ``P`` under ``config``, the trajectories discarded window
    by window (``config.chunk_times`` output times each), so memory stays a window's.

    Returns
    -------
    numpy.ndarray
        ``(n, len(SUMMARY_NAMES))`` float64, as :func:`integrate`'s summary.
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    _check_rows(P)
    n, n_times = P.shape[0], config.n_times
    width = min(config.chunk_times, n_times)
    bit_speed = np.empty((n, width), config.dtype)
    torque_on_bit = np.empty_like(bit_speed)
    summary = np.empty((n, len(SUMMARY_NAMES)))
    state = initial_state(config, n)
    for k0 in range(0, n_times, width):
        advance(config, P, state, (k0, min(k0 + width, n_times)), bit_speed, torque_on_bit,
                summary, vector=vector)  # fmt: skip
    return summary


def initial_state(config: Config, n: int) -> np.ndarray:
    """:func:`start` of ``n`` samples at ``config``'s initial bit speed and twist
    (``[drive] initial_bit_speed``, ``initial_twist``)."""
    return start(n, config.initial_bit_speed, config.initial_twist)


def _check_rows(P: np.ndarray) -> None:
    """Refuse anything but C-ordered float64 ``(n, 13)`` parameter rows (numba reads past a
    matrix of the wrong shape unchecked)."""
    if not (P.ndim == 2 and P.shape[1] == N_PARAMETERS and P.dtype == np.float64
            and P.flags.c_contiguous):  # fmt: skip
        raise ValueError(f"P must be C-ordered float64 (n, {N_PARAMETERS}) parameter rows, "
                         f"got {P.dtype} {P.shape}")  # fmt: skip


@kernel_entry
def simulate_block(
    P: np.ndarray,
    run: Numerics,
    drive: np.ndarray,
    state: np.ndarray,
    k0: int,
    k1: int,
    out: tuple[np.ndarray, np.ndarray],
    out32: tuple[np.ndarray, np.ndarray],
    summary: np.ndarray,
) -> None:
    """Integrate every row of the parameter block ``P`` over the output times ``k0 <= k < k1``,
    groups of lanes in parallel.

    Parameters
    ----------
    P
        ``(n, 13)`` parameters in :data:`drillmc.schema.PARAMETER_NAMES` order.
    run
        The run's :class:`Numerics`.
    drive
        The measured drive's knots (:func:`drive_table`), ``None`` for a constant drive.
    state
        ``(n_groups, N_STATE, LANES)``, carried from one window to the next.
    k0, k1
        The window of output times.
    out, out32
        ``(bit_speed, torque_on_bit)``, each ``(n, >= k1 - k0)`` [rad/s], [N m], as float64 and
        as float32 arrays: the run fills the tuple of its dtype (``run.single``: ``out32``), the
        other holds placeholders with no columns, so that one compile serves both
        (:func:`drillmc.kernel.bookkeeping.output_tuples`).
    summary
        ``(n, len(SUMMARY_NAMES))`` float64, filled in place by the run's last window.
    """
    n = P.shape[0]
    for g in prange((n + LANES - 1) // LANES):
        lo = g * LANES
        hi = min(lo + LANES, n)
        simulate_lanes(P[lo:hi], run, drive, state[g], k0, k1, (out[0][lo:hi], out[1][lo:hi]),
                       (out32[0][lo:hi], out32[1][lo:hi]), summary[lo:hi])  # fmt: skip


@kernel_function
def simulate_lanes(P, run, drive, state, k0, k1, out, out32, summary):
    """One group of samples as lanes; see :func:`simulate_block` for the arguments."""
    nl = P.shape[0]
    par = lane_parameters(P, run.shape, run.step_at)
    st = state[:, :nl].copy()  # contiguous rows, so that the loops over lanes vectorise
    work = np.zeros((N_WORK, nl))
    done = np.zeros(nl, dtype=np.bool_)
    tile_w = np.empty((TILE, nl))
    tile_T = np.empty((TILE, nl))
    dt, steps, output_dt = run.dt, run.steps_per_output, run.output_dt

    t = (k0 - 1) * output_dt if k0 > 0 else 0.0  # the window before's last output time
    t_fresh = -math.inf  # the profile rows in ``work`` hold for steps ending by this time
    knotted = False  # a drive knot lies inside the step: no lane takes the fast path
    i_drive = knot_index(drive, t, 0)  # the drive's piece at t
    t2_first = math.inf  # no output before it is in any lane's [t2, t_end]
    for j in range(nl):
        t2_first = min(t2_first, par[T2, j])
    for kk in range(k0, k1):
        t_k = kk * output_dt
        if kk > 0:
            for ii in range(1, steps + 1):
                t_target = t_k if ii == steps else (kk - 1) * output_dt + ii * dt
                i_drive = knot_index(drive, t, i_drive)
                n_done = 0
                if run.vector:
                    if t_target > t_fresh:
                        t_fresh, knotted = fast_profile(t, t_target, run, drive, i_drive, par,
                                                        work)  # fmt: skip
                    after_output = ii == 1 and kk > k0  # record() ran on this state
                    if not knotted:
                        n_done = fast_steps(t, t_target, run, drive, par, st, work, done,
                                            after_output)  # fmt: skip
                if n_done < nl:
                    for j in range(nl):
                        if not (run.vector and done[j] and not knotted):
                            advance_lane(j, t, t_target, run, drive, i_drive, par, st)
                t = t_target
        row = (kk - k0) % TILE
        weight = 0.5 if kk == 0 or kk == run.n_times - 1 else 1.0  # the trapezoidal rule's
        i_drive = knot_index(drive, t_k, i_drive)
        record(weight, row, t_k, t2_first, run, drive, i_drive, par, st, work, tile_w, tile_T)
        if row == TILE - 1 or kk == k1 - 1:
            if run.single:  # the outputs' dtype (one compile for both)
                flush(out32, kk - k0 - row, row + 1, tile_w, tile_T)
            else:
                flush(out, kk - k0 - row, row + 1, tile_w, tile_T)
    for r in range(st.shape[0]):  # loops: a slice assignment compiles numba's shape messages
        for j in range(nl):
            state[r, j] = st[r, j]
    if k1 == run.n_times:
        finish(run, par, st, summary)


@kernel_function
def flush(out, first, rows, tile_w, tile_T):
    """The tile's first ``rows`` output times into columns ``first ...`` of ``out`` (the
    group's ``(bit_speed, torque_on_bit)``)."""
    w_out, T_out = out
    for j in range(tile_w.shape[1]):
        for r in range(rows):
            w_out[j, first + r] = tile_w[r, j]
            T_out[j, first + r] = tile_T[r, j]


@kernel_function
def lane_parameters(P, shape, step_at):
    """The group's parameters as rows (one lane a column), with derived values appended."""
    nl = P.shape[0]
    par = np.empty((N_PARAMETER_ROWS, nl))
    for j in range(nl):
        for i in range(N_PARAMETERS):
            par[i, j] = P[j, i]
        t1, t2 = P[j, T1], P[j, T2]
        t_s = jump_time(step_at, t1, t2)
        b0, b1 = breakpoints(shape, t1, t2, t_s)
        par[INV_J_B, j] = 1.0 / P[j, J_B]
        par[T_JUMP, j] = t_s
        par[FIRST_BREAK, j] = b0
        par[LAST_BREAK, j] = b1
        par[SLOPE_CB, j] = ramp_slope(P[j, T_CB1], P[j, T_CB2], t1, t2)
        par[SLOPE_SB, j] = ramp_slope(P[j, T_SB1], P[j, T_SB2], t1, t2)
    return par


@kernel_function
def constants(par, j):
    """Lane ``j``'s :class:`drillmc.kernel.rk4.Constants`."""
    return Constants(
        inv_J_b=par[INV_J_B, j],
        c=par[C, j],
        c_b=par[C_B, j],
        k=par[K, j],
        gamma_b=par[GAMMA_B, j],
    )


@kernel_function
def profile_on(ta, tb, shape, par, j, drive, Omega, dOmega):
    """Lane ``j``'s :class:`drillmc.kernel.profile.Profile` on ``[ta, tb]``, an interval with
    no breakpoint or drive knot inside, on which the drive starts at ``Omega`` with slope
    ``dOmega`` (:func:`drillmc.kernel.top_drive.drive_piece`; a constant drive, ``drive`` None,
    leaves the slope ``None``, so that the stages compute what they did before the drive)."""
    t1, t2, t_s = par[T1, j], par[T2, j], par[T_JUMP, j]
    T_cb, dT_cb = piece(ta, tb, par[T_CB1, j], par[T_CB2, j], par[SLOPE_CB, j], shape, t1, t2, t_s)
    T_sb, dT_sb = piece(ta, tb, par[T_SB1, j], par[T_SB2, j], par[SLOPE_SB, j], shape, t1, t2, t_s)
    return Profile(T_cb=T_cb, dT_cb=dT_cb, T_sb=T_sb, dT_sb=dT_sb, Omega=Omega,
                   dOmega=slope_field(drive, dOmega))  # fmt: skip


@kernel_function
def step_profile(work, par, j, drive):
    """Lane ``j``'s profile on the current step, as :func:`fast_profile` left it in ``work``."""
    return Profile(T_cb=work[STEP_T_CB, j], dT_cb=work[STEP_DT_CB, j], T_sb=work[STEP_T_SB, j],
                   dT_sb=work[STEP_DT_SB, j], Omega=work[STEP_OMEGA, j],
                   dOmega=slope_field(drive, work[STEP_DOMEGA, j]))  # fmt: skip


@kernel_function
def step_speeds(work, par, j, drive):
    """Lane ``j``'s top speed at the current step's start, midpoint and end (a constant
    drive's: ``parameters.Omega``, throughout)."""
    if drive is None:
        return par[OMEGA, j], par[OMEGA, j], par[OMEGA, j]
    return work[STEP_OMEGA, j], work[STEP_OMEGA_MID, j], work[STEP_OMEGA_END, j]


@kernel_function
def fast_steps(t, t_target, run, drive, par, st, work, done, after_output):
    """The fast path over ``[t, t_target]``, across lanes, one RK4 stage at a time.

    A lane in slip with ``|w| >= refine_speed`` and no breakpoint inside the step takes the RK4
    step (kept if ``w`` keeps its sign); a stuck lane released only after the step twists.
    The profile on the step is read from ``work`` (:func:`fast_profile`). ``done[j]`` tells
    which lanes it advanced (the count is returned); the others are left as they were.
    ``after_output``: :func:`record` has just computed the first stage's slip decay.
    """
    nl = st.shape[1]
    h = t_target - t
    half = 0.5 * h
    n_done = 0
    if after_output:  # record() computed the first stage's decay from this same state
        for j in range(nl):
            Omega_a = step_speeds(work, par, j, drive)[0]
            work[ACCEL1, j] = decayed_acceleration(
                work[OUTPUT_DECAY, j], 0.0, Omega_a, st[TWIST, j], st[BIT_SPEED, j],
                st[DIRECTION, j], constants(par, j), step_profile(work, par, j, drive),
            )  # fmt: skip
    else:
        for j in range(nl):
            Omega_a = step_speeds(work, par, j, drive)[0]
            work[ACCEL1, j] = slip_acceleration(
                0.0, Omega_a, st[TWIST, j], st[BIT_SPEED, j], st[DIRECTION, j],
                constants(par, j), step_profile(work, par, j, drive),
            )  # fmt: skip
    for j in range(nl):
        Omega_a, Omega_m, _ = step_speeds(work, par, j, drive)
        phi2, w2 = stage2(st[TWIST, j], st[BIT_SPEED, j], h, Omega_a, work[ACCEL1, j])
        work[ACCEL2, j] = slip_acceleration(
            half, Omega_m, phi2, w2, st[DIRECTION, j], constants(par, j),
            step_profile(work, par, j, drive),
        )  # fmt: skip
    for j in range(nl):
        Omega_m = step_speeds(work, par, j, drive)[1]
        phi3, w3 = stage3(st[TWIST, j], st[BIT_SPEED, j], h, Omega_m, work[ACCEL1, j],
                          work[ACCEL2, j])  # fmt: skip
        work[ACCEL3, j] = slip_acceleration(
            half, Omega_m, phi3, w3, st[DIRECTION, j], constants(par, j),
            step_profile(work, par, j, drive),
        )  # fmt: skip
    for j in range(nl):
        _, Omega_m, Omega_e = step_speeds(work, par, j, drive)
        phi4, w4 = stage4(st[TWIST, j], st[BIT_SPEED, j], h, Omega_m, work[ACCEL2, j],
                          work[ACCEL3, j])  # fmt: skip
        work[ACCEL4, j] = slip_acceleration(
            h, Omega_e, phi4, w4, st[DIRECTION, j], constants(par, j),
            step_profile(work, par, j, drive),
        )  # fmt: skip
    for j in range(nl):
        # which lanes the fast path may take (every stage above was computed for all of them)
        b0, b1 = par[FIRST_BREAK, j], par[LAST_BREAK, j]
        inside = ((t < b0) & (b0 < t_target)) | ((t < b1) & (b1 < t_target))
        stuck = st[STUCK, j] != 0.0
        phi, w = st[TWIST, j], st[BIT_SPEED, j]
        Omega_a, Omega_m, Omega_e = step_speeds(work, par, j, drive)
        phi1, w1 = combine(phi, w, h, Omega_a, Omega_m, Omega_e, work[ACCEL1, j],
                           work[ACCEL2, j], work[ACCEL3, j], work[ACCEL4, j])  # fmt: skip
        # slip -> slip: a plain RK4 step, kept while w keeps its sign
        slipped = (~stuck & (abs(w) >= run.refine_speed) & ~inside
                   & (st[DIRECTION, j] * w1 > 0.0))  # fmt: skip
        # stick -> stick: the twist grows by the drive's turn until the release
        twisted = stuck & (t_target < st[T_RELEASE, j] - RELEASE_MARGIN)
        phi_stuck = stick_twist(drive, phi, st[TWIST_AT_STICK, j], st[T_STICK, j], t,
                                t_target, step_profile(work, par, j, drive))  # fmt: skip
        st[TWIST, j] = phi1 if slipped else (phi_stuck if twisted else phi)
        st[BIT_SPEED, j] = w1 if slipped else w
        done[j] = slipped | twisted
        n_done += slipped | twisted
    return n_done


@kernel_function
def fast_profile(t, t_target, run, drive, i_drive, par, work):
    """Every lane's profile on ``[t, t_target]`` into ``work``; returns until when it holds and
    whether a drive knot lies inside the step (then no lane takes the fast path).

    Off the ramps the rock profile is constant, and :func:`drillmc.kernel.profile.piece` gives
    the same value and slope for every step up to the next breakpoint: the rows are recomputed
    only for a step that ends past the earliest of the lanes' next breakpoints (every step while
    a lane is on a ramp or its step holds a breakpoint, and every step of a measured drive).
    """
    fresh = math.inf
    Omega_t, dOmega, t_knot = drive_piece(drive, 0.0, i_drive, t)  # (0, 0, inf): constant
    for j in range(work.shape[1]):
        Omega = lane_speed(drive, Omega_t, par[OMEGA, j])
        prof = profile_on(t, t_target, run.shape, par, j, drive, Omega, dOmega)
        work[STEP_T_CB, j] = prof.T_cb
        work[STEP_DT_CB, j] = prof.dT_cb
        work[STEP_T_SB, j] = prof.T_sb
        work[STEP_DT_SB, j] = prof.dT_sb
        Omega_a, Omega_m, Omega_e = stage_speeds(prof, 0.0, t_target - t)
        work[STEP_OMEGA, j] = Omega_a
        work[STEP_DOMEGA, j] = dOmega
        work[STEP_OMEGA_MID, j] = Omega_m
        work[STEP_OMEGA_END, j] = Omega_e
        b0, b1 = par[FIRST_BREAK, j], par[LAST_BREAK, j]
        holds = b0 if t_target <= b0 else (math.inf if t >= b1 else t)
        fresh = min(fresh, holds)
    if drive is not None:
        fresh = t
    return fresh, t < t_knot < t_target


@kernel_function
def advance_lane(j, t, t_target, run, drive, i_drive, par, st):
    """The exact path: lane ``j`` from ``t`` to ``t_target``, through every mode change."""
    # One function, over 100 lines: the step loop's state (the time, the mode, the step, the
    # event's bracket) is scalars that numba keeps in registers only while they stay local;
    # split into functions, each piece would take and return them all.
    if st[FAILED, j] != 0.0:
        return
    c, k = par[C, j], par[K, j]
    b0, b1, t1, t2 = par[FIRST_BREAK, j], par[LAST_BREAK, j], par[T1, j], par[T2, j]
    m = constants(par, j)
    h_small = run.dt / run.refine
    phi, w, s = st[TWIST, j], st[BIT_SPEED, j], st[DIRECTION, j]
    stuck = st[STUCK, j] != 0.0
    t_stick, phi_stick = st[T_STICK, j], st[TWIST_AT_STICK, j]
    events = 0
    while t < t_target:
        # The interval up to the next breakpoint, drive knot or the end of the nominal step.
        i_drive = next_piece(drive, i_drive, t)
        Omega, dOmega, t_knot = drive_piece(drive, par[OMEGA, j], i_drive, t)
        t_b = t_target
        if t < b0 < t_b:
            t_b = b0
        if t < b1 < t_b:
            t_b = b1
        if t < t_knot < t_b:
            t_b = t_knot
        span = t_b - t
        prof = profile_on(t, t_b, run.shape, par, j, drive, Omega, dOmega)
        if stuck:
            T_eb0 = c * Omega + k * phi
            dT_eb = k * Omega + c * dOmega
            q = 0.5 * k * dOmega
            tau = breakaway_delay(T_eb0, dT_eb, prof.T_sb, prof.dT_sb, span, q)
            if tau < 0.0:
                # Stick -> stick: T_sb holds |T_eb| over the whole interval.
                phi = stick_twist(drive, phi, phi_stick, t_stick, t, t_b, prof)
                t = t_b
                continue
            # Stick -> slip: |T_eb| reaches T_sb; the bit slips the way T_eb pulls.
            t_new = t_b if tau >= span else t + tau
            phi = stick_twist(drive, phi, phi_stick, t_stick, t, t_new, prof)
            t = t_new
            s = 1.0 if T_eb0 + dT_eb * tau + q * (tau * tau) >= 0.0 else -1.0
            w = 0.0
            stuck = False
            st[STUCK_TIME, j] += t - t_stick
            st[STUCK_TIME_AFTER, j] += max(t - max(t_stick, t2), 0.0)  # its part in [t2, t]
            if math.isnan(st[T_BREAKAWAY, j]):
                st[T_BREAKAWAY, j] = t
            events += 1
        else:
            refined = abs(w) < run.refine_speed  # a step the fast path never takes
            h = h_small if refined else run.dt
            if h >= span * (1.0 - 1e-9):
                h = span
            phi1, w1 = rk4_step(0.0, phi, w, h, s, m, prof, refined)
            while not (math.isfinite(phi1) and math.isfinite(w1)):
                # The stages overshot zero speed into the slip torque's continuation, which
                # grows as exp(gamma_b |w|) past it, and overflowed: a large twist's
                # acceleration carries |w| from above refine_speed through zero in one step.
                # Retake the step refined, then halved, as a step near zero speed.
                if h <= h_small * 0.5**MAX_HALVINGS:
                    st[FAILED, j] = 1.0
                    return
                h = h_small if h > h_small else 0.5 * h
                phi1, w1 = rk4_step(0.0, phi, w, h, s, m, prof, True)
            if s * w1 > 0.0:
                # Slip -> slip: w keeps its sign over the step.
                t = t_b if h == span else t + h
                phi = phi1
                w = w1
                continue
            # Slip -> zero speed inside the step: locate the instant, w = 0 there.
            delay, phi = locate_zero_speed(0.0, phi, w, h, s, w1, m, prof)
            t = t_b if (h == span and delay >= h) else t + delay
            w = 0.0
            T_eb = c * drive_at(Omega, dOmega, delay) + k * phi
            if abs(T_eb) <= prof.T_sb + prof.dT_sb * delay:
                # Slip -> stick: static friction holds the string's torque.
                stuck = True
                t_stick = t
                phi_stick = phi
                st[N_STICK, j] += 1.0
                if t < t1:
                    st[STICK_BEFORE, j] = 1.0
                if t >= t2:
                    if st[N_STICK_AFTER, j] == 0.0:
                        st[FIRST_STICK_AFTER, j] = t
                    st[N_STICK_AFTER, j] += 1.0
            else:
                # Reversal: T_eb exceeds T_sb the other way; slip on along T_eb.
                s = 1.0 if T_eb >= 0.0 else -1.0
            events += 1
        if events > MAX_EVENTS_PER_STEP:
            st[FAILED, j] = 1.0
            return
    st[TWIST, j] = phi
    st[BIT_SPEED, j] = w
    st[DIRECTION, j] = s
    st[STUCK, j] = 1.0 if stuck else 0.0
    st[T_STICK, j] = t_stick
    st[TWIST_AT_STICK, j] = phi_stick
    if stuck:
        i_drive = next_piece(drive, i_drive, t)
        st[T_RELEASE, j] = release_time(t, phi, run, drive, i_drive, par, j)


@kernel_function
def release_time(t, phi, run, drive, i_drive, par, j):
    """The earliest instant a lane stuck at ``t`` can break away: its break-away within the
    current piece of the profile and the drive, else the piece's end [s]."""
    b0, b1 = par[FIRST_BREAK, j], par[LAST_BREAK, j]
    Omega, dOmega, t_knot = drive_piece(drive, par[OMEGA, j], i_drive, t)
    t_b = math.inf
    if t < b0:
        t_b = b0
    if t < b1 < t_b:
        t_b = b1
    if t < t_knot < t_b:
        t_b = t_knot
    k, c = par[K, j], par[C, j]
    prof = profile_on(t, t_b if t_b < math.inf else t + 1.0, run.shape, par, j, drive, Omega,
                      dOmega)  # fmt: skip
    tau = breakaway_delay(c * Omega + k * phi, k * Omega + c * dOmega, prof.T_sb, prof.dT_sb,
                          t_b - t, 0.5 * k * dOmega)  # fmt: skip
    return t_b if tau < 0.0 else t + tau


@kernel_function
def record(weight, row, t_k, t2_first, run, drive, i_drive, par, st, work, tile_w, tile_T):
    """Every lane's right-continuous bit speed and torque on bit at output time ``t_k`` into
    row ``row`` of the tiles, and the summaries' running maxima, minima and the sums of the
    trapezoidal rule (``weight`` 1/2 at the ends of the grid, else 1). From the group's
    earliest ``t2``, ``t2_first``, on: the largest ``|T_fb|`` of each lane's outputs at or
    after its own ``t2``."""
    shape = run.shape
    Omega_k = drive_piece(drive, 0.0, i_drive, t_k)[0]  # a measured drive's, every lane's
    for j in range(st.shape[1]):
        t1, t2, t_s = par[T1, j], par[T2, j], par[T_JUMP, j]
        T_cb = value_at(t_k, par[T_CB1, j], par[T_CB2, j], par[SLOPE_CB, j], shape, t1, t2, t_s)
        T_sb = value_at(t_k, par[T_SB1, j], par[T_SB2, j], par[SLOPE_SB, j], shape, t1, t2, t_s)
        stuck = st[STUCK, j] != 0.0
        w = st[BIT_SPEED, j]
        decay = slip_decay(w, st[DIRECTION, j], par[GAMMA_B, j])
        work[OUTPUT_DECAY, j] = decay  # the next step's first stage starts from this state
        T_slip = slip_torque(st[DIRECTION, j], decay, T_cb, T_sb)
        Omega = lane_speed(drive, Omega_k, par[OMEGA, j])
        T_stick = stick_torque(par[C, j] * Omega + par[K, j] * st[TWIST, j], T_sb)
        w_k = 0.0 if stuck else w
        T_k = T_stick if stuck else T_slip
        tile_w[row, j] = w_k
        tile_T[row, j] = T_k
    accumulate(st, tile_w[row], tile_T[row], par[T1], par[T2], t_k, weight, t2_first, run.t_end)


@kernel_function
def finish(run, par, st, out):
    """Per-sample summaries (docs/spec.md section 6) into the rows of ``out``
    (:func:`drillmc.kernel.bookkeeping.finish_lane`); a failed sample is flagged (and blanked by
    :func:`advance`)."""
    for j in range(st.shape[1]):
        scale = 2.0 * abs(run.drive_mean if run.measured else par[OMEGA, j])
        finish_lane(st, j, run.t_end, run.output_dt, run.limit, par[T2, j], scale, out[j])

"""The ensemble kernel: every sample of a block over a window of output times (MODEL.md section 5).

:func:`simulate_block` is the single ``@njit(parallel=True)`` entry point; :func:`advance` calls
it for one window of the output grid, carrying the state (:func:`start`) from window to window,
and :func:`integrate` for the whole grid at once. It threads over groups
of :data:`LANES` samples; within a group the samples are SIMD lanes, their state held as rows of
small arrays (structure of arrays). Each sample is independent of the others, so a result does not
depend on the thread count, the block size or which samples share a group.

Per nominal step ``[t, t + dt]`` of the grid ``t = k*output_dt + i*dt``:

- fast path (:func:`fast_steps`, vectorised across lanes, one RK4 stage at a time): a lane in
  slip with ``|w| >= refine_speed`` and no profile breakpoint inside the step takes one RK4 step,
  kept if the bit speed keeps its sign; a stuck lane whose break-away is known to lie beyond the
  step (``T_RELEASE``) just twists, exactly;
- exact path (:func:`advance_lane`, one lane at a time) for every other lane: stick phases
  (exact, no integration), break-away and zero-speed instants located inside the step
  (:mod:`drillmc.karnopp`), profile breakpoints as step boundaries, and the step cut in
  ``refine`` while ``|w| < refine_speed``, where the decaying slip torque is a negative damping of
  up to ~160 1/s and plain RK4's error concentrates.

The fast path computes exactly what the exact path would for such a step (the same functions on
the same values), so it changes the speed, never a result (``vector=False`` runs every lane
through the exact path; the tests compare the two bit for bit).

Outputs are the right-continuous state on the output grid; summaries follow MODEL.md section 6.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from ._jit import kernel_entry, kernel_function, kernel_inline
from .config import Config
from .karnopp import breakaway_delay, locate_zero_speed, slip_torque, stick_torque
from .profile import (
    SHAPE_CODES,
    STEP_AT_CODES,
    breakpoints,
    jump_time,
    piece,
    ramp_slope,
    value_at,
)
from .rk4 import (
    combine,
    decayed_acceleration,
    rk4_step,
    slip_acceleration,
    slip_decay,
    stage2,
    stage3,
    stage4,
)

#: Per-sample summary columns, in the order of the kernel's summary matrix.
SUMMARY_NAMES: tuple[str, ...] = (
    "nonfinite",
    "stick_slip_before",
    "stick_slip_after",
    "n_stick",
    "stuck_fraction",
    "peak_speed",
    "severity_before",
    "severity_after",
    "int_w2",
    "int_T2",
    "t_breakaway",
)

#: Samples advanced together as SIMD lanes.
LANES = 64
#: Output times staged in a lane-contiguous tile before they are copied to the output rows.
TILE = 64
#: A stuck lane takes the fast path only for steps ending this long before its release [s].
RELEASE_MARGIN = 1e-9
#: Mode changes allowed inside one nominal step before a sample is declared stalled.
MAX_EVENTS_PER_STEP = 64
#: Window lengths [s] for the stick-slip severity: [t1 - 5, t1) and [t_end - 10, t_end].
SEVERITY_WINDOW_BEFORE = 5.0
SEVERITY_WINDOW_AFTER = 10.0

# Rows of a group's parameter array: the parameter matrix's columns, then derived values.
J_B, C, C_B, K, D_V, GAMMA_B, OMEGA, T_CB1, T_CB2, T_SB1, T_SB2, T1, T2 = range(13)
INV_J_B, T_S, B0, B1, SLOPE_CB, SLOPE_SB = range(13, 19)
N_PAR = 19

# Rows of a group's state array. PHI, W, S: twist [rad], bit speed [rad/s], slip direction;
# STUCK: 1 in a stick phase that began at T_STICK with twist PHI_STICK, and that cannot end
# before T_RELEASE; then the event record ...
PHI, W, S, STUCK, T_STICK, PHI_STICK, T_RELEASE, FAILED = range(8)
T_BREAK, N_STICK, BEFORE, AFTER, STUCK_TIME = range(8, 13)
# ... and what the output grid accumulates.
PEAK, W_MAX_B, W_MIN_B, W_MAX_A, W_MIN_A, SUM_W2, SUM_T2, MAX_ABS = range(13, 21)
N_STATE = 21

# Rows of the fast path's scratch array: the profile on the step, RK4's stages, and the slip
# torque's decay at the last output time.
TC0, TC_D, TS0, TS_D, A1, A2, A3, A4, DECAY = range(9)
N_WORK = 9


def start(n: int) -> np.ndarray:
    """The kernel's state of ``n`` samples at ``t = 0``: at rest, untwisted, stuck (the start-up
    stick). One ``(N_STATE, LANES)`` slab per group of lanes; :func:`advance` carries it on."""
    state = np.zeros(((n + LANES - 1) // LANES, N_STATE, LANES))
    state[:, S] = 1.0
    state[:, STUCK] = 1.0
    state[:, T_BREAK] = np.nan
    state[:, [PEAK, W_MAX_B, W_MAX_A]] = -np.inf
    state[:, [W_MIN_B, W_MIN_A]] = np.inf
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
    simulate_block(
        P, SHAPE_CODES[config.shape], STEP_AT_CODES[config.step_at], config.dt,
        config.steps_per_output, config.output_dt, config.refine, config.refine_speed,
        state, k0, k1, config.n_times, bit_speed, torque_on_bit, summary, vector,
        float(np.finfo(bit_speed.dtype).max),
    )  # fmt: skip


def integrate(
    config: Config,
    P: np.ndarray,
    dtype: str | None = None,
    *,
    vector: bool = True,
    out: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the samples ``P`` under ``config``'s transition and numerics, in one window.

    Parameters
    ----------
    config
        Supplies the transition, ``t_end``, ``dt``, ``output_dt`` and the refinement.
    P
        ``(n, 13)`` parameter rows (:func:`drillmc.sampling.parameter_matrix`).
    dtype
        Of the trajectories; ``config.dtype`` by default.
    vector
        Use the vectorised fast path (``False``: every step through the exact path; slower,
        bit-for-bit the same result).
    out
        Arrays to fill instead of new ones (at least ``n`` rows each; the first ``n`` are used).

    Returns
    -------
    bit_speed, torque_on_bit, summary
        ``(n, n_times)`` [rad/s] and [N m]; ``(n, len(SUMMARY_NAMES))`` float64.
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    _check_rows(P)
    n = P.shape[0]
    if out is None:
        bit_speed = np.empty((n, config.n_times), dtype or config.dtype)
        torque_on_bit = np.empty_like(bit_speed)
        summary = np.empty((n, len(SUMMARY_NAMES)))
    else:
        bit_speed, torque_on_bit, summary = (a[:n] for a in out)
    advance(config, P, start(n), (0, config.n_times), bit_speed, torque_on_bit, summary,
            vector=vector)  # fmt: skip
    return bit_speed, torque_on_bit, summary


def _check_rows(P: np.ndarray) -> None:
    """Refuse anything but C-ordered float64 ``(n, 13)`` parameter rows (numba reads past a
    matrix of the wrong shape unchecked)."""
    if not (P.ndim == 2 and P.shape[1] == T2 + 1 and P.dtype == np.float64
            and P.flags.c_contiguous):  # fmt: skip
        raise ValueError(f"P must be C-ordered float64 (n, {T2 + 1}) parameter rows, "
                         f"got {P.dtype} {P.shape}")  # fmt: skip


@kernel_entry
def simulate_block(
    P: np.ndarray,
    shape: int,
    step_at: int,
    dt: float,
    steps_per_output: int,
    output_dt: float,
    refine: int,
    refine_speed: float,
    state: np.ndarray,
    k0: int,
    k1: int,
    n_times: int,
    bit_speed: np.ndarray,
    torque_on_bit: np.ndarray,
    summary: np.ndarray,
    vector: bool,
    limit: float,
) -> None:
    """Integrate every row of the parameter block ``P`` over the output times ``k0 <= k < k1``,
    groups of lanes in parallel.

    Parameters
    ----------
    P
        ``(n, 13)`` parameters in :data:`drillmc.config.PARAMETER_NAMES` order.
    shape, step_at
        Codes from :mod:`drillmc.profile`.
    dt, output_dt
        Integration step and output spacing [s]; ``output_dt = steps_per_output * dt``.
    refine, refine_speed
        The step is cut in ``refine`` while ``|w| < refine_speed`` [rad/s].
    state
        ``(n_groups, N_STATE, LANES)``, carried from one window to the next.
    k0, k1, n_times
        The window of output times, and the run's number of output times.
    bit_speed, torque_on_bit
        ``(n, >= k1 - k0)`` outputs [rad/s], [N m], float32 or float64, filled in place.
    summary
        ``(n, len(SUMMARY_NAMES))`` float64, filled in place by the run's last window.
    vector
        Use the vectorised fast path.
    limit
        The largest magnitude the output dtype holds; a sample beyond it is flagged.
    """
    n = P.shape[0]
    for g in prange((n + LANES - 1) // LANES):
        lo = g * LANES
        hi = min(lo + LANES, n)
        simulate_lanes(
            P[lo:hi], shape, step_at, dt, steps_per_output, output_dt, refine, refine_speed,
            state[g], k0, k1, n_times, bit_speed[lo:hi], torque_on_bit[lo:hi], summary[lo:hi],
            vector, limit,
        )  # fmt: skip


@kernel_function
def simulate_lanes(
    P, shape, step_at, dt, steps_per_output, output_dt, refine, refine_speed, state, k0, k1,
    n_times, w_out, T_out, out, vector, limit,
):  # fmt: skip
    """One group of samples as lanes; see :func:`simulate_block` for the arguments."""
    nl = P.shape[0]
    t_end = (n_times - 1) * output_dt
    par = lane_parameters(P, shape, step_at)
    st = state[:, :nl].copy()  # contiguous rows, so that the loops over lanes vectorise
    work = np.zeros((N_WORK, nl))
    done = np.zeros(nl, dtype=np.bool_)
    tile_w = np.empty((TILE, nl))
    tile_T = np.empty((TILE, nl))

    t = (k0 - 1) * output_dt if k0 > 0 else 0.0  # the window before's last output time
    t_fresh = -math.inf  # the profile rows in ``work`` hold for steps ending by this time
    for kk in range(k0, k1):
        t_k = kk * output_dt
        if kk > 0:
            for ii in range(1, steps_per_output + 1):
                t_target = t_k if ii == steps_per_output else (kk - 1) * output_dt + ii * dt
                n_done = 0
                if vector:
                    if t_target > t_fresh:
                        t_fresh = fast_profile(t, t_target, shape, par, work)
                    after_output = ii == 1 and kk > k0  # record() ran on this state
                    n_done = fast_steps(t, t_target, shape, par, st, work, refine_speed, done,
                                        after_output)  # fmt: skip
                if n_done < nl:
                    for j in range(nl):
                        if not (vector and done[j]):
                            advance_lane(j, t, t_target, shape, dt, refine, refine_speed, par, st)
                t = t_target
        row = (kk - k0) % TILE
        weight = 0.5 if kk == 0 or kk == n_times - 1 else 1.0  # the trapezoidal rule's
        record(weight, row, t_k, t_end, shape, par, st, work, tile_w, tile_T)
        if row == TILE - 1 or kk == k1 - 1:
            first = kk - k0 - row
            for j in range(nl):
                for r in range(row + 1):
                    w_out[j, first + r] = tile_w[r, j]
                    T_out[j, first + r] = tile_T[r, j]
    state[:, :nl] = st
    if k1 == n_times:
        finish(t_end, output_dt, limit, par, st, w_out[:, : k1 - k0], T_out[:, : k1 - k0], out)


@kernel_function
def lane_parameters(P, shape, step_at):
    """The group's parameters as rows (one lane a column), with derived values appended."""
    nl = P.shape[0]
    par = np.empty((N_PAR, nl))
    for j in range(nl):
        for i in range(13):
            par[i, j] = P[j, i]
        t1, t2 = P[j, T1], P[j, T2]
        t_s = jump_time(step_at, t1, t2)
        b0, b1 = breakpoints(shape, t1, t2, t_s)
        par[INV_J_B, j] = 1.0 / P[j, J_B]
        par[T_S, j] = t_s
        par[B0, j] = b0
        par[B1, j] = b1
        par[SLOPE_CB, j] = ramp_slope(P[j, T_CB1], P[j, T_CB2], t1, t2)
        par[SLOPE_SB, j] = ramp_slope(P[j, T_SB1], P[j, T_SB2], t1, t2)
    return par


@kernel_inline
def constants(par, j):
    """Lane ``j``'s constants ``m = (1/J_b, c, c_b, k, gamma_b, Omega)`` for :mod:`drillmc.rk4`."""
    return (par[INV_J_B, j], par[C, j], par[C_B, j], par[K, j], par[GAMMA_B, j], par[OMEGA, j])


@kernel_inline
def profile_on(ta, tb, shape, par, j):
    """Lane ``j``'s rock profile ``(T_cb, dT_cb/dt, T_sb, dT_sb/dt)`` on ``[ta, tb]``."""
    t1, t2, t_s = par[T1, j], par[T2, j], par[T_S, j]
    Tc0, Tc_d = piece(ta, tb, par[T_CB1, j], par[T_CB2, j], par[SLOPE_CB, j], shape, t1, t2, t_s)
    Ts0, Ts_d = piece(ta, tb, par[T_SB1, j], par[T_SB2, j], par[SLOPE_SB, j], shape, t1, t2, t_s)
    return (Tc0, Tc_d, Ts0, Ts_d)


@kernel_function
def fast_steps(t, t_target, shape, par, st, work, refine_speed, done, after_output):
    """The fast path over ``[t, t_target]``, across lanes, one RK4 stage at a time.

    A lane in slip with ``|w| >= refine_speed`` and no breakpoint inside the step takes the RK4
    step (kept if ``w`` keeps its sign); a stuck lane released only after the step twists.
    The profile on the step is read from ``work`` (:func:`fast_profile`). ``done[j]`` tells
    which lanes it advanced (the count is returned); the others are left as they were.
    """
    nl = st.shape[1]
    h = t_target - t
    half = 0.5 * h
    n_done = 0
    if after_output:  # record() computed the first stage's decay from this same state
        for j in range(nl):
            m = constants(par, j)
            decay = work[DECAY, j]
            work[A1, j] = decayed_acceleration(decay, 0.0, st[PHI, j], st[W, j], st[S, j], m,
                                               _prof(work, j))  # fmt: skip
    else:
        for j in range(nl):
            m = constants(par, j)
            work[A1, j] = slip_acceleration(0.0, st[PHI, j], st[W, j], st[S, j], m, _prof(work, j))
    for j in range(nl):
        phi2, w2 = stage2(st[PHI, j], st[W, j], h, par[OMEGA, j], work[A1, j])
        work[A2, j] = slip_acceleration(
            half, phi2, w2, st[S, j], constants(par, j), _prof(work, j)
        )
    for j in range(nl):
        phi3, w3 = stage3(st[PHI, j], st[W, j], h, par[OMEGA, j], work[A1, j], work[A2, j])
        work[A3, j] = slip_acceleration(
            half, phi3, w3, st[S, j], constants(par, j), _prof(work, j)
        )
    for j in range(nl):
        phi4, w4 = stage4(st[PHI, j], st[W, j], h, par[OMEGA, j], work[A2, j], work[A3, j])
        work[A4, j] = slip_acceleration(h, phi4, w4, st[S, j], constants(par, j), _prof(work, j))
    for j in range(nl):
        # which lanes the fast path may take (every stage above was computed for all of them)
        b0, b1 = par[B0, j], par[B1, j]
        inside = ((t < b0) & (b0 < t_target)) | ((t < b1) & (b1 < t_target))
        stuck = st[STUCK, j] != 0.0
        phi, w, Omega = st[PHI, j], st[W, j], par[OMEGA, j]
        phi1, w1 = combine(phi, w, h, Omega, work[A1, j], work[A2, j], work[A3, j], work[A4, j])
        slipped = ~stuck & (abs(w) >= refine_speed) & ~inside & (st[S, j] * w1 > 0.0)
        twisted = stuck & (t_target < st[T_RELEASE, j] - RELEASE_MARGIN)
        phi_stuck = st[PHI_STICK, j] + Omega * (t_target - st[T_STICK, j])
        st[PHI, j] = phi1 if slipped else (phi_stuck if twisted else phi)
        st[W, j] = w1 if slipped else w
        done[j] = slipped | twisted
        n_done += slipped | twisted
    return n_done


@kernel_function
def fast_profile(t, t_target, shape, par, work):
    """Every lane's profile on ``[t, t_target]`` into ``work``; returns until when it holds.

    Off the ramps the profile is constant, and :func:`drillmc.profile.piece` gives the same value
    and slope for every step up to the next breakpoint: the rows are recomputed only for a step
    that ends past the earliest of the lanes' next breakpoints (every step while a lane is on a
    ramp or its step holds a breakpoint).
    """
    fresh = math.inf
    for j in range(work.shape[1]):
        work[TC0, j], work[TC_D, j], work[TS0, j], work[TS_D, j] = profile_on(
            t, t_target, shape, par, j
        )
        b0, b1 = par[B0, j], par[B1, j]
        holds = b0 if t_target <= b0 else (math.inf if t >= b1 else t)
        fresh = min(fresh, holds)
    return fresh


@kernel_inline
def _prof(work, j):
    return (work[TC0, j], work[TC_D, j], work[TS0, j], work[TS_D, j])


@kernel_function
def advance_lane(j, t, t_target, shape, dt, refine, refine_speed, par, st):
    """The exact path: lane ``j`` from ``t`` to ``t_target``, through every mode change."""
    if st[FAILED, j] != 0.0:
        return
    c, k, Omega = par[C, j], par[K, j], par[OMEGA, j]
    b0, b1, t1, t2 = par[B0, j], par[B1, j], par[T1, j], par[T2, j]
    m = constants(par, j)
    h_small = dt / refine
    phi, w, s = st[PHI, j], st[W, j], st[S, j]
    stuck = st[STUCK, j] != 0.0
    t_stick, phi_stick = st[T_STICK, j], st[PHI_STICK, j]
    events = 0
    while t < t_target:
        # The interval up to the next breakpoint or the end of the nominal step.
        t_b = t_target
        if t < b0 < t_b:
            t_b = b0
        if t < b1 < t_b:
            t_b = b1
        span = t_b - t
        prof = profile_on(t, t_b, shape, par, j)
        if stuck:
            T_eb0 = c * Omega + k * phi
            tau = breakaway_delay(T_eb0, k * Omega, prof[2], prof[3], span)
            if tau < 0.0:
                t = t_b
                phi = phi_stick + Omega * (t - t_stick)
                continue
            # Stick -> slip: |T_eb| reaches T_sb; the bit slips the way T_eb pulls.
            t = t_b if tau >= span else t + tau
            phi = phi_stick + Omega * (t - t_stick)
            s = 1.0 if T_eb0 + k * Omega * tau >= 0.0 else -1.0
            w = 0.0
            stuck = False
            st[STUCK_TIME, j] += t - t_stick
            if math.isnan(st[T_BREAK, j]):
                st[T_BREAK, j] = t
            events += 1
        else:
            refined = abs(w) < refine_speed  # a step the fast path never takes
            h = h_small if refined else dt
            if h >= span * (1.0 - 1e-9):
                h = span
            phi1, w1 = rk4_step(0.0, phi, w, h, s, m, prof, refined)
            if not (math.isfinite(phi1) and math.isfinite(w1)):
                st[FAILED, j] = 1.0
                return
            if s * w1 > 0.0:
                t = t_b if h == span else t + h
                phi = phi1
                w = w1
                continue
            # Slip -> zero speed inside the step: locate the instant, w = 0 there.
            delay, phi = locate_zero_speed(0.0, phi, w, h, s, w1, m, prof)
            t = t_b if (h == span and delay >= h) else t + delay
            w = 0.0
            T_eb = c * Omega + k * phi
            if abs(T_eb) <= prof[2] + prof[3] * delay:
                # Slip -> stick: static friction holds the string's torque.
                stuck = True
                t_stick = t
                phi_stick = phi
                st[N_STICK, j] += 1.0
                if t < t1:
                    st[BEFORE, j] = 1.0
                if t >= t2:
                    st[AFTER, j] = 1.0
            else:
                # Reversal: T_eb exceeds T_sb the other way; slip on along T_eb.
                s = 1.0 if T_eb >= 0.0 else -1.0
            events += 1
        if events > MAX_EVENTS_PER_STEP:
            st[FAILED, j] = 1.0
            return
    st[PHI, j] = phi
    st[W, j] = w
    st[S, j] = s
    st[STUCK, j] = 1.0 if stuck else 0.0
    st[T_STICK, j] = t_stick
    st[PHI_STICK, j] = phi_stick
    if stuck:
        st[T_RELEASE, j] = release_time(t, phi, shape, par, j)


@kernel_function
def release_time(t, phi, shape, par, j):
    """The earliest instant a lane stuck at ``t`` can break away: its break-away within the
    current profile piece, else the piece's end [s]."""
    b0, b1 = par[B0, j], par[B1, j]
    t_b = math.inf
    if t < b0:
        t_b = b0
    if t < b1 < t_b:
        t_b = b1
    k, Omega = par[K, j], par[OMEGA, j]
    prof = profile_on(t, t_b if t_b < math.inf else t + 1.0, shape, par, j)
    tau = breakaway_delay(par[C, j] * Omega + k * phi, k * Omega, prof[2], prof[3], t_b - t)
    return t_b if tau < 0.0 else t + tau


@kernel_function
def record(weight, row, t_k, t_end, shape, par, st, work, tile_w, tile_T):
    """Every lane's right-continuous bit speed and torque on bit at output time ``t_k`` into
    row ``row`` of the tiles, and the summaries' running maxima, minima and the sums of the
    trapezoidal rule (``weight`` 1/2 at the ends of the grid, else 1)."""
    late = t_k >= t_end - SEVERITY_WINDOW_AFTER
    for j in range(st.shape[1]):
        t1, t2, t_s = par[T1, j], par[T2, j], par[T_S, j]
        T_cb = value_at(t_k, par[T_CB1, j], par[T_CB2, j], par[SLOPE_CB, j], shape, t1, t2, t_s)
        T_sb = value_at(t_k, par[T_SB1, j], par[T_SB2, j], par[SLOPE_SB, j], shape, t1, t2, t_s)
        stuck = st[STUCK, j] != 0.0
        w = st[W, j]
        decay = slip_decay(w, st[S, j], par[GAMMA_B, j])
        work[DECAY, j] = decay  # the next step's first stage starts from this state
        T_slip = slip_torque(st[S, j], decay, T_cb, T_sb)
        T_stick = stick_torque(par[C, j] * par[OMEGA, j] + par[K, j] * st[PHI, j], T_sb)
        w_k = 0.0 if stuck else w
        T_k = T_stick if stuck else T_slip
        tile_w[row, j] = w_k
        tile_T[row, j] = T_k
    n_early = 0
    for j in range(st.shape[1]):
        w_k = tile_w[row, j]
        T_k = tile_T[row, j]
        st[PEAK, j] = max(st[PEAK, j], w_k)
        st[SUM_W2, j] += weight * (w_k * w_k)
        st[SUM_T2, j] += weight * (T_k * T_k)
        st[MAX_ABS, j] = max(st[MAX_ABS, j], max(abs(w_k), abs(T_k)))
    for j in range(st.shape[1]):
        n_early += (par[T1, j] - SEVERITY_WINDOW_BEFORE <= t_k) & (t_k < par[T1, j])
    if n_early > 0:  # the window before t1 (each lane its own)
        for j in range(st.shape[1]):
            t1 = par[T1, j]
            w_k = tile_w[row, j]
            early = (t1 - SEVERITY_WINDOW_BEFORE <= t_k) & (t_k < t1)
            st[W_MAX_B, j] = max(st[W_MAX_B, j], w_k) if early else st[W_MAX_B, j]
            st[W_MIN_B, j] = min(st[W_MIN_B, j], w_k) if early else st[W_MIN_B, j]
    if late:  # the window before t_end (every lane's)
        for j in range(st.shape[1]):
            st[W_MAX_A, j] = max(st[W_MAX_A, j], tile_w[row, j])
            st[W_MIN_A, j] = min(st[W_MIN_A, j], tile_w[row, j])


@kernel_function
def finish(t_end, output_dt, limit, par, st, w_out, T_out, out):
    """Per-sample summaries (MODEL.md section 6); a failed sample is flagged, and blanked in the
    last window's outputs (a run redoes its block in one window to blank it throughout)."""
    for j in range(st.shape[1]):
        if st[FAILED, j] != 0.0 or not st[MAX_ABS, j] <= limit:
            # The state left the finite range, or an output the stored dtype's (or the
            # switching stalled): never stored as data.
            w_out[j, :] = math.nan
            T_out[j, :] = math.nan
            out[j, :] = math.nan
            out[j, 0] = 1.0
            continue
        stuck_time = st[STUCK_TIME, j]
        if st[STUCK, j] != 0.0:
            stuck_time += t_end - st[T_STICK, j]
        scale = 2.0 * abs(par[OMEGA, j])
        out[j, 0] = 0.0
        out[j, 1] = st[BEFORE, j]
        out[j, 2] = st[AFTER, j]
        out[j, 3] = st[N_STICK, j]
        out[j, 4] = stuck_time / t_end
        out[j, 5] = st[PEAK, j]
        out[j, 6] = _severity(st[W_MAX_B, j], st[W_MIN_B, j], scale)
        out[j, 7] = _severity(st[W_MAX_A, j], st[W_MIN_A, j], scale)
        out[j, 8] = output_dt * st[SUM_W2, j]
        out[j, 9] = output_dt * st[SUM_T2, j]
        # never broken away: the first break-away lies beyond the run (stuck_fraction is 1)
        out[j, 10] = t_end if math.isnan(st[T_BREAK, j]) else st[T_BREAK, j]


@kernel_inline
def _severity(w_max, w_min, scale):
    """``(max w - min w) / (2 |Omega|)``; 0 for a window with no output time or ``Omega = 0``."""
    if w_max < w_min or scale <= 0.0:
        return 0.0
    return (w_max - w_min) / scale

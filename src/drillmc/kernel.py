"""The ensemble kernel: every sample of a block over the whole time span (MODEL.md section 5).

:func:`simulate_block` is the single ``@njit(parallel=True)`` entry point; each sample is
independent (:func:`simulate_sample`), so a block's result does not depend on the thread count.

Per sample the time loop walks the nominal grid ``t = k*output_dt + i*dt``. Inside a nominal
step the integrator stops at every profile breakpoint and every mode change:

- slip: RK4 with the slip direction frozen (:mod:`drillmc.rk4`), the step cut in ``refine``
  while ``|w| < refine_speed`` (where the decaying slip torque is a negative damping of up to
  ~160 1/s, and plain RK4's error concentrates);
- slip to stick, stick to slip: located exactly (:mod:`drillmc.karnopp`);
- stick: exact, no integration.

Outputs are the right-continuous state on the output grid; summaries follow MODEL.md section 6.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from ._jit import kernel_entry, kernel_function
from .config import Config
from .karnopp import breakaway_delay, locate_zero_speed, slip_torque, stick_torque
from .profile import SHAPE_CODES, STEP_AT_CODES, breakpoints, jump_time, piece, value_at
from .rk4 import rk4_step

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
_NONFINITE, _BEFORE, _AFTER, _N_STICK, _STUCK, _PEAK, _SEV_B, _SEV_A, _W2, _T2, _T0 = range(11)

#: Mode changes allowed inside one nominal step before a sample is declared stalled.
MAX_EVENTS_PER_STEP = 64

#: Window lengths [s] for the stick-slip severity: [t1 - 5, t1) and [t_end - 10, t_end].
SEVERITY_WINDOW_BEFORE = 5.0
SEVERITY_WINDOW_AFTER = 10.0


def integrate(
    config: Config, P: np.ndarray, dtype: str | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the samples ``P`` under ``config``'s transition and numerics.

    Parameters
    ----------
    config
        Supplies the transition, ``t_end``, ``dt``, ``output_dt`` and the refinement.
    P
        ``(n, 13)`` parameter rows (:func:`drillmc.sampling.parameter_matrix`).
    dtype
        Of the trajectories; ``config.dtype`` by default.

    Returns
    -------
    bit_speed, torque_on_bit, summary
        ``(n, n_times)`` [rad/s] and [N m]; ``(n, len(SUMMARY_NAMES))`` float64.
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    n = P.shape[0]
    bit_speed = np.empty((n, config.n_times), dtype or config.dtype)
    torque_on_bit = np.empty_like(bit_speed)
    summary = np.empty((n, len(SUMMARY_NAMES)))
    simulate_block(
        P, SHAPE_CODES[config.shape], STEP_AT_CODES[config.step_at], config.dt,
        config.steps_per_output, config.output_dt, config.refine, config.refine_speed,
        bit_speed, torque_on_bit, summary,
    )  # fmt: skip
    return bit_speed, torque_on_bit, summary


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
    bit_speed: np.ndarray,
    torque_on_bit: np.ndarray,
    summary: np.ndarray,
) -> None:
    """Integrate every row of the parameter block ``P`` in parallel.

    Parameters
    ----------
    P
        ``(n, 13)`` parameters in :data:`drillmc.config.PARAMETER_NAMES` order.
    shape, step_at
        Codes from :mod:`drillmc.profile`.
    dt, output_dt
        Integration step and output spacing [s]; ``output_dt = steps_per_output * dt``.
    refine, refine_speed
        Step cut while ``|w| < refine_speed`` [rad/s].
    bit_speed, torque_on_bit
        ``(n, n_times)`` outputs [rad/s], [N m], float32 or float64, filled in place.
    summary
        ``(n, len(SUMMARY_NAMES))`` float64, filled in place.
    """
    for i in prange(P.shape[0]):
        simulate_sample(
            P[i], shape, step_at, dt, steps_per_output, output_dt, refine, refine_speed,
            bit_speed[i], torque_on_bit[i], summary[i],
        )  # fmt: skip


@kernel_function
def simulate_sample(
    p, shape, step_at, dt, steps_per_output, output_dt, refine, refine_speed, w_out, T_out, out
):
    """Integrate one sample; see :func:`simulate_block` for the arguments."""
    # p[4], D_v, is not needed: the zero-speed instant is located exactly (see karnopp).
    J_b, c, c_b, k, gamma_b, Omega = p[0], p[1], p[2], p[3], p[5], p[6]
    T_cb1, T_cb2, T_sb1, T_sb2, t1, t2 = p[7], p[8], p[9], p[10], p[11], p[12]
    m = (J_b, c, c_b, k, gamma_b, Omega)
    t_s = jump_time(step_at, t1, t2)
    b0, b1 = breakpoints(shape, t1, t2, t_s)
    n_times = w_out.shape[0]
    t_end = (n_times - 1) * output_dt
    h_small = dt / refine

    # State: at rest and untwisted, stuck (the start-up stick).
    t = 0.0
    phi = 0.0
    w = 0.0
    s = 1.0
    stuck = True
    t_stick = 0.0
    phi_stick = 0.0

    t_break = math.nan
    n_stick = 0
    before = 0
    after = 0
    stuck_time = 0.0
    peak = -math.inf
    w_max_b, w_min_b = -math.inf, math.inf
    w_max_a, w_min_a = -math.inf, math.inf
    int_w2 = 0.0
    int_T2 = 0.0
    w_prev = 0.0
    T_prev = 0.0

    for kk in range(n_times):
        t_k = kk * output_dt
        if kk > 0:
            for ii in range(1, steps_per_output + 1):
                t_target = t_k if ii == steps_per_output else (kk - 1) * output_dt + ii * dt
                events = 0
                while t < t_target:
                    # The interval up to the next breakpoint or the end of the nominal step.
                    t_b = t_target
                    if t < b0 < t_b:
                        t_b = b0
                    if t < b1 < t_b:
                        t_b = b1
                    span = t_b - t
                    Tc0, Tc_d = piece(t, t_b, T_cb1, T_cb2, shape, t1, t2, t_s)
                    Ts0, Ts_d = piece(t, t_b, T_sb1, T_sb2, shape, t1, t2, t_s)
                    if stuck:
                        T_eb0 = c * Omega + k * phi
                        tau = breakaway_delay(T_eb0, k * Omega, Ts0, Ts_d, span)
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
                        stuck_time += t - t_stick
                        if math.isnan(t_break):
                            t_break = t
                        events += 1
                    else:
                        prof = (Tc0, Tc_d, Ts0, Ts_d)
                        h = h_small if abs(w) < refine_speed else dt
                        if h >= span * (1.0 - 1e-9):
                            h = span
                        phi1, w1 = rk4_step(0.0, phi, w, h, s, m, prof)
                        if not (math.isfinite(phi1) and math.isfinite(w1)):
                            _fail(w_out, T_out, out)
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
                        if abs(T_eb) <= Ts0 + Ts_d * delay:
                            # Slip -> stick: static friction holds the string's torque.
                            stuck = True
                            t_stick = t
                            phi_stick = phi
                            n_stick += 1
                            if t < t1:
                                before = 1
                            if t >= t2:
                                after = 1
                        else:
                            # Reversal: T_eb exceeds T_sb the other way; slip on along T_eb.
                            s = 1.0 if T_eb >= 0.0 else -1.0
                        events += 1
                    if events > MAX_EVENTS_PER_STEP:
                        _fail(w_out, T_out, out)
                        return

        # Record the right-continuous state at t_k.
        T_cb = value_at(t_k, T_cb1, T_cb2, shape, t1, t2, t_s)
        T_sb = value_at(t_k, T_sb1, T_sb2, shape, t1, t2, t_s)
        if stuck:
            w_k = 0.0
            T_k = stick_torque(c * Omega + k * phi, T_sb)
        else:
            w_k = w
            T_k = slip_torque(s, w, T_cb, T_sb, gamma_b)
        w_out[kk] = w_k
        T_out[kk] = T_k
        peak = max(peak, w_k)
        if t1 - SEVERITY_WINDOW_BEFORE <= t_k < t1:
            w_max_b = max(w_max_b, w_k)
            w_min_b = min(w_min_b, w_k)
        if t_k >= t_end - SEVERITY_WINDOW_AFTER:
            w_max_a = max(w_max_a, w_k)
            w_min_a = min(w_min_a, w_k)
        if kk > 0:
            int_w2 += 0.5 * output_dt * (w_prev * w_prev + w_k * w_k)
            int_T2 += 0.5 * output_dt * (T_prev * T_prev + T_k * T_k)
        w_prev = w_k
        T_prev = T_k

    if stuck:
        stuck_time += t_end - t_stick
    scale = 2.0 * abs(Omega)
    out[_NONFINITE] = 0.0
    out[_BEFORE] = before
    out[_AFTER] = after
    out[_N_STICK] = n_stick
    out[_STUCK] = stuck_time / t_end
    out[_PEAK] = peak
    out[_SEV_B] = (w_max_b - w_min_b) / scale if w_max_b >= w_min_b and scale > 0 else math.nan
    out[_SEV_A] = (w_max_a - w_min_a) / scale if w_max_a >= w_min_a and scale > 0 else math.nan
    out[_W2] = int_w2
    out[_T2] = int_T2
    out[_T0] = t_break


@kernel_function
def _fail(w_out, T_out, out):
    """Mark a sample whose state left the finite range (or whose switching stalled)."""
    w_out[:] = math.nan
    T_out[:] = math.nan
    out[:] = math.nan
    out[_NONFINITE] = 1.0

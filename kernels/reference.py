"""Event-driven reference solution, independent of the drillmc package (it imports nothing of it).

One sample at a time: each slip phase is integrated by ``scipy.integrate.solve_ivp`` (DOP853,
tight tolerances) up to the next profile breakpoint or until the bit speed reaches zero (a
terminal event); each stick phase is exact (``w = 0``, twist ``phi_s + Omega*(t - t_s)``) and
ends at the break-away instant, found by root finding on ``|T_eb(t)| - T_sb(t)``.

The model is docs/spec.md sections 1-3: state ``phi = Omega*t - theta_b``, ``w = d(theta_b)/dt``;
Karnopp's law with ``|w|``; the profile right-continuous at a step. A measured drive
(``drive = (times, speeds)``, linear between knots) makes every knot a segment boundary too: the
slip equations see ``Omega(t)`` at every evaluation, and a stick phase's twist grows by the
drive's exact integral (the trapezoidal rule over the knots).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

PAPER = {
    "J_b": 0.0318, "c": 1e-4, "c_b": 0.03, "k": 0.073, "D_v": 1e-6, "gamma_b": 0.9,
    "Omega": 20.0, "T_cb1": 3.0, "T_cb2": 5.0, "T_sb1": 6.0, "T_sb2": 8.0, "t1": 30.0, "t2": 70.0,
}  # fmt: skip


class Profile:
    """``T_cb(t)`` and ``T_sb(t)`` of one sample (docs/spec.md section 3)."""

    def __init__(self, p: dict, shape: str, step_at: str) -> None:
        self.p = p
        self.shape = shape
        t1, t2 = p["t1"], p["t2"]
        self.t_jump = {"midpoint": 0.5 * (t1 + t2), "t1": t1, "t2": t2}[step_at]
        self.breaks = [t1, t2] if shape == "linear" else [self.t_jump]

    def _blend(self, t: float, side: float) -> float:
        """Fraction of the way to the lower layer at ``t`` (``side=+1``: just after ``t``)."""
        t1, t2 = self.p["t1"], self.p["t2"]
        if self.shape == "step":
            return 1.0 if (t > self.t_jump or (t == self.t_jump and side > 0)) else 0.0
        return min(max((t - t1) / (t2 - t1), 0.0), 1.0)

    def torques(self, t: float, side: float = 1.0) -> tuple[float, float]:
        f = self._blend(t, side)
        p = self.p
        return (
            p["T_cb1"] + f * (p["T_cb2"] - p["T_cb1"]),
            p["T_sb1"] + f * (p["T_sb2"] - p["T_sb1"]),
        )


def simulate(
    p: dict,
    shape: str = "step",
    step_at: str = "midpoint",
    t_end: float = 100.0,
    output_dt: float = 0.01,
    rtol: float = 1e-12,
    atol: float = 1e-12,
    method: str = "DOP853",
    drive: tuple[np.ndarray, np.ndarray] | None = None,
    initial: tuple[float, float] = (0.0, 0.0),
) -> dict[str, np.ndarray]:
    """Solve one sample; return the output grid, bit speed, torque on bit and event times.

    ``method`` and the tolerances are ``solve_ivp``'s; the defaults make this the reference.
    ``drive``: the measured top speed's knots (times [s], speeds [rad/s]) instead of the
    constant ``p["Omega"]``; ``initial``: the bit speed and twist at ``t = 0``.
    """
    J_b, c, c_b, k = p["J_b"], p["c"], p["c_b"], p["k"]
    gamma_b = p["gamma_b"]
    prof = Profile(p, shape, step_at)
    if drive is None:
        inner_knots: list[float] = []

        def Omega(x: float) -> float:
            return p["Omega"]

        def turn(a: float, b: float) -> float:
            return p["Omega"] * (b - a)

    else:
        knots, speeds = (np.asarray(a, dtype=float) for a in drive)
        inner_knots = [float(x) for x in knots if 0.0 < x < t_end]

        def Omega(x: float) -> float:
            return float(np.interp(x, knots, speeds))

        def turn(a: float, b: float) -> float:
            """The drive's turn from a to b: exact for the piecewise-linear drive."""
            xs = np.concatenate([[a], knots[(knots > a) & (knots < b)], [b]])
            ys = np.interp(xs, knots, speeds)
            return float(np.sum(0.5 * (ys[1:] + ys[:-1]) * np.diff(xs)))

    n = round(t_end / output_dt) + 1
    grid = np.arange(n) * output_dt
    w_out = np.full(n, np.nan)
    T_out = np.full(n, np.nan)
    sticks: list[float] = []
    breakaways: list[float] = []

    def T_eb_stuck(phi: float, x: float) -> float:
        return c * Omega(x) + k * phi

    def next_break(t: float) -> float:
        later = [b for b in prof.breaks if b > t and b < t_end]
        i = int(np.searchsorted(inner_knots, t, side="right"))
        if i < len(inner_knots):
            later.append(inner_knots[i])
        return min(later) if later else t_end

    def grid_between(a: float, b: float) -> np.ndarray:
        """Indices of output times in [a, b)."""
        return np.flatnonzero((grid >= a) & (grid < b))

    w0, phi0 = initial
    t, phi, w, s = 0.0, phi0, w0, (-1.0 if w0 < 0 else 1.0)
    stuck, t_stick, phi_stick = w0 == 0.0, 0.0, phi0
    guard = 0
    while t < t_end:
        guard += 1
        if guard > 1_000_000:
            raise RuntimeError("reference: no progress")
        te = next_break(t)
        # Profile on the open segment (t, te): sample it just inside.
        tm = 0.5 * (t + te)
        Tc_a, Ts_a = prof.torques(t, side=1.0)
        Tc_m, Ts_m = prof.torques(tm)
        if prof.shape == "step":
            Tc_a, Ts_a = Tc_m, Ts_m

        def T_sb_seg(x: float, Ts_a=Ts_a, Ts_m=Ts_m, t=t, tm=tm) -> float:
            return Ts_a + (Ts_m - Ts_a) * (x - t) / (tm - t)

        def T_cb_seg(x: float, Tc_a=Tc_a, Tc_m=Tc_m, t=t, tm=tm) -> float:
            return Tc_a + (Tc_m - Tc_a) * (x - t) / (tm - t)

        if stuck:

            def excess(x: float, sign: float, t_stick=t_stick, phi_stick=phi_stick) -> float:
                return sign * T_eb_stuck(phi_stick + turn(t_stick, x), x) - T_sb_seg(x)

            t_rel = None
            for sign in (1.0, -1.0):
                a, b = excess(t, sign), excess(te, sign)
                if a > 0:
                    t_rel = t
                    break
                if a <= 0 < b or (a < 0 and b == 0):
                    root = brentq(excess, t, te, args=(sign,), xtol=1e-14, rtol=1e-15)
                    t_rel = root if t_rel is None else min(t_rel, root)
            t_new = te if t_rel is None else t_rel
            idx = grid_between(t, t_new)
            for i in idx:
                Teb = T_eb_stuck(phi_stick + turn(t_stick, grid[i]), grid[i])
                Ts = T_sb_seg(grid[i])
                w_out[i] = 0.0
                T_out[i] = Teb if abs(Teb) <= Ts else math.copysign(Ts, Teb)
            t = t_new
            phi = phi_stick + turn(t_stick, t)
            if t_rel is not None:
                s = 1.0 if T_eb_stuck(phi, t) >= 0 else -1.0
                w = 0.0
                stuck = False
                breakaways.append(t)
            continue

        def rhs(x, y, s=s):
            ph, ww = y
            Tc, Ts = T_cb_seg(x), T_sb_seg(x)
            Om = Omega(x)
            Teb = c * (Om - ww) + k * ph - c_b * ww
            # (capped: a trial step far past w = 0 at loose tolerance must not overflow; the
            # error control rejects it)
            Tfb = s * (Tc + (Ts - Tc) * math.exp(min(-gamma_b * s * ww, 700.0)))
            return [Om - ww, (Teb - Tfb) / J_b]

        def zero_speed(x, y, s=s):
            return s * y[1]

        zero_speed.terminal = True
        zero_speed.direction = -1
        sol = solve_ivp(
            rhs, (t, te), [phi, w], method=method, rtol=rtol, atol=atol,
            events=zero_speed, dense_output=True,
        )  # fmt: skip
        if sol.status == 1:
            t_new = float(sol.t_events[0][0])
            phi_new = float(sol.y_events[0][0][0])
            w_new = 0.0
        else:
            t_new, phi_new, w_new = te, float(sol.y[0, -1]), float(sol.y[1, -1])
        idx = grid_between(t, t_new)
        if idx.size:
            y = sol.sol(grid[idx])
            for j, i in enumerate(idx):
                Tc, Ts = T_cb_seg(grid[i]), T_sb_seg(grid[i])
                w_out[i] = y[1, j]
                T_out[i] = s * (Tc + (Ts - Tc) * math.exp(-gamma_b * s * y[1, j]))
        t, phi, w = t_new, phi_new, w_new
        if sol.status == 1:
            Teb = T_eb_stuck(phi, t)
            Tc, Ts = T_cb_seg(t), T_sb_seg(t)
            if abs(Teb) <= Ts:
                stuck, t_stick, phi_stick = True, t, phi
                sticks.append(t)
            else:
                s = 1.0 if Teb >= 0 else -1.0

    # The last output time, t_end itself.
    Tc, Ts = prof.torques(t_end, side=1.0)
    if stuck:
        Teb = T_eb_stuck(phi, t_end)
        w_out[-1], T_out[-1] = 0.0, (Teb if abs(Teb) <= Ts else math.copysign(Ts, Teb))
    else:
        w_out[-1] = w
        T_out[-1] = s * (Tc + (Ts - Tc) * math.exp(-gamma_b * s * w))
    return {
        "time": grid,
        "bit_speed": w_out,
        "torque_on_bit": T_out,
        "stick_times": np.array(sticks),
        "breakaway_times": np.array(breakaways),
    }

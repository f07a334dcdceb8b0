"""The literal port people write first: docs/spec.md section 2 evaluated in every RK4 stage.

Vectorised over samples with NumPy, independent of the drillmc package. The Karnopp law is applied
as printed (with ``|w|``), stage by stage, on a uniform step. Because one step changes the speed
by far more than the zero-velocity band ``D_v``, the bit never lands in the band: it chatters
through zero, and a sample that re-sticks goes wrong by tens of rad/s. This module exists so the
tests and benchmarks can show that.
"""

from __future__ import annotations

import numpy as np

NAMES = ("J_b", "c", "c_b", "k", "D_v", "gamma_b", "Omega",
         "T_cb1", "T_cb2", "T_sb1", "T_sb2", "t1", "t2")  # fmt: skip


def _profile(t, v1, v2, t1, t2, shape, t_jump):
    if shape == "step":
        return np.where(t >= t_jump, v2, v1)
    f = np.clip((t - t1) / (t2 - t1), 0.0, 1.0)
    return v1 + f * (v2 - v1)


def simulate(
    P: np.ndarray,
    shape: str = "step",
    step_at: str = "midpoint",
    t_end: float = 100.0,
    dt: float = 0.005,
    output_dt: float = 0.01,
) -> dict[str, np.ndarray]:
    """Integrate every row of ``P`` (columns in NAMES order): output grid and outputs."""
    J_b, c, c_b, k, D_v, gamma_b, Omega, T_cb1, T_cb2, T_sb1, T_sb2, t1, t2 = (
        P[:, i] for i in range(13)
    )
    t_jump = {"midpoint": 0.5 * (t1 + t2), "t1": t1, "t2": t2}[step_at]

    def law(t, phi, w):
        T_cb = _profile(t, T_cb1, T_cb2, t1, t2, shape, t_jump)
        T_sb = _profile(t, T_sb1, T_sb2, t1, t2, shape, t_jump)
        T_eb = c * (Omega - w) + k * phi - c_b * w
        T_b = T_cb + (T_sb - T_cb) * np.exp(-gamma_b * np.abs(w))
        stuck = np.abs(w) < D_v
        T_fb = np.where(
            stuck,
            np.where(np.abs(T_eb) <= T_sb, T_eb, T_sb * np.sign(T_eb)),
            T_b * np.sign(w),
        )
        return T_eb, T_fb

    def f(t, phi, w):
        T_eb, T_fb = law(t, phi, w)
        return Omega - w, (T_eb - T_fb) / J_b

    per_out = round(output_dt / dt)
    n_times = round(t_end / output_dt) + 1
    n = P.shape[0]
    w_out = np.empty((n, n_times))
    T_out = np.empty((n, n_times))
    phi = np.zeros(n)
    w = np.zeros(n)
    w_out[:, 0] = 0.0
    T_out[:, 0] = law(0.0, phi, w)[1]
    for kk in range(1, n_times):
        for ii in range(per_out):
            t = ((kk - 1) * per_out + ii) * dt
            p1, a1 = f(t, phi, w)
            p2, a2 = f(t + dt / 2, phi + dt / 2 * p1, w + dt / 2 * a1)
            p3, a3 = f(t + dt / 2, phi + dt / 2 * p2, w + dt / 2 * a2)
            p4, a4 = f(t + dt, phi + dt * p3, w + dt * a3)
            phi = phi + dt / 6 * (p1 + 2 * p2 + 2 * p3 + p4)
            w = w + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        w_out[:, kk] = w
        T_out[:, kk] = law(kk * output_dt, phi, w)[1]
    return {"time": np.arange(n_times) * output_dt, "bit_speed": w_out, "torque_on_bit": T_out}

"""docs/spec.md section 7's 4-DOF benchmark through the chain reference, ``python -m
benchmarks.chain_reference_check``.

The Navarro-Lopez and Cortes (2007) string (rotary table J_0 = 930, c_r = 425; J = 2782.25, 750,
471.9698; k = 698.063, 1080, 907.48; c = 139.6126, 190, 181.49; c_b = 50; karnopp_exp,
gamma_b = 0.9; the WOB step at t = 50 s), from rest, zero twist, zero integral, 100 s, under the
stiff PI (speed 5, k_p 20000, k_i 5000), the soft one (k_p 500, k_i 100), the stiff one under a
torque limit of 15 and 13 kN m, and constant motor torques of 10.5, 11.5 and 12.5 kN m, by
``kernels/chain.py`` (DOP853, rtol = atol = 1e-10); a limited PI's mode switches too.
Prints the event instants, the end state, the torque balance of the constant-torque runs, the
sensitivity of the bit speed to rounding the rock torques, the reference's own error (against
rtol = atol = 1e-12), the wall time of each 100-s run, and the string's natural frequencies.
About 20 s in all.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.linalg import eigh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from kernels import chain  # noqa: E402

J0, C_R = 930.0, 425.0
J = (2782.25, 750.0, 471.9698)
K = (698.063, 1080.0, 907.48)
C = (139.6126, 190.0, 181.49)
C_B = 50.0
LAW = {"name": "karnopp_exp", "gamma_b": 0.9}
ROCK = {
    "T_sb1": 12115.80762,
    "T_sb2": 13690.6,
    "T_cb1": 7572.3797625,
    "T_cb2": 8556.625,
    "t1": 50.0,
    "t2": 50.0,
    "shape": "step",
}
TOPS = {
    "stiff PI (k_p 20000, k_i 5000)": {
        "kind": "pi",
        "J": J0,
        "c_r": C_R,
        "speed": 5.0,
        "k_p": 20000.0,
        "k_i": 5000.0,
    },
    "soft PI (k_p 500, k_i 100)": {
        "kind": "pi",
        "J": J0,
        "c_r": C_R,
        "speed": 5.0,
        "k_p": 500.0,
        "k_i": 100.0,
    },
    **{
        f"torque {T / 1000:.1f} kN m": {"kind": "torque", "J": J0, "c_r": C_R, "torque": T}
        for T in (10500.0, 11500.0, 12500.0)
    },
    **{
        f"stiff PI, limit {L / 1000:g} kN m": {
            "kind": "pi",
            "J": J0,
            "c_r": C_R,
            "speed": 5.0,
            "k_p": 20000.0,
            "k_i": 5000.0,
            "limit": L,
        }
        for L in (15000.0, 13000.0)
    },
}


def run(top: dict, rock: dict = ROCK, tol: float = 1e-10) -> tuple[dict, float]:
    start = time.perf_counter()
    r = chain.simulate_chain(
        J,
        K,
        C,
        c_b=C_B,
        law=LAW,
        rock=rock,
        top=top,
        t_end=100.0,
        output_dt=0.01,
        rtol=tol,
        atol=tol,
    )
    return r, time.perf_counter() - start


def rounded(rock: dict, step: float) -> dict:
    return {
        **rock,
        **{key: round(rock[key] / step) * step for key in ("T_sb1", "T_sb2", "T_cb1", "T_cb2")},
    }


def fmt(times) -> str:
    return "[" + ", ".join(f"{t:.3f}" for t in times) + "]"


def main() -> None:
    results = {}
    print("## docs/spec.md section 7 benchmark (4-DOF), chain reference, rtol = atol = 1e-10\n")
    for name, top in TOPS.items():
        r, wall = run(top)
        results[name] = r
        w, w_top = r["bit_speed"], r["speeds"][0]
        sticks, breaks = r["stick_starts"], r["breakaways"]
        print(f"{name}: wall {wall:.2f} s")
        print(f"  stick phases begin   {fmt(sticks)}")
        print(f"  break-aways          {fmt(breaks)}")
        if top.get("limit") is not None:
            switches = [
                f"{e['kind']} {e['time']:.4f}"
                for e in r["events"]
                if e["kind"] in ("free", "clip", "hold")
            ]
            print(f"  the PI's modes       [{', '.join(switches)}] (clipped from t = 0)")
        if len(sticks) >= 2:
            after = [t for t in sticks if t > 50.0]
            print(
                f"  intervals            {fmt(np.diff(sticks))}"
                f"  (after the step at 50 s: {fmt(np.diff(after))})"
            )
        late = r["time"] >= 90.0
        print(
            f"  at 100 s: bit {w[-1]:.6f} rad/s, top {w_top[-1]:.6f} rad/s, "
            f"bit swing over [90, 100] s {np.ptp(w[late]):.3e} rad/s, "
            f"motor torque {r['motor_torque'][-1]:.1f} N m"
        )
        if top["kind"] == "torque":
            wb = w[-1]
            T_b = ROCK["T_cb2"] + (ROCK["T_sb2"] - ROCK["T_cb2"]) * math.exp(-0.9 * wb)
            res = top["torque"] - (C_R + C_B) * wb - T_b
            spread = np.ptp(r["speeds"][:, -1])
            print(
                f"  torque balance at 100 s: T_m - (c_r + c_b) w - T_b(w) = {res:.3f} N m; "
                f"speed spread along the string {spread:.2e} rad/s"
            )
    print("\n## Sensitivity of the bit speed to rounding T_sb, T_cb (unrounded as above)\n")
    for name in list(TOPS)[:3]:
        base = results[name]["bit_speed"]
        for step in (0.1, 1.0):
            r, _ = run(TOPS[name], rounded(ROCK, step))
            d = r["bit_speed"] - base
            n_s = len(r["stick_starts"])
            print(
                f"{name}, rounded to {step} N m: |dw(100 s)| {abs(d[-1]):.2e}, "
                f"max_t |dw| {np.abs(d).max():.2e} rad/s, stick phases {n_s} "
                f"(unrounded {len(results[name]['stick_starts'])})"
            )
    print("\n## The reference's own error: rtol = atol = 1e-10 against 1e-12\n")
    for name in list(TOPS)[:3]:
        r, wall = run(TOPS[name], tol=1e-12)
        d = r["bit_speed"] - results[name]["bit_speed"]
        ev = np.abs(np.subtract(r["stick_starts"], results[name]["stick_starts"])).max(initial=0)
        print(
            f"{name}: max_t |dw| {np.abs(d).max():.2e} rad/s, at 100 s {abs(d[-1]):.2e}, "
            f"stick instants {ev:.1e} s; wall at 1e-12 {wall:.2f} s"
        )
    M = np.diag([J0, *J])
    Kmat = np.zeros((4, 4))
    for i, k in enumerate(K):
        Kmat[i : i + 2, i : i + 2] += k * np.array([[1.0, -1.0], [-1.0, 1.0]])
    f = np.sqrt(np.abs(eigh(Kmat, M, eigvals_only=True))) / (2 * math.pi)
    print("\nUndamped natural frequencies, table free [Hz]: " + ", ".join(f"{x:.4f}" for x in f))


if __name__ == "__main__":
    main()

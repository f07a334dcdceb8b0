"""Accuracy of the kernel against the event-driven reference, per dt and refinement.

    python -m benchmarks.accuracy [--samples N] [--json FILE]

Prints a markdown table: max |error| over samples and output times of the bit speed [rad/s] and
the torque on bit [N m], both shapes, paper parameters and the low-damping case ``c_b = 0.003``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import drillmc  # noqa: E402
from drillmc.config import PARAMETER_NAMES  # noqa: E402
from kernels import reference  # noqa: E402

CASES = [
    ("step", "midpoint", 0.03),
    ("linear", "midpoint", 0.03),
    ("step", "midpoint", 0.003),
]
STEPS = [(0.01, 4), (0.01, 16), (0.005, 1), (0.005, 4), (0.005, 16), (0.0025, 4), (0.00125, 4)]


def measure(n_samples: int) -> list[dict]:
    rows = []
    for shape, step_at, c_b in CASES:
        n = n_samples if c_b == 0.03 else max(4, n_samples // 5)
        config = drillmc.load_config(
            None,
            samples=n,
            overrides=[
                f"transition.shape={shape}",
                f"transition.step_at={step_at}",
                f"parameters.c_b={c_b}",
            ],
        )
        P = drillmc.parameter_matrix(config)
        start = time.perf_counter()
        refs = [
            reference.simulate(dict(zip(PARAMETER_NAMES, row, strict=True)), shape, step_at)
            for row in P
        ]
        ref_time = (time.perf_counter() - start) / n
        ref_w = np.array([r["bit_speed"] for r in refs])
        ref_T = np.array([r["torque_on_bit"] for r in refs])
        resticking = int(sum(len(r["stick_times"]) >= 2 for r in refs))
        for dt, refine in STEPS:
            c = config.replace(dt=dt, refine=refine)
            w, T, _ = drillmc.integrate(c, P, dtype="float64")
            rows.append(
                {
                    "shape": shape,
                    "c_b": c_b,
                    "samples": n,
                    "resticking": resticking,
                    "dt": dt,
                    "refine": refine,
                    "max_err_w": float(np.abs(w - ref_w).max()),
                    "max_err_T": float(np.abs(T - ref_T).max()),
                    "reference_s_per_sample": ref_time,
                }
            )
    return rows


def table(rows: list[dict]) -> str:
    lines = [
        "| shape | c_b | samples (re-sticking) | dt [ms] | refine | max err w [rad/s] "
        "| max err T_fb [N m] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['shape']} | {r['c_b']} | {r['samples']} ({r['resticking']}) "
            f"| {r['dt'] * 1e3:g} | {r['refine']} | {r['max_err_w']:.2e} | {r['max_err_T']:.2e} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = measure(args.samples)
    print(table(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()

"""A measured drive: accuracy against the reference and speed, ``python -m benchmarks.drive``.

- Accuracy: the kernel against ``kernels/reference.py`` (which takes the same drive) under the
  drive of ``tests/test_drive.py`` (8 +- 4 +- 1.5 rad/s at 1.7 s and 0.37 s, a reversal to -6 rad/s
  at 3.0-3.2 s, knots every 50 ms), 30 s, for paper samples at rest, with low damping, starting
  turning forwards and backwards: the max error of bit speed and torque on bit.
- Speed: samples a second of 4-s windows of the rig's measured drive (``tests/data``'s excerpt
  from 37 s), a rig-scale string, 2 threads, at dt = 1 ms (knots on the step grid: the fast
  path; output every 1 ms) and dt = 10 ms (knots inside steps: the exact path; output every
  10 ms).

``--quick``: 1 sample a case, 64 samples for the speed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import drillmc
from drillmc import kernel
from drillmc.schema import PARAMETER_NAMES
from kernels import reference

ROOT = Path(__file__).resolve().parents[1]
EXCERPT = ROOT / "tests" / "data" / "rig_175_window.csv"
CASES = {
    "at rest": [],
    "low damping (c_b = 0.003)": ["parameters.c_b=0.003"],
    "starts turning (3 rad/s, 60 rad)": [
        "drive.initial_bit_speed=3.0",
        "drive.initial_twist=60.0",
    ],
    "starts backwards (-2 rad/s)": ["drive.initial_bit_speed=-2.0"],
}
RIG_STRING = [
    "parameters.J_b=0.01",
    "parameters.k=0.3",
    "parameters.c_b=0.005",
    "parameters.gamma_b=0.5",
    "parameters.t1=40.0",
    "parameters.t2=50.0",
    'parameters.T_cb1={distribution="uniform", support=[1.2, 1.6]}',
    'parameters.T_sb1={distribution="uniform", support=[2.2, 2.8]}',
    "parameters.T_cb2=1.4",
    "parameters.T_sb2=2.5",
]


def _drive_csv(path: Path) -> Path:
    t = np.arange(0.0, 30.1, 0.05)
    speed = 8.0 + 4.0 * np.sin(2 * np.pi * t / 1.7) + 1.5 * np.sin(2 * np.pi * t / 0.37)
    speed[(t > 3.0) & (t < 3.2)] = -6.0
    np.savetxt(path, np.c_[t, speed], delimiter=",", header="time,top_speed", comments="")
    return path


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.drive", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="the smallest sizes (CI)")
    args = parser.parse_args()
    n_accuracy, n_speed = (1, 64) if args.quick else (12, 512)
    print("| case | samples | max error bit speed [rad/s] | torque [N m] | stick phases equal |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        drive = _drive_csv(Path(tmp) / "drive.csv")
        for name, extra in CASES.items():
            config = drillmc.load_config(
                None,
                samples=n_accuracy,
                overrides=[
                    f"drive.top_speed={drive}",
                    "simulation.t_end=30.0",
                    "parameters.t1.mean=40.0",
                    "parameters.t1.support=[38.0, 42.0]",
                    "parameters.t2.mean=60.0",
                    *extra,
                ],
            )
            P = drillmc.parameter_matrix(config)
            w, T, S = kernel.integrate(config, P, "float64")
            refs = [
                reference.simulate(
                    dict(zip(PARAMETER_NAMES, row, strict=True)),
                    shape=config.shape,
                    t_end=config.t_end,
                    output_dt=config.output_dt,
                    drive=config.drive_values,
                    initial=(config.initial_bit_speed, config.initial_twist),
                )
                for row in P
            ]
            err_w = max(np.abs(w[i] - r["bit_speed"]).max() for i, r in enumerate(refs))
            err_T = max(np.abs(T[i] - r["torque_on_bit"]).max() for i, r in enumerate(refs))
            sticks = S[:, drillmc.SUMMARY_NAMES.index("n_stick")]
            same = bool(np.array_equal(sticks, [len(r["stick_times"]) for r in refs]))
            print(f"| {name} | {n_accuracy} | {err_w:.1e} | {err_T:.1e} | {same} |")
    print()
    print("| rig drive, 4 s from 37 s | dt [ms] | samples | samples/s |")
    print("|---|---|---|---|")
    for dt in (0.001, 0.01):
        config = drillmc.load_config(
            None,
            samples=n_speed,
            overrides=[
                f"drive.top_speed={EXCERPT}",
                "drive.start=37.0",
                "simulation.t_end=4.0",
                f"simulation.dt={dt}",
                f"simulation.output_dt={max(dt, 0.001)}",
                "drive.initial_twist=7.0",
                *RIG_STRING,
            ],
        )
        P = drillmc.parameter_matrix(config)
        kernel.summarize(config, P[:2])  # compiled
        best = np.inf
        for _ in range(3):
            start = time.perf_counter()
            kernel.summarize(config, P)
            best = min(best, time.perf_counter() - start)
        path = "fast path" if dt == 0.001 else "knots inside steps"
        print(f"| {path} | {dt * 1e3:g} | {n_speed} | {n_speed / best:,.0f} |")
    sys.stdout.flush()


if __name__ == "__main__":
    main()

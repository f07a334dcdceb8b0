"""Quasi-Monte Carlo against Monte Carlo: ``python -m benchmarks.qmc [--seeds 10]``.

For each sampler (``simulation.sampler``: ``random``, ``sobol``) and sample count, the paper's
step study is run under several seeds; the spread (standard deviation over seeds) of each main
statistic is its precision at that count: the mean peak speed, the mean of ``int_w2`` (whose
square root is Fig. 4's ``conv(N)``), P(stick-slip after t2), and the 99.5 % envelope of the bit
speed at t = 60 s (during the transition, where the spread is wide). Prints a markdown table.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import drillmc

COUNTS = (256, 1024, 4096)
STATISTICS = (
    "mean peak speed [rad/s]",
    "mean int_w2 [rad2/s]",
    "P(stick-slip after t2)",
    "99.5 % envelope at t = 60 s [rad/s]",
)


def statistics(sampler: str, n: int, seed: int) -> np.ndarray:
    config = drillmc.load_config(
        None, samples=n, seed=seed, overrides=[f"simulation.sampler={sampler}"]
    )
    result = drillmc.run(config, progress=False)
    s, valid = result.summary, result.summary["nonfinite"] == 0
    k = int(round(60.0 / config.output_dt))
    envelope = np.quantile(np.asarray(result.bit_speed[:, k])[valid], 0.995)
    return np.array(
        [
            s["peak_speed"][valid].mean(),
            s["int_w2"][valid].mean(),
            s["stick_slip_after"][valid].mean(),
            envelope,
        ]
    )


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.qmc", description=__doc__)
    parser.add_argument("--seeds", type=int, default=10, help="seeds per sampler and count")
    args = parser.parse_args()
    start = time.perf_counter()
    spread: dict[tuple[str, int], np.ndarray] = {}
    for n in COUNTS:
        for sampler in ("random", "sobol"):
            runs = np.array([statistics(sampler, n, seed) for seed in range(1, args.seeds + 1)])
            spread[(sampler, n)] = runs.std(axis=0, ddof=1)
    print(
        f"standard deviation over {args.seeds} seeds (paper step study, "
        f"{time.perf_counter() - start:.0f} s)\n"
    )
    print("| statistic | " + " | ".join(f"n = {n}: random / sobol" for n in COUNTS) + " |")
    print("|---|" + "---|" * len(COUNTS))
    for j, name in enumerate(STATISTICS):
        cells = [f"{spread[('random', n)][j]:.3g} / {spread[('sobol', n)][j]:.3g}" for n in COUNTS]
        print(f"| {name} | " + " | ".join(cells) + " |")
    print("\nsamples random sampling needs for sobol's precision at n (variance ~ 1/n):\n")
    print("| statistic | " + " | ".join(f"sobol n = {n}" for n in COUNTS) + " |")
    print("|---|" + "---|" * len(COUNTS))
    for j, name in enumerate(STATISTICS):
        cells = [
            f"{n * (spread[('random', n)][j] / spread[('sobol', n)][j]) ** 2:,.0f}" for n in COUNTS
        ]
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()

"""The cost's signal processing, compiled against scipy's and numpy's: ``python -m
benchmarks.signal_kernels [--quick]``.

One generation of a rig fit's cost (``drillmc.signal_kernels``): ``--rows`` candidates' signals
of ``--samples`` samples each (a two-inertia Stribeck fit with a fitted lag: 195 candidates,
4,055 samples on the record's 1 kHz grid from the run's start), through the 10 Hz low-pass
(``sosfiltfilt``),
a first-order lag of each candidate's own time constant (``lfilter``) and the hysteresis
cycle's sums (``bincount``), each by scipy and numpy and by the compiled lanes, the best of
``--repeat``, one thread. Checks that each pair is equal bit for bit and prints a markdown table
of milliseconds and the ratio.

``--quick`` (CI): 16 rows of 600 samples, so that the benchmark cannot rot.
"""

from __future__ import annotations

import argparse

import numpy as np

from benchmarks import suite


def main() -> None:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.signal_kernels",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--rows", type=int, default=195, help="candidates (default 195)")
    parser.add_argument("--samples", type=int, default=4055, help="samples a row (default 4055)")
    parser.add_argument("--repeat", type=int, default=20, help="timings, the best kept")
    parser.add_argument("--quick", action="store_true", help="16 rows of 600 samples (CI)")
    args = parser.parse_args()
    if args.quick:
        args.rows, args.samples, args.repeat = 16, 600, 3
    from scipy.signal import butter, lfilter, sosfiltfilt  # noqa: PLC0415

    from drillmc import signal_kernels  # noqa: PLC0415
    from drillmc.sensors import lag  # noqa: PLC0415
    from drillmc.sensors.base import steady_states  # noqa: PLC0415
    from drillmc.signal_kernels import compiled  # noqa: PLC0415

    dt = 1e-3
    rng = np.random.default_rng(20171203)
    walk = np.cumsum(rng.standard_normal((args.rows, args.samples)), axis=1)
    speed = np.clip(0.3 * walk + 5.0, 0.0, None)  # stuck spells at zero
    torque = 2.0 + 0.1 * speed + 0.05 * rng.standard_normal(speed.shape)
    sos = butter(4, 10.0, fs=1.0 / dt, output="sos")
    filters = [lag.coefficients(float(t), dt) for t in rng.uniform(1e-3, 0.05, args.rows)]
    b, a = (np.array([f[i] for f in filters]) for i in (0, 1))
    zi = np.array(steady_states(filters)) * speed[:, :1]
    edges = np.linspace(0.5, 12.0, 13)

    def scipy_lags() -> np.ndarray:
        return np.array([lfilter(b[r], a[r], speed[r], zi=zi[r])[0] for r in range(len(b))])

    def numpy_cells() -> tuple[np.ndarray, np.ndarray]:  # the few-rows path, row by row
        parts = [signal_kernels.cell_sums(speed[r : r + 1], torque[r : r + 1], edges, dt)
                 for r in range(len(speed))]  # fmt: skip
        return np.vstack([p[0] for p in parts]), np.vstack([p[1] for p in parts])

    pairs = [
        ("low-pass (`sosfiltfilt`)", lambda: sosfiltfilt(sos, speed),
         lambda: compiled.sosfiltfilt(sos, speed)),
        ("lags (`lfilter`, a row each)", scipy_lags,
         lambda: compiled.lfilter(b, a, speed, zi)),
        ("cycle's sums (`bincount`)", numpy_cells,
         lambda: compiled.cell_sums(speed, torque, edges, dt)),
    ]  # fmt: skip
    import numba  # noqa: PLC0415

    numba.set_num_threads(1)
    print(f"{args.rows} rows of {args.samples} samples, best of {args.repeat}, one thread\n")
    print("| step | scipy / numpy [ms] | compiled [ms] | ratio |")
    print("|---|---|---|---|")
    for name, theirs, ours in pairs:
        if not all(np.array_equal(x, y) for x, y in zip(*_pairs(theirs(), ours()), strict=True)):
            raise SystemExit(f"benchmarks.signal_kernels: {name}: the compiled result differs")
        slow, fast = suite.best_of(theirs, args.repeat), suite.best_of(ours, args.repeat)
        print(f"| {name} | {slow * 1e3:.2f} | {fast * 1e3:.2f} | {slow / fast:.1f}x |")


def _pairs(x, y) -> tuple[tuple, tuple]:
    """Two results as tuples of arrays."""
    return (x if isinstance(x, tuple) else (x,)), (y if isinstance(y, tuple) else (y,))


if __name__ == "__main__":
    main()

"""drillmc on a Dask LocalCluster against the plain threaded run: ``python -m benchmarks.cluster``.

Measures, on this machine: samples/s end to end (CLI, TOML to complete HDF5) for the plain run
(2 threads) and for 1 and 2 local worker processes; the per-block overhead of a task (from the
time per block against the block size); and the client's write rate (HDF5 blocks of the paper's
size into the crash-safe store), the ceiling of any cluster's throughput.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks import suite


def end_to_end(n: int) -> list[tuple[str, float]]:
    rows = [("plain run, 2 threads", suite.cli_run("step", n, 2).seconds)]
    for workers in (1, 2):
        p = suite.cli_run("step", n, 2, extra=("--scheduler", f"local:{workers}"))
        rows.append((f"--scheduler local:{workers}", p.seconds))
    return rows


def per_block_overhead(n: int) -> tuple[float, list[tuple[int, float]]]:
    """Seconds per block against block size on local:2; the intercept is the task overhead."""
    points = []
    for block in (16, 32, 64, 128, 256):
        extra = (
            "--scheduler",
            "local:2",
            "--set",
            f"output.chunk_samples={block}",
            "--set",
            "simulation.t_end=20.0",
        )
        warm = suite.cli_run("step", 2 * block, 2, extra=extra)  # cluster start-up alone
        p = suite.cli_run("step", n, 2, extra=extra)
        points.append((block, (p.seconds - warm.seconds) / (n / block - 2)))
    sizes, seconds = np.array(points).T
    slope, intercept = np.polyfit(sizes, seconds, 1)
    return max(float(intercept), 0.0), points


def write_rate(n_blocks: int = 40) -> float:
    """The client's HDF5 write rate for paper-sized blocks [samples/s]."""
    config = suite.paper("step", 128 * n_blocks)
    P = suite.drillmc.parameter_matrix(config)
    w = np.ones((128, config.n_times), np.float32)
    S = np.zeros((128, len(suite.drillmc.SUMMARY_NAMES)))
    from drillmc.store import open_run  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as tmp:
        store = open_run(config, Path(tmp) / "w.h5", lambda _: P).store
        start = time.perf_counter()
        for i in range(n_blocks):
            store.write_block(i, {"bit_speed": w, "torque_on_bit": w}, S)
        seconds = time.perf_counter() - start
        store.close()
    return 128 * n_blocks / seconds


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.cluster", description=__doc__)
    parser.add_argument("--samples", type=int, default=10_000)
    args = parser.parse_args()
    print("| run (10,000 paper samples, CLI end to end) | seconds | samples/s |")
    print("|---|---|---|")
    for name, seconds in end_to_end(args.samples):
        print(f"| {name} | {seconds:.2f} | {args.samples / seconds:,.0f} |")
    overhead, points = per_block_overhead(4096)
    print("\n| block size (t_end 20 s) | seconds per block on local:2 |\n|---|---|")
    for block, seconds in points:
        print(f"| {block} | {seconds * 1e3:.1f} ms |")
    print(f"\nper-block overhead (intercept): {overhead * 1e3:.1f} ms")
    rate = write_rate()
    print(
        f"client write rate: {rate:,.0f} samples/s "
        f"({rate * 2 * 10001 * 4 / 1e6:,.0f} MB/s of float32 trajectories)"
    )


if __name__ == "__main__":
    main()

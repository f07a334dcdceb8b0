"""Measurements shared by ``python -m benchmarks`` and the asv suite.

Every contender runs the paper's configuration on the same samples (the first rows of the paper's
parameter matrix, seed 20171203); errors are max |bit speed - reference| over those samples and
the output grid.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import drillmc  # noqa: E402
from drillmc import kernel  # noqa: E402
from drillmc.config import PARAMETER_NAMES  # noqa: E402
from kernels import naive, reference  # noqa: E402

CONFIGS = ROOT / "configs"


def paper(shape: str, n_samples: int, **changes: object) -> drillmc.Config:
    """The paper's configuration for ``shape`` with ``n_samples`` (and other changes)."""
    config = drillmc.load_config(CONFIGS / f"paper_{shape}.toml", samples=n_samples)
    return config.replace(**changes) if changes else config


def best_of(fn: Callable[[], object], repeat: int) -> float:
    """The shortest of ``repeat`` wall-clock timings of ``fn()`` [s]."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def kernel_seconds(config: drillmc.Config, P: np.ndarray, threads: int, repeat: int = 3) -> float:
    """drillmc's kernel alone, in memory, as a run drives it: block by block, each window by
    window of ``chunk_times`` output times into one reused pair of buffers [s]."""
    numba.set_num_threads(threads)
    block, width, n_times = config.chunk_samples, config.chunk_times, config.n_times
    w, T = (np.zeros((block, min(width, n_times)), config.dtype) for _ in range(2))
    summary = np.zeros((block, len(drillmc.SUMMARY_NAMES)))
    drillmc.integrate(config, P[:block])  # load or compile

    def run() -> None:
        for i in range(0, len(P), block):
            rows = np.ascontiguousarray(P[i : i + block])
            state = kernel.start(len(rows))
            for k0 in range(0, n_times, width):
                window = (k0, min(k0 + width, n_times))
                kernel.advance(config, rows, state, window, w, T, summary)

    return best_of(run, repeat)


def run_seconds(
    config: drillmc.Config, threads: int, repeat: int = 2, *, fsync: bool = False
) -> float:
    """``drillmc.run`` to a complete HDF5 file inside this process: the kernel and the
    overlapped write, without the command line's start-up (imports, cache load) [s]. With
    ``fsync=True`` (``output.fsync``) every block is forced to the disk as it is written."""
    numba.set_num_threads(threads)
    config = config.replace(fsync=fsync)
    with tempfile.TemporaryDirectory(dir=suite_tmp()) as tmp:
        out = Path(tmp) / "run.h5"

        def run() -> None:
            drillmc.run(config, out, force=True, progress=False).close()

        return best_of(run, repeat)


def suite_tmp() -> str | None:
    """Where the benchmarks write their files: ``DRILLMC_BENCH_DIR``, else the system's temporary
    directory (which may be a RAM disk, where fsync costs nothing: set it to a real disk)."""
    return os.environ.get("DRILLMC_BENCH_DIR")


def speed_of_light_seconds(
    config: drillmc.Config, P: np.ndarray, threads: int, repeat: int = 3
) -> float:
    """The speed-of-light kernel over the same samples and steps [s]."""
    from benchmarks.speed_of_light import speed_of_light  # noqa: PLC0415

    numba.set_num_threads(threads)
    n_steps = round(config.t_end / config.dt)
    speed_of_light(P[:64], config.dt, 10)
    return best_of(lambda: speed_of_light(P, config.dt, n_steps), repeat)


def reference_runs(
    config: drillmc.Config,
    P: np.ndarray,
    rtol: float = 1e-12,
    atol: float = 1e-12,
    method: str = "DOP853",
) -> tuple[float, np.ndarray]:
    """The event-driven scipy reference, one sample at a time: ([s], bit speed)."""
    start = time.perf_counter()
    runs = [
        reference.simulate(
            dict(zip(PARAMETER_NAMES, row, strict=True)),
            config.shape,
            config.step_at,
            config.t_end,
            config.output_dt,
            rtol=rtol,
            atol=atol,
            method=method,
        )
        for row in P
    ]
    return time.perf_counter() - start, np.array([r["bit_speed"] for r in runs])


def naive_run(config: drillmc.Config, P: np.ndarray, dt: float) -> tuple[float, np.ndarray]:
    """The literal NumPy port (Karnopp law in every stage) at step ``dt``: ([s], bit speed)."""
    start = time.perf_counter()
    out = naive.simulate(P, config.shape, config.step_at, config.t_end, dt, config.output_dt)
    return time.perf_counter() - start, out["bit_speed"]


@dataclass
class Process:
    """What one child process took: wall time [s], peak and sampled resident memory [bytes]."""

    seconds: float
    peak_rss: int
    rss: list[tuple[float, int]] = field(default_factory=list)
    stderr: str = ""


def run_process(args: list[str], env: dict[str, str] | None = None) -> Process:
    """Run a command, sampling its resident memory every 20 ms (Linux ``/proc``)."""
    samples: list[tuple[float, int]] = []
    start = time.perf_counter()
    proc = subprocess.Popen(
        args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    stop = threading.Event()

    def watch() -> None:
        status = Path(f"/proc/{proc.pid}/status")
        while not stop.is_set():
            try:
                for line in status.read_text().splitlines():
                    if line.startswith("VmRSS:"):
                        samples.append((time.perf_counter() - start, int(line.split()[1]) * 1024))
            except OSError:
                return
            stop.wait(0.02)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    _, err = proc.communicate()
    seconds = time.perf_counter() - start
    stop.set()
    watcher.join()
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed ({proc.returncode}):\n{err}")
    peak = max((rss for _, rss in samples), default=0)
    return Process(seconds, peak, samples, err)


def cli_run(
    shape: str,
    n_samples: int,
    threads: int,
    *,
    extra: tuple[str, ...] = (),
    cache_dir: str | None = None,
    out_dir: str | None = None,
) -> Process:
    """``drillmc run`` from the paper's TOML to a complete HDF5 file, in a child process."""
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        out = Path(tmp) / "run.h5"
        return run_process(
            [
                sys.executable,
                "-m",
                "drillmc",
                "run",
                str(CONFIGS / f"paper_{shape}.toml"),
                "-o",
                str(out),
                "--samples",
                str(n_samples),
                "--quiet",
                *extra,
            ],
            env=env,
        )


def max_error(w: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(np.asarray(w, dtype=float) - ref).max())

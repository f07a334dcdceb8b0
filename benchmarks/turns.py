"""Versions in turns: each row's samples/s for two or more checkouts of drillmc, the versions
taking turns so that the box's swings fall on all of them, ``python -m benchmarks.turns``.

    python -m benchmarks.turns --version 0.9.0=/path/to/0.9.0/src --version this=src --turns 3

Each version is a ``src`` directory (a worktree's: ``git worktree add /tmp/v090 33c21d8``,
0.9.0). In a turn, each version runs every row in a fresh process with that directory first on
``sys.path`` and its own numba cache (kept across turns: the rows are warm): the kernel integrates
the row's parameter matrix once to compile, then three times, in process, every output kept, and
the best of the three is the turn's rate. The rows:

- the paper's model (``paper_step.toml``, ``paper_linear.toml``), 4,096 samples, 1 and 2 threads;
- the 4-DOF benchmark (``navarro_lopez_4dof.toml``, its static torque random), 512 samples, and
  the same under a torque limit of 9 kN m (it clips and holds);
- the field string (24 inertias, ``field_string.toml``), 128 samples.

``--cold``: also each version's cold start, the whole ``drillmc run`` of 4 samples and 1 s of the
4-DOF benchmark on an empty ``NUMBA_CACHE_DIR``. ``--quick``: the 4-DOF row alone at 32 samples,
one turn, in the environment's own numba cache (CI, so that it cannot rot, warm from the chain's
benchmark).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
RANDOM = "parameters.T_sb1={distribution='uniform', support=[11500.0, 12700.0]}"

#: name: (configuration, samples, threads, overrides)
ROWS = {
    "paper step, 1 thread": ("paper_step.toml", 4096, 1, []),
    "paper step, 2 threads": ("paper_step.toml", 4096, 2, []),
    "paper linear, 2 threads": ("paper_linear.toml", 4096, 2, []),
    "4-DOF benchmark": ("navarro_lopez_4dof.toml", 512, 2, [RANDOM]),
    "4-DOF, limited at 9 kN m": ("navarro_lopez_4dof.toml", 512, 2, [RANDOM, "top.limit=9000.0"]),
    "field string, 24 inertias": ("field_string.toml", 128, 2, []),
}

_ROW = """
import json, sys, time
import numba
import drillmc
from drillmc.kernel import blocks
path, n, threads = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
overrides = json.loads(sys.argv[4])
numba.set_num_threads(threads)
config = drillmc.load_config(path, samples=n, overrides=overrides)
P = drillmc.parameter_matrix(config)
blocks.integrate(config, P)
best = float("inf")
for _ in range(3):
    t = time.perf_counter()
    blocks.integrate(config, P)
    best = min(best, time.perf_counter() - t)
print(json.dumps({"rate": n / best, "file": drillmc.__file__}))
"""


def _env(src: Path, cache: Path | None) -> dict:
    """The environment of a version's process: its ``src`` first, its own numba cache (``None``:
    the environment's)."""
    env = dict(os.environ, PYTHONPATH=str(src))
    return env if cache is None else env | {"NUMBA_CACHE_DIR": str(cache)}


def row_rate(src: Path, cache: Path | None, row: tuple, quick: bool) -> float:
    """One row's best rate of three [samples/s] for the checkout at ``src``."""
    name, n, threads, overrides = row
    n = min(n, 32) if quick else n  # the exact entry, which benchmarks.chain --quick compiled
    out = subprocess.run(
        [sys.executable, "-c", _ROW, str(CONFIGS / name), str(n), str(threads),
         json.dumps(overrides)],
        env=_env(src, cache), capture_output=True, text=True, check=True,
    )  # fmt: skip
    result = json.loads(out.stdout.strip().splitlines()[-1])
    if not Path(result["file"]).resolve().is_relative_to(src.resolve()):
        raise RuntimeError(f"{src}: the row imported drillmc from {result['file']}")
    return result["rate"]


def cold_start(src: Path) -> float:
    """The whole ``drillmc run`` of 4 samples and 1 s of the 4-DOF benchmark on an empty cache
    [s]."""
    with tempfile.TemporaryDirectory() as tmp:
        config = CONFIGS / "navarro_lopez_4dof.toml"
        command = [sys.executable, "-m", "drillmc", "run", str(config), "--samples", "4",
                   "--set", "simulation.t_end=1.0", "-o", str(Path(tmp) / "run.h5"),
                   "--quiet"]  # fmt: skip
        t = time.perf_counter()
        subprocess.run(command, env=_env(src, Path(tmp) / "cache"), check=True, cwd=tmp,
                       capture_output=True)  # fmt: skip
        return time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.turns",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="append", metavar="NAME=SRC",
                        help="a version's name and its src directory (repeat; default: this "
                             "checkout alone)")  # fmt: skip
    parser.add_argument("--turns", type=int, default=3, help="turns (default 3)")
    parser.add_argument("--cold", action="store_true", help="also each version's cold start")
    parser.add_argument("--quick", action="store_true", help="the smallest sizes, one turn (CI)")
    args = parser.parse_args()
    versions = {}
    for item in args.version or [f"this={ROOT / 'src'}"]:
        name, sep, src = item.partition("=")
        if not sep or not (Path(src) / "drillmc" / "__init__.py").is_file():
            parser.error(f"--version {item}: expected NAME=SRC, SRC a directory holding drillmc/")
        versions[name] = Path(src)
    turns = 1 if args.quick else args.turns
    rows = {"4-DOF benchmark": ROWS["4-DOF benchmark"]} if args.quick else ROWS
    rates: dict = {(r, v): [] for r in rows for v in versions}
    colds: dict = {v: [] for v in versions}
    caches = {v: None if args.quick else Path(tempfile.mkdtemp(prefix=f"turns-{v}-"))
              for v in versions}  # fmt: skip
    try:
        for turn in range(turns):
            for version, src in versions.items():
                for row, spec in rows.items():
                    rates[row, version].append(row_rate(src, caches[version], spec, args.quick))
                    print(f"turn {turn + 1}, {version}, {row}: "
                          f"{rates[row, version][-1]:,.0f} samples/s", flush=True)  # fmt: skip
                if args.cold:
                    colds[version].append(cold_start(src))
                    print(f"turn {turn + 1}, {version}, cold start: {colds[version][-1]:.1f} s",
                          flush=True)  # fmt: skip
    finally:
        for cache in caches.values():
            if cache is not None:
                shutil.rmtree(cache, ignore_errors=True)
    first = next(iter(versions))
    print(f"\n| row | {' | '.join(versions)} | ratio to {first} (median) |")
    print(f"|---|{'---|' * len(versions)}---|")
    for row in rows:
        cells = [", ".join(f"{r:,.0f}" for r in rates[row, v]) for v in versions]
        ratios = [statistics.median(rates[row, v]) / statistics.median(rates[row, first])
                  for v in versions]  # fmt: skip
        print(f"| {row} | {' | '.join(cells)} | {', '.join(f'{r:.2f}x' for r in ratios)} |")
    if args.cold:
        cells = [", ".join(f"{c:.1f} s" for c in colds[v]) for v in versions]
        print(f"| cold start, 4 samples, 1 s | {' | '.join(cells)} | |")


if __name__ == "__main__":
    main()

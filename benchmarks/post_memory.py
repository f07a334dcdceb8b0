"""Peak memory of ``drillmc post`` on a large file (100,000 samples x 10,001 times: 8 GB).

    python -m benchmarks.post_memory [--samples N] [--dir DIR] [--keep]

Writes the run with ``drillmc run`` (t_end = 100 s, float32), then times ``drillmc post`` in a
child process and reports its peak resident memory (getrusage of the child). The goal: < 2 GB.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--dir", type=Path, default=None, help="where to put the file")
    parser.add_argument("--keep", action="store_true", help="keep the file")
    args = parser.parse_args()
    where = Path(args.dir or tempfile.mkdtemp(prefix="drillmc-post-"))
    path = where / f"post_memory_{args.samples}.h5"
    drillmc = [sys.executable, "-m", "drillmc"]
    if not path.exists():
        start = time.perf_counter()
        subprocess.run(
            [
                *drillmc,
                "run",
                str(ROOT / "configs" / "paper_step.toml"),
                "-o",
                str(path),
                "--samples",
                str(args.samples),
                "--quiet",
            ],
            check=True,
        )
        print(
            f"run: {args.samples} samples in {time.perf_counter() - start:.1f} s, "
            f"{path.stat().st_size / 2**30:.2f} GiB"
        )
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    start = time.perf_counter()
    subprocess.run([*drillmc, "post", str(path), "--quiet"], check=True)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # KiB, the largest child
    note = "" if peak > before else " (the run's child was larger; rerun with the file kept)"
    print(f"post: {seconds:.1f} s, peak RSS {peak / 2**20:.2f} GiB{note}")
    if not args.keep:
        path.unlink()


if __name__ == "__main__":
    main()

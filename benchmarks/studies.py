"""The studies at scale: ``python -m benchmarks.studies [--samples-per-cell 4000]``.

Times whole commands, as a user runs them (start-up, sampling, kernel, store, analysis):

- ``drillmc sweep`` over ``Omega = 2:26:25 x T_sb1.mean = 5:7:10`` (250 cells) with
  ``--samples-per-cell`` samples each (4000: the documented 10^6-sample map);
- ``drillmc sensitivity`` of the paper's step study, ``n = 1024`` (8192 runs);
- a summary-only ``drillmc run`` of 100,000 samples beside the 10,000-sample run with
  trajectories (issue 12's scale goal: >= 1.3x its samples/s).

Prints a markdown table: seconds, samples/s, peak memory, bytes a sample of the run file.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from benchmarks import suite

PAPER = str(suite.CONFIGS / "paper_step.toml")
GRID = ("--grid", "parameters.Omega=2:26:25", "--grid", "parameters.T_sb1.mean=5:7:10")
CELLS = 250


def _row(name: str, samples: int, args: list[str], out: Path) -> dict[str, object]:
    p = suite.run_process([sys.executable, "-m", "drillmc", *args, "-o", str(out), "--quiet"])
    size = out.stat().st_size
    print(f"  {name}: {p.seconds:.1f} s", file=sys.stderr, flush=True)
    return {
        "name": name,
        "samples": samples,
        "seconds": p.seconds,
        "peak_rss": p.peak_rss,
        "bytes_per_sample": size / samples,
    }


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.studies", description=__doc__)
    parser.add_argument("--samples-per-cell", type=int, default=4000, metavar="N")
    parser.add_argument("--sobol-n", type=int, default=1024, metavar="N")
    parser.add_argument("--summary-only", type=int, default=100_000, metavar="N")
    parser.add_argument("--trajectories", type=int, default=10_000, metavar="N")
    parser.add_argument("--quick", action="store_true", help="the smallest sizes (CI)")
    args = parser.parse_args()
    if args.quick:
        args.samples_per_cell, args.sobol_n, args.summary_only = 2, 16, 1000
        args.trajectories = 100
    rows = []
    with tempfile.TemporaryDirectory(dir=suite.suite_tmp()) as tmp:
        out = Path(tmp)
        n = args.samples_per_cell
        sweep = ["sweep", PAPER, *GRID, "--samples", str(n)]
        rows.append(_row(f"sweep, {CELLS} cells x {n}", CELLS * n, sweep, out / "map.h5"))
        n = args.sobol_n
        rows.append(
            _row(
                f"sensitivity, n = {n} (d = 6)",
                n * 8,
                ["sensitivity", PAPER, "--samples", str(n)],
                out / "s.h5",
            )
        )
        n = args.summary_only
        rows.append(
            _row(
                f"run, summary-only, {n}",
                n,
                ["run", PAPER, "--samples", str(n), "--set", "output.trajectories=false"],
                out / "so.h5",
            )
        )
        n = args.trajectories
        rows.append(
            _row(f"run, trajectories, {n}", n, ["run", PAPER, "--samples", str(n)], out / "tr.h5")
        )
    print("| command | samples | s | samples/s | peak RSS [MB] | bytes a sample |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['name']} | {r['samples']:,} | {r['seconds']:.1f} | "
            f"{r['samples'] / r['seconds']:,.0f} | {r['peak_rss'] / 1e6:.0f} | "
            f"{r['bytes_per_sample']:,.0f} |"
        )
    so, tr = rows[2], rows[3]
    ratio = (so["samples"] / so["seconds"]) / (tr["samples"] / tr["seconds"])
    print(
        f"\nsummary-only samples/s over the trajectory run's, end to end: {ratio:.2f}x "
        "(goal >= 1.3x)"
    )


if __name__ == "__main__":
    main()

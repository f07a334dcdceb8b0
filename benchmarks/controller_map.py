"""Three controllers mapped on the same rock: ``python -m benchmarks.controller_map [--cells 20]
[--samples 64] [--cold]`` (issue 30 point 8; goal: 20 x 20 cells x 64 samples within 10 min on
the 2-core box).

Times the whole command as a user runs it, start-up, compiling (``--cold``: from an empty
kernel cache; else whatever the cache holds), sampling, kernel, store and analysis::

    drillmc sweep configs/controllers_4dof.toml --samples S --grid top.kind=pi,soft_speed,z_torque
        --grid top.speed=2:12:N --grid rock.scale=0.6:1.4:N

and prints its seconds, samples/s and peak memory, then the map's report section (each kind's
P(stick-slip after t2) against the stiff PI's, McNemar's exact test on the paired samples).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from benchmarks import suite

CONFIG = str(suite.CONFIGS / "controllers_4dof.toml")
KINDS = "pi,soft_speed,z_torque"
#: The 10-minute goal [s].
GOAL = 600.0


def main() -> None:
    prog = "python -m benchmarks.controller_map"
    parser = argparse.ArgumentParser(prog=prog, description=__doc__)
    parser.add_argument("--cells", type=int, default=20, metavar="N", help="per axis (20)")
    parser.add_argument("--samples", type=int, default=64, metavar="S", help="per cell (64)")
    parser.add_argument("--cold", action="store_true", help="from an empty kernel cache")
    parser.add_argument("--quick", action="store_true", help="the smallest sizes (CI)")
    args = parser.parse_args()
    if args.quick:
        args.cells, args.samples = 2, 2
    n, s = args.cells, args.samples
    with tempfile.TemporaryDirectory(dir=suite.suite_tmp()) as tmp:
        out = Path(tmp) / "map.h5"
        env = dict(os.environ)
        if args.cold:
            env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "cache")
        command = [
            sys.executable,
            "-m",
            "drillmc",
            "sweep",
            CONFIG,
            "-o",
            str(out),
            "--quiet",
            "--samples",
            str(s),
            "--grid",
            f"top.kind={KINDS}",
            "--grid",
            f"top.speed=2:12:{n}",
            "--grid",
            f"rock.scale=0.6:1.4:{n}",
        ]
        p = suite.run_process(command, env=env)
        samples = 3 * n * n * s
        from drillmc import sweep  # noqa: PLC0415

        report = sweep.kinds_report(*sweep.load(out))
    print("| map | samples | cache | s | samples/s | peak RSS [MB] | goal |")
    print("|---|---|---|---|---|---|---|")
    print(
        f"| 3 kinds x {n} x {n} cells x {s} | {samples:,} | {'cold' if args.cold else 'warm'} | "
        f"{p.seconds:.1f} | {samples / p.seconds:,.0f} | {p.peak_rss / 1e6:.0f} | "
        f"{'met' if p.seconds <= GOAL else 'not met'} (<= {GOAL:.0f} s at 20 x 20 x 64) |"
    )
    print()
    print(report, end="")


if __name__ == "__main__":
    main()

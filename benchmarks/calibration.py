"""The rig's calibration, timed: ``python -m benchmarks.calibration [--quick]``.

Times ``drillmc calibrate`` as the docs document it (how-to/calibration.md), on the rig record
of Real et al. (2018), ``tests/data/175_completo_1.mat``, over 37-41 s: the fit alone (goal: 2
minutes on the 2-core box) and the fit with its posterior (goal: 10 minutes). Prints a markdown
table: seconds, peak memory, candidates evaluated (an infeasible one is counted, not
integrated) and candidates a second, the cost against the Coulomb-only model's, and the
figures of merit against the record's (stuck fraction, stick-slip period, peak bit speed).

``--quick`` (CI): the excerpt, one parameter, a one-second window and a short chain, so that
the benchmark cannot rot.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import h5py

from benchmarks import suite

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "tests" / "data" / "175_completo_1.mat"
EXCERPT = ROOT / "tests" / "data" / "rig_175_window.csv"
MAT_OPTIONS = [
    "--speed-unit",
    "rpm",
    "--columns",
    "time=Time_Sample_175_complete,top_speed=Top_Speed_Sample_175_complete,"
    "bit_speed=Bit_Speed_Sample_175_complete,"
    "torque_on_bit=Bit_Torque_Sample_175_complete",
]


def record_columns(extra: str = "") -> dict[str, str]:
    """:data:`MAT_OPTIONS`' ``--columns`` (with ``extra``, ``",signal=NAME,..."``) as the
    record's variable by signal."""
    return dict(item.split("=") for item in (MAT_OPTIONS[-1] + extra).split(","))


def _row(name: str, args: list[str], out: Path) -> dict[str, object]:
    p = suite.run_process(
        [sys.executable, "-m", "drillmc", "calibrate", *args, "-o", str(out), "--quiet", "--force"]
    )
    with h5py.File(out) as fit:
        attrs = dict(fit.attrs)
        runs = int(attrs["evaluations"]) + (
            int(attrs["walkers"]) * int(attrs["steps"]) if "walkers" in attrs else 0
        )
    print(f"  {name}: {p.seconds:.1f} s", file=sys.stderr, flush=True)
    return {"name": name, "seconds": p.seconds, "peak_rss": p.peak_rss, "runs": runs, **attrs}


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.calibration", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="the smallest problem (CI)")
    args = parser.parse_args()
    if args.quick:
        data, options = EXCERPT, []
    else:
        data, options = RECORD, MAT_OPTIONS
    window = ["--window", "37", "38"] if args.quick else ["--window", "37", "41"]
    extra = ["--fit", "k"] if args.quick else []
    steps = ["--steps", "30"] if args.quick else []
    print(f"record: {data}", file=sys.stderr)
    rows = []
    with tempfile.TemporaryDirectory(dir=suite.suite_tmp()) as tmp:
        out = Path(tmp)
        common = [str(data), *options, *window, *extra]
        rows.append(_row("fit", common, out / "fit.h5"))
        rows.append(_row("fit + posterior", [*common, "--posterior", *steps], out / "post.h5"))
    print(
        "| command | s | peak RSS [MB] | candidates | candidates/s | cost (Coulomb only) | "
        "stuck "
        "fraction fit / record | period [s] fit / record | peak [rad/s] fit / record |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['name']} | {r['seconds']:.0f} | {r['peak_rss'] / 1e6:.0f} | {r['runs']:,} | "
            f"{r['runs'] / r['seconds']:,.0f} | {r['cost']:.4f} ({r['cost_coulomb']:.4f}) | "
            f"{r['fitted_stuck_fraction']:.3f} / {r['measured_stuck_fraction']:.3f} | "
            f"{r['fitted_stick_slip_period']:.4f} / {r['measured_stick_slip_period']:.4f} | "
            f"{r['fitted_peak_speed']:.2f} / {r['measured_peak_speed']:.2f} |"
        )


if __name__ == "__main__":
    main()

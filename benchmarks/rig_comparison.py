"""Which model is the rig? ``python -m benchmarks.rig_comparison [--out DIR] [MODEL ...]``.

Calibrates every candidate model of ``configs/rig_*.toml`` (or the ones named) on the rig record
of Real et al. (2018), ``tests/data/175_completo_1.mat``, over the fit window 37-41 s with
the default search (the same budget rule for every model: 15 candidates a parameter, at most 200
generations, then the polish; no posterior), validates each best fit without refitting on
41-45 s, a window none of them saw, and ranks them with ``drillmc compare``, exactly as the
docs' *Which model is the rig?* page documents. Each fit is one ``drillmc calibrate`` child
process, timed (goals on the 2-core box: one 2-inertia fit within 3 minutes, five models within
15). Prints a markdown table of the seconds and peak memory of each, and the path of the
comparison (``DIR/rig.md``, ``DIR/rig.h5``, ``DIR/rig.*.png``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from benchmarks import suite
from benchmarks.calibration import MAT_OPTIONS, RECORD

ROOT = Path(__file__).resolve().parents[1]
#: The candidates, in the docs' order (configs/rig_<name>.toml).
MODELS = ("1dof", "2dof", "2dof_stribeck", "2dof_coulomb", "3dof", "field_1dof", "field_2dof")
WOB_COLUMN = ",wob=WOB_Sample_175_complete"


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.rig_comparison",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("models", nargs="*", default=MODELS, metavar="MODEL",
                        help=f"candidates to fit (default: all, {', '.join(MODELS)})")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "rig",
                        help="directory for the fits and the comparison (default: results/rig)")
    args = parser.parse_args()
    unknown = sorted(set(args.models) - set(MODELS))
    if unknown:
        parser.error(f"unknown model {', '.join(unknown)}; allowed: {', '.join(MODELS)}")
    data, options = RECORD, [*MAT_OPTIONS[:-1], MAT_OPTIONS[-1] + WOB_COLUMN]
    windows = ["--window", "37", "41", "--validate", "41", "45"]
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"record: {data}", file=sys.stderr)
    rows, fits = [], []
    for name in args.models:
        fit = args.out / f"rig_{name}.fit.h5"
        p = suite.run_process([sys.executable, "-m", "drillmc", "calibrate", str(data),
                               "-o", str(fit), *windows, *options,
                               "--model", str(ROOT / "configs" / f"rig_{name}.toml"),
                               "--quiet", "--force"])  # fmt: skip
        print(f"  rig_{name}: {p.seconds:.1f} s", file=sys.stderr, flush=True)
        rows.append((f"rig_{name}", p.seconds, p.peak_rss))
        fits.append(str(fit))
    p = suite.run_process([sys.executable, "-m", "drillmc", "compare", *fits,
                           "-o", str(args.out / "rig"), "--quiet"])  # fmt: skip
    rows.append(("compare", p.seconds, p.peak_rss))
    print("| model | wall time [s] | peak memory [GB] |\n|---|---|---|")
    for name, seconds, rss in rows:
        print(f"| {name} | {seconds:.0f} | {rss / 1e9:.2f} |")
    print(f"| all | {sum(r[1] for r in rows):.0f} | |")
    print(f"\ncomparison: {args.out / 'rig.md'}")


if __name__ == "__main__":
    main()

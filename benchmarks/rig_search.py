"""Which minimum does one search of the rig's winner find? ``python -m benchmarks.rig_search
[--candidate NAME] [--strategy S] [--generations G] [--population P] [--jobs N] SEED ...``.

The rig comparison's winner (``benchmarks.rig_comparison``) has more than one minimum on the
fit window, and one differential-evolution search lands in one of them by its seed. This
benchmark measures that: it runs one search (no restarts, then the polish) of a candidate from
each seed, with the comparison's bounds (its bit inertia from the record's lowest estimate up,
``benchmarks.rig_inertia``), on the record ``tests/data/175_completo_1.mat`` over 37-41 s,
validates each fit on 41-45 s without refitting, and prints a markdown table: seed, fit cost,
validation cost, the generations run, the seconds, and the string's inertias [kg m^2] and
springs [N m/rad] (``J_b``, ``k`` of one inertia; ``J_1``, ``J_2``, ``k_1``, ``k_2`` of two,
which tell the minima apart), with the spread of the validation costs. ``--strategy`` is
scipy's (``best1bin``, the fit's; ``currenttobest1bin``, ``rand1bin``, ...). Each seed is a
process of its own, ``--jobs`` at once, one kernel thread each.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from benchmarks.calibration import RECORD, record_columns
from benchmarks.rig_comparison import ROOT, WINDOWS, WOB_COLUMN, model_file
from benchmarks.rig_inertia import bit_inertia_bound

#: The record's variables by signal and the two windows, as the comparison gives them to
#: ``drillmc calibrate`` (``--columns``, ``--window``, ``--validate``).
COLUMNS = record_columns(WOB_COLUMN)
FIT_WINDOW = (float(WINDOWS[1]), float(WINDOWS[2]))
VALIDATION_WINDOW = (float(WINDOWS[4]), float(WINDOWS[5]))


def search(
    candidate: str, seed: int, strategy: str, generations: int, population: int
) -> dict[str, object]:
    """One search of ``candidate`` from ``seed``, validated: a row of the table."""
    import numba  # noqa: PLC0415

    numba.set_num_threads(1)
    from drillmc import calibration, validation  # noqa: PLC0415
    from drillmc.config import load_config  # noqa: PLC0415
    from drillmc.measurement import read_measurement  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as where:
        base = load_config(model_file(candidate, Path(where)))
    record = read_measurement(RECORD, columns=COLUMNS, speed_unit="rpm")
    prob = calibration.problem(
        record,
        FIT_WINDOW,
        None,
        base=base,
        bounds=bit_inertia_bound(base),
        columns=COLUMNS,
        speed_unit="rpm",
    )
    checked = validation.problem(
        record, VALIDATION_WINDOW, prob, base=base, columns=COLUMNS, speed_unit="rpm"
    )
    started = time.perf_counter()
    best = calibration.fit(
        prob, seed=seed, generations=generations, population=population, strategy=strategy
    )
    seconds = time.perf_counter() - started
    values = best.values
    string = ("J_b", "k", "J_1", "J_2", "k_1", "k_2")
    order = ", ".join(f"{n} {values[n]:.3g}" for n in string if n in values) or "-"
    return {
        "seed": seed,
        "cost": best.cost,
        "validation": validation.run(checked, best).cost,
        "generations": best.generations,
        "seconds": seconds,
        "order": order,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.rig_search",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("seeds", nargs="+", type=int, metavar="SEED")
    parser.add_argument(
        "--candidate",
        default="2dof_stribeck-bit-lag",
        help="MODEL-READING-INSTRUMENT (default 2dof_stribeck-bit-lag)",
    )
    parser.add_argument("--strategy", default="best1bin", help="scipy's (default best1bin)")
    parser.add_argument("--generations", type=int, default=200, help="at most (default 200)")
    parser.add_argument(
        "--population", type=int, default=15, help="candidates a parameter (default 15)"
    )
    parser.add_argument("--jobs", type=int, default=2, help="searches at once (default 2)")
    args = parser.parse_args()
    print(
        f"record: {RECORD.relative_to(ROOT)}; {args.candidate}, {args.strategy}, "
        f"{args.generations} generations, {args.population} a parameter",
        file=sys.stderr,
    )
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(
            pool.map(
                search,
                [args.candidate] * len(args.seeds),
                args.seeds,
                [args.strategy] * len(args.seeds),
                [args.generations] * len(args.seeds),
                [args.population] * len(args.seeds),
            )
        )
    print("| seed | fit cost | validation cost | generations | seconds | string |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['seed']} | {r['cost']:.5f} | {r['validation']:.5f} | {r['generations']} "
            f"| {r['seconds']:.0f} | {r['order']} |"
        )
    costs = [r["validation"] for r in rows if math.isfinite(r["validation"])]
    if costs:
        print(
            f"\nvalidation cost spread: {100 * (max(costs) / min(costs) - 1):.1f} % of the lowest"
        )


if __name__ == "__main__":
    main()

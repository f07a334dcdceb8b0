"""``drillmc sweep``: a grid of settings as one summary-only ensemble, analysed."""

from __future__ import annotations

import argparse
import sys
import time

from .common import complete_before, load, not_over_inputs, run_options, study_failed


def handle(args: argparse.Namespace) -> int:
    from .. import design, sweep  # noqa: PLC0415

    grid = design.parse_grids(args.grids)
    config = load(args, deterministic=args.deterministic)
    not_over_inputs(args, config, sweep.KIND)
    start = time.perf_counter()
    was_complete = complete_before(args)
    written = sweep.run(config, grid, args.output, **run_options(args))
    if (failed := study_failed(args, was_complete)) is not None:
        return failed
    if not args.quiet:
        elapsed = time.perf_counter() - start
        rows = grid.rows(config.n_samples)
        shape = " x ".join(map(str, grid.shape))
        if was_complete:
            print(
                f"{args.output} ({shape} cells x {config.n_samples} samples) was already "
                f"complete: no sample was run; wrote its analysis {written} again from it in "
                f"{elapsed:.1f} s",
                file=sys.stderr,
            )
        else:
            print(
                f"wrote {args.output} ({shape} cells x {config.n_samples} samples) and "
                f"{written} in {elapsed:.1f} s ({rows / elapsed:.0f} samples/s)",
                file=sys.stderr,
            )
    if "top.kind" in grid.keys and not args.quiet:  # the kinds against each other: the report
        print(sweep.kinds_report(*sweep.load(args.output)), end="")
    return 0

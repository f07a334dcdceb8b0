"""``drillmc sensitivity``: Sobol indices of the summaries, one ensemble."""

from __future__ import annotations

import argparse
import sys
import time

from .common import complete_before, load, not_over_inputs, run_options, study_failed


def handle(args: argparse.Namespace) -> int:
    from .. import sensitivity  # noqa: PLC0415

    config = load(args, samples=sensitivity.DEFAULT_SAMPLES)
    not_over_inputs(args, config, sensitivity.KIND)
    start = time.perf_counter()
    was_complete = complete_before(args)
    written = sensitivity.run(config, args.output, **run_options(args))
    if (failed := study_failed(args, was_complete)) is not None:
        return failed
    if not args.quiet:
        elapsed = time.perf_counter() - start
        print(sensitivity.table(sensitivity.load(args.output)))
        if was_complete:
            print(
                f"{args.output} was already complete: no sample was run; wrote its indices "
                f"{written} again from it in {elapsed:.1f} s",
                file=sys.stderr,
            )
        else:
            print(f"wrote {args.output} and {written} in {elapsed:.1f} s", file=sys.stderr)
    return 0

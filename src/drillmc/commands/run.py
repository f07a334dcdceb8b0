"""``drillmc run``: one ensemble into an HDF5 file."""

from __future__ import annotations

import argparse
import sys
import time

from .common import complete_before, every_sample_failed, load, not_over_inputs, run_options


def handle(args: argparse.Namespace) -> int:
    from .. import ensemble  # noqa: PLC0415  (keeps `drillmc --help` fast)

    config = load(args, parameter_table=args.parameters, deterministic=args.deterministic)
    not_over_inputs(args, config)
    start = time.perf_counter()
    was_complete = complete_before(args)
    result = ensemble.run(config, args.output, **run_options(args))
    failed = int((result.summary["nonfinite"] != 0).sum())
    result.close()
    elapsed = time.perf_counter() - start
    n = config.n_samples
    if failed == n and not was_complete:
        return every_sample_failed(n, args.output)
    if not args.quiet and was_complete:
        print(
            f"{args.output} ({config.n_samples} samples x {config.n_times} times) was already "
            "complete: nothing was run and the file is as it was (--force runs it again)",
            file=sys.stderr,
        )
    elif not args.quiet:
        excluded = (
            f"; {failed} of them left the finite range (summary/nonfinite)" if failed else ""
        )
        print(
            f"wrote {args.output}: {n} samples x {config.n_times} times in {elapsed:.1f} s "
            f"({n / elapsed:.0f} samples/s){excluded}",
            file=sys.stderr,
        )
    return 0

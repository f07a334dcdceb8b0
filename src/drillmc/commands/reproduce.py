"""``drillmc reproduce``: the paper's study, figures and report in one directory."""

from __future__ import annotations

import argparse
import sys
import time

from ..errors import ConfigError
from .common import run_bar


def handle(args: argparse.Namespace) -> int:
    from .. import plots, report  # noqa: PLC0415

    if args.format not in plots.FORMATS:
        raise ConfigError("--format", f"{args.format!r}; choose one of {', '.join(plots.FORMATS)}")
    if args.samples is not None and args.samples < 1:
        raise ConfigError("--samples", f"{args.samples} is not a positive whole number")
    if not args.force:
        for shape in report.SHAPES + (() if args.paper_only else report.STUDIES):
            existing = args.output / f"{shape}.h5"
            if existing.exists():
                raise ConfigError(
                    "--output", f"{str(existing)!r} exists; use --force to overwrite it"
                )
    start = time.perf_counter()
    rows = report.reproduce(
        args.output,
        args.samples,
        seed=args.seed,
        force=args.force,
        progress=run_bar(args.quiet),  # a bar a run
        fmt=args.format,
        paper_only=args.paper_only,
        compression=args.compression,
    )
    if not args.quiet:
        print(report.table(rows))
        print(
            f"\nwrote {args.output}/report.md in {time.perf_counter() - start:.1f} s",
            file=sys.stderr,
        )
    return 0

"""``drillmc compare``: validated fits ranked."""

from __future__ import annotations

import argparse
import sys

from .common import progress_bar


def handle(args: argparse.Namespace) -> int:
    from .. import compare  # noqa: PLC0415

    bar = progress_bar(args.quiet, "compare", "step", terminal_only=False)  # on a pipe too
    written = compare.compare(args.fits, args.output, fmt=args.format, progress=bar)
    if not args.quiet:
        print(
            f"wrote {written['md']}, {written['h5']} and {len(compare.FIGURES)} figures",
            file=sys.stderr,
        )
    return 0

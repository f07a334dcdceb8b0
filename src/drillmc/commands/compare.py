"""``drillmc compare``: validated fits ranked."""

from __future__ import annotations

import argparse
import sys


def handle(args: argparse.Namespace) -> int:
    from .. import compare  # noqa: PLC0415

    written = compare.compare(args.fits, args.output, fmt=args.format,
                              progress=not args.quiet)  # fmt: skip
    if not args.quiet:
        print(f"wrote {written['md']}, {written['h5']} and {len(compare.FIGURES)} figures",
              file=sys.stderr)  # fmt: skip
    return 0

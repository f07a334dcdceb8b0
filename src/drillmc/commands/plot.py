"""``drillmc plot``: the figures of a result, a study or a fit."""

from __future__ import annotations

import argparse
import sys


def handle(args: argparse.Namespace) -> int:
    from .. import drawing  # noqa: PLC0415

    written = drawing.plot_files(args.files, args.output, fmt=args.format, compare=args.compare)
    if not args.quiet:
        print(f"wrote {len(written)} figures into {args.output}", file=sys.stderr)
    return 0

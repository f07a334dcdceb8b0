"""``drillmc verify``: a file checked byte by byte."""

from __future__ import annotations

import argparse

from .common import progress_bar


def handle(args: argparse.Namespace) -> int:
    from ..verify import verify_or_raise  # noqa: PLC0415

    report = verify_or_raise(args.file, progress=progress_bar(args.quiet, "verify", "block"))
    if not args.quiet:
        print(f"{args.file}: OK: " + "; ".join(report.checked))
    return 0

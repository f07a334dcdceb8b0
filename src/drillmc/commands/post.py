"""``drillmc post``: a result's envelopes and statistics into ``OUT.post.h5``."""

from __future__ import annotations

import argparse
import sys


def handle(args: argparse.Namespace) -> int:
    from .. import post  # noqa: PLC0415
    from ..files import check_not_input  # noqa: PLC0415

    if args.file.name:  # no name: refused by post_file as not a regular file
        check_not_input([post.analysis_path(args.file)], [args.file])
    levels = tuple(args.levels) if args.levels else post.DEFAULT_LEVELS
    analysis = post.post_file(args.file, levels)
    if not args.quiet:
        before, after = analysis.stick_slip_fraction
        print(
            f"wrote {post.analysis_path(args.file)} for {analysis.n_valid} samples "
            f"({analysis.n_nonfinite} non-finite excluded); stick-slip before t1 "
            f"{100 * before:.2f} %, after t2 {100 * after:.2f} %",
            file=sys.stderr,
        )
        if analysis.bit_speed_mean is None:
            print(
                "a summary-only run: no envelopes, means or P(stuck) against time (they need "
                "the trajectories: output.trajectories = true)",
                file=sys.stderr,
            )
    return 0

"""What the commands that run an ensemble share: their configuration from the shared options,
the check that no output is an input, ``drillmc.run``'s options, and the one line that says a
run's every sample failed."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError, DrillmcError


def load(args: argparse.Namespace, *, samples: int | None = None, **extra):
    """The configuration of a command that runs an ensemble, its shared options checked."""
    from ..config import load_config  # noqa: PLC0415

    if args.threads is not None and args.threads < 1:
        raise ConfigError("--threads", f"{args.threads} is not a positive whole number")
    if args.force and args.resume:
        raise ConfigError("--resume", "cannot be combined with --force (which starts over)")
    return load_config(args.config, overrides=args.overrides,
                       samples=args.samples if args.samples is not None else samples,
                       seed=args.seed, **extra)  # fmt: skip


def every_sample_failed(n: int, output: Path) -> int:
    """Say that a run's every sample left the finite range, and fail: a file of NaN is no
    result (1: the run was made, unlike a refused input's 2, which leaves nothing behind)."""
    print(f"drillmc: error: every one of the {n} samples left the finite range (each is "
          f"flagged summary/nonfinite in {output}, which holds no finite trajectory): the "
          "configuration's values or initial state are beyond what the model can integrate",
          file=sys.stderr)  # fmt: skip
    return 1


def study_failed(args: argparse.Namespace, was_complete: bool) -> int | None:
    """:func:`every_sample_failed` for a study's run file, if every row of it failed."""
    if was_complete:
        return None
    import numpy as np  # noqa: PLC0415

    from ..store import open_result  # noqa: PLC0415

    with open_result(args.output) as result:
        flagged = np.asarray(result.summary["nonfinite"]) != 0
    return every_sample_failed(flagged.size, args.output) if flagged.all() else None


def complete_before(args: argparse.Namespace) -> bool:
    """Whether ``--resume`` finds the output already complete (then the run computes nothing:
    :func:`drillmc.run` returns the file as it is, after checking it is the same run)."""
    if not args.resume or not args.output.is_file():
        return False
    from ..store import open_result  # noqa: PLC0415

    try:
        with open_result(args.output) as result:
            return result.complete
    except DrillmcError:
        return False  # not a result: the run's own refusal says so


def not_over_inputs(args: argparse.Namespace, config, *analyses: str) -> None:
    """Refuse an ensemble's output (its file, its ``.partial``, its study's analysis file)
    that is one of its inputs: the configuration, a parameter table, a measured drive."""
    from ..files import check_not_input  # noqa: PLC0415
    from ..sidecar import sidecar_path  # noqa: PLC0415
    from ..store import partial_path  # noqa: PLC0415

    out = args.output
    inputs = [args.config, getattr(args, "parameters", None),
              *(p.file for p in config.parameters.values() if isinstance(getattr(p, "file",
                                                                                 None), str)),
              config.drive.file if config.drive is not None else None]  # fmt: skip
    derived = [partial_path(out), *(sidecar_path(out, k) for k in analyses)] if out.name else []
    check_not_input([out, *derived], inputs)  # no name (-o ""): refused by the run's checks


def run_options(args: argparse.Namespace) -> dict:
    return {"force": args.force, "resume": args.resume,
            "progress": False if args.quiet else None, "threads": args.threads,
            "scheduler": args.scheduler}  # fmt: skip

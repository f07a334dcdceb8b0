"""The ``drillmc`` command: thin argument parsing over the Python API.

A user's mistake (:class:`~drillmc.errors.DrillmcError`) becomes one line on stderr and exit
status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ._version import __version__
from .errors import DrillmcError


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except DrillmcError as exc:
        print(f"drillmc: error: {exc}", file=sys.stderr)
        return 2


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drillmc",
        description="Monte Carlo ensembles of drill-string stick-slip through a rock transition.",
    )
    parser.add_argument("--version", action="version", version=f"drillmc {__version__}")
    commands = parser.add_subparsers(title="commands", required=True, metavar="COMMAND")

    run = commands.add_parser(
        "run",
        help="run an ensemble from a TOML configuration into an HDF5 file",
        description="Run the ensemble a TOML configuration describes and write it to an HDF5 "
        "file, chunk by chunk. Every setting defaults to the paper's value.",
    )
    run.add_argument("config", type=Path, help="TOML configuration (e.g. configs/paper_step.toml)")
    run.add_argument("-o", "--output", type=Path, required=True, help="HDF5 file to write")
    run.add_argument("--samples", type=int, metavar="N", help="number of Monte Carlo samples")
    run.add_argument("--seed", type=int, metavar="S", help="seed of the parameter matrix")
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a setting by its dotted key, e.g. parameters.c_b=0.003 or "
        "parameters.T_cb1.std=0.2 (repeatable; the value is TOML, a bare word is a string)",
    )
    run.add_argument(
        "--parameters",
        type=Path,
        metavar="TABLE.csv",
        help="CSV table (header of parameter names, one row per sample) whose columns replace "
        "the configured parameters; the run has one sample per row",
    )
    run.add_argument(
        "--deterministic",
        action="store_true",
        help="one sample, every random parameter at its mean (a uniform at its midpoint)",
    )
    run.add_argument("--force", action="store_true", help="overwrite an existing output file")
    run.add_argument("--quiet", action="store_true", help="no progress bar, no closing line")
    run.add_argument("--threads", type=int, metavar="N", help="kernel threads (default: all)")
    run.set_defaults(func=_run)
    return parser


def _run(args: argparse.Namespace) -> int:
    from . import ensemble  # noqa: PLC0415  (keeps `drillmc --help` fast)
    from .config import load_config  # noqa: PLC0415
    from .errors import ConfigError  # noqa: PLC0415

    if args.threads is not None and args.threads < 1:
        raise ConfigError("--threads", f"{args.threads} is not a positive whole number")
    config = load_config(
        args.config,
        overrides=args.overrides,
        samples=args.samples,
        seed=args.seed,
        parameter_table=args.parameters,
        deterministic=args.deterministic,
    )
    start = time.perf_counter()
    result = ensemble.run(
        config,
        args.output,
        force=args.force,
        progress=False if args.quiet else None,
        threads=args.threads,
    )
    result.close()
    elapsed = time.perf_counter() - start
    if not args.quiet:
        n = config.n_samples
        print(
            f"wrote {args.output}: {n} samples x {config.n_times} times in {elapsed:.1f} s "
            f"({n / elapsed:.0f} samples/s)",
            file=sys.stderr,
        )
    return 0

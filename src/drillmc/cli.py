"""The ``drillmc`` command: thin argument parsing over the Python API.

A user's mistake (:class:`~drillmc.errors.DrillmcError`) becomes one line on stderr and exit
status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import shlex
import signal
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from ._version import __version__
from .errors import ConfigError, DrillmcError

#: ``drillmc calibrate``'s default --fit (drillmc.calibration.DEFAULT_FIT, not imported here so
#: that ``--help`` stays fast; a test keeps the two equal).
CALIBRATION_FIT = ("J_b", "k", "c", "c_b", "gamma_b", "T_sb1", "T_cb1")


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv
    try:
        with _signals_interrupt():
            try:
                return args.func(args)
            except Interrupted as exc:  # further signals are ignored while this is reported
                return _interrupted(exc, args)
    except DrillmcError as exc:
        print(f"drillmc: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `drillmc info F | head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


def build_parser() -> argparse.ArgumentParser:
    """The ``drillmc`` argument parser, one subparser per command: what ``main`` parses, and
    what the documentation's command reference is generated from (:mod:`drillmc.reference`)."""
    return _parser()


class _Parser(argparse.ArgumentParser):
    """argparse's parser, but a value such as ``-inf``, ``-nan`` or ``-1e3`` after an option is
    its value (a window ``--window -inf 39``, refused by its own check), not an unknown option:
    argparse takes only ``-1`` and ``-1.5`` as negative numbers. The commands' subparsers are of
    this class too."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER


#: What a negative number looks like on the command line (no option of drillmc's does).
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)(e[+-]?\d+)?$|^-(inf|infinity|nan)$",
                             re.IGNORECASE)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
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
    _ensemble_options(
        run,
        samples="number of Monte Carlo samples",
        deterministic="one sample, every random parameter at its mean (a uniform at its "
        "midpoint)",
    )
    run.add_argument(
        "--parameters",
        type=Path,
        metavar="TABLE.csv",
        help="CSV table (header of parameter names, one row per sample) whose columns replace "
        "the configured parameters; the run has one sample per row",
    )
    run.set_defaults(func=_run)

    sweep = commands.add_parser(
        "sweep",
        help="a stability map: a grid of settings as one summary-only ensemble, analysed",
        description="Run every cell of a grid of settings with N samples each and the same seed "
        "(common random numbers: cell (i, j) equals `drillmc run CONFIG --set KEY_1=V_i --set "
        "KEY_2=V_j --samples N` sample for sample) as one summary-only ensemble into MAP.h5, "
        "then write its per-cell statistics into MAP.sweep.h5 beside it.",
    )
    sweep.add_argument(
        "--grid",
        dest="grids",
        action="append",
        required=True,
        metavar="KEY=SPEC",
        help="an axis of the grid: a numeric dotted setting (parameters.Omega, "
        "parameters.T_sb1.mean, top.k_p, bit.gamma_b, string.k[1], string.sections[0].length, "
        "simulation.dt, ...) and its values, START:STOP:N (N values, "
        "both ends included), log:START:STOP:N or a comma list (repeatable: one axis each)",
    )
    _ensemble_options(sweep, samples="samples per cell",
                      deterministic="one sample per cell, every random parameter at its mean")
    sweep.set_defaults(func=_sweep)

    sensitivity = commands.add_parser(
        "sensitivity",
        help="Sobol indices of every summary with respect to every random parameter",
        description="Estimate the first-order and total Sobol indices of every per-sample "
        "summary with respect to every random parameter (Saltelli 2010, scipy.stats."
        "sobol_indices), with 95 %% bootstrap intervals: the N (d + 2) runs are one "
        "summary-only ensemble into S.h5, the indices go into S.sensitivity.h5 beside it.",
    )
    _ensemble_options(sensitivity, samples="N, rows of each Saltelli matrix (a power of 2, at "
                      "least 2; default 256)")  # fmt: skip
    sensitivity.set_defaults(func=_sensitivity)

    info = commands.add_parser(
        "info",
        help="describe a result file: shape, configuration, completeness, what --resume would do",
        description="Describe a result file, or the interrupted run of it (OUT.h5.partial).",
    )
    info.add_argument(
        "file", type=Path, help="HDF5 file written by `drillmc run` (or an analysis file)"
    )
    info.set_defaults(func=_info)

    verify = commands.add_parser(
        "verify",
        help="check every block's CRC32 and a file's structure (e.g. after a copy)",
        description="Read every block of a result file and check its CRC32, its structure "
        "against its stored configuration and its parameters against its seed; for an analysis "
        "file (OUT.post.h5), check it and that its source still matches, then the source. Exit "
        "status 0 if sound, 2 with what is wrong where.",
    )
    verify.add_argument("file", type=Path, help="result (OUT.h5) or analysis (OUT.post.h5) file")
    verify.add_argument("--quiet", action="store_true", help="no progress bar; print only errors")
    verify.set_defaults(func=_verify)

    post = commands.add_parser(
        "post",
        help="post-process a complete run into OUT.post.h5 beside it",
        description="Compute percentile envelopes, mean and standard deviation, mean-square "
        "convergence and stick-slip statistics of a complete run OUT.h5 and write them into "
        "OUT.post.h5 beside it (replacing an earlier one whole once the new one is complete). "
        "The result file is only read.",
    )
    post.add_argument("file", type=Path, help="HDF5 file written by `drillmc run`")
    post.add_argument(
        "--levels",
        type=float,
        nargs="+",
        metavar="PERCENT",
        help="envelope levels in percent (default: 0.5 50 99.5, the 99 %% envelope and median)",
    )
    post.add_argument("--quiet", action="store_true", help="print nothing")
    post.set_defaults(func=_post)

    plot = commands.add_parser(
        "plot",
        help="draw the paper's figures from one or more runs",
        description="Draw convergence (Fig. 4), bit-speed and torque envelopes (Fig. 5, 6), "
        "the probability of being stuck, and per-sample distributions.",
    )
    plot.add_argument("files", type=Path, nargs="+", help="HDF5 files written by `drillmc run`")
    plot.add_argument("-o", "--output", type=Path, default=Path("."), help="directory for figures")
    plot.add_argument("--format", default="png", help="png (default), pdf or svg")
    plot.add_argument(
        "--compare", action="store_true", help="overlay the runs on common axes (step vs linear)"
    )
    plot.add_argument("--quiet", action="store_true", help="print nothing")
    plot.set_defaults(func=_plot)

    calibrate = commands.add_parser(
        "calibrate",
        help="fit the model to a measured record (a test rig), optionally with its posterior",
        description="Fit the model, driven by the record's measured top speed, to its bit speed "
        "and torque on bit over a window: the cost weighs the 10 Hz low-passed bit speed and "
        "the hysteresis cycle (torque on bit against bit speed) equally; each generation of "
        "differential evolution is one ensemble through the kernel. Writes FIT.h5: the best "
        "fit, its cost and the best constant-friction model's, the fitted configuration "
        "(root attribute config), the measured and the fitted signals; with --posterior the "
        "emcee posterior and its predictive envelope. DATA is a CSV (time, top_speed, "
        "bit_speed, torque_on_bit in SI units) or a MATLAB .mat record (--columns).",
    )
    calibrate.add_argument("data", type=Path, help="the record: CSV or .mat")
    calibrate.add_argument("-o", "--output", type=Path, required=True, help="FIT.h5 to write")
    calibrate.add_argument("--window", type=float, nargs=2, required=True, metavar=("T0", "T1"),
                           help="the record's time span to fit [s], e.g. 37 41; it must hold "
                           "a whole stick-slip cycle of the record: two starts of a stuck "
                           "spell of its 10 Hz low-passed bit speed")  # fmt: skip
    calibrate.add_argument(
        "--validate", type=float, nargs=2, metavar=("T0", "T1"),
        help="after the fit, run the best fit (no refit) on this window of the record [s], "
        "from its last break-away before T0, and store it as /validate/data, /validate/fit "
        "with its cost and figures of merit; it must hold a whole stick-slip cycle and may "
        "not overlap --window",
    )  # fmt: skip
    calibrate.add_argument(
        "--fit", metavar="NAMES",
        help=f"comma-separated parameters to fit (default {','.join(CALIBRATION_FIT)}; with "
        "--model a chain's J, k, c of its last two inertias, c_b, its law's parameters, T_sb1 "
        "and T_cb1 where the law has them); the others keep the paper's (the model's) values",
    )  # fmt: skip
    calibrate.add_argument(
        "--model", type=Path, metavar="MODEL.toml",
        help="the model to fit (any of the layer: its [string], [top], [bit] and parameters "
        "the starting point and the fixed values); a driven top is run at the record's top "
        "speed, the record has no motor side; a field law follows the record's wob "
        "(default: the paper's)",
    )  # fmt: skip
    calibrate.add_argument(
        "--bounds", action="append", default=[], metavar="NAME=LO:HI",
        help="search bounds of a fitted parameter in its units (repeatable; defaults: the "
        "calibration how-to)",
    )  # fmt: skip
    calibrate.add_argument(
        "--posterior", action="store_true",
        help="also sample the Bayesian posterior (emcee; drillmc[calibrate])",
    )  # fmt: skip
    calibrate.add_argument(
        "--steps", type=int, metavar="N",
        help="posterior steps per walker (default 1200; the first third are burn-in)",
    )  # fmt: skip
    calibrate.add_argument("--seed", type=int, default=0, metavar="S",
                           help="seed of the search and the sampler, 0 to 2^64 - 1 (default "
                           "0)")  # fmt: skip
    calibrate.add_argument(
        "--columns", metavar="MAP",
        help="the record's variable names: time=NAME,top_speed=NAME,bit_speed=NAME,"
        "torque_on_bit=NAME, and wob=NAME for its weight on bit [N] (those left out are named "
        "as themselves; a CSV's wob column is read as it is)",
    )  # fmt: skip
    calibrate.add_argument("--speed-unit", default="rad/s", choices=("rad/s", "rpm"),
                           help="the record's unit of both speeds (default rad/s)")  # fmt: skip
    calibrate.add_argument("--force", action="store_true", help="overwrite an existing FIT.h5")
    calibrate.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    calibrate.add_argument("--threads", type=int, metavar="N",
                           help="kernel threads (default: all)")  # fmt: skip
    calibrate.set_defaults(func=_calibrate)

    compare = commands.add_parser(
        "compare",
        help="calibrated models side by side, ranked on their validation window",
        description="Compare validated fits (`drillmc calibrate ... --validate T0 T1`) of one "
        "record, fit window and validation window: one table of the models (parameters fitted "
        "and their count, cost on the fit and on the validation window, AIC and BIC of the "
        "posterior's Gaussian likelihood, the figures of merit of record and models), ranked "
        "by the cost on the validation window, into CMP.md and CMP.h5, with the figures "
        "CMP.cycles, CMP.signals and CMP.ranking.",
    )
    compare.add_argument("fits", type=Path, nargs="+", metavar="FIT.h5",
                         help="validated fit files of the same record and windows")  # fmt: skip
    compare.add_argument("-o", "--output", type=Path, required=True, metavar="CMP",
                         help="writes CMP.md, CMP.h5 and CMP.<figure>.<format>; an earlier "
                         "comparison of the same fits is replaced, anything else there is "
                         "refused")  # fmt: skip
    compare.add_argument("--format", default="png", help="figures: png (default), pdf or svg")
    compare.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    compare.set_defaults(func=_compare)

    modes = commands.add_parser(
        "modes",
        help="the string's undamped natural frequencies [Hz] and mode shapes",
        description="The undamped natural frequencies [Hz] and mode shapes of the string a "
        "configuration describes, at the mean of every parameter: a driven top ([top] kind "
        "torque or pi) is a free inertia (its controller is not a spring), a prescribed speed a "
        "clamp. A free top has a rigid mode at 0 Hz.",
    )
    modes.add_argument("config", type=Path, nargs="?", metavar="CONFIG",
                       help="TOML configuration (default: the paper's)")  # fmt: skip
    modes.add_argument("--set", dest="overrides", action="append", default=[],
                       metavar="KEY=VALUE", help="override a setting (repeatable)")  # fmt: skip
    modes.add_argument("--modes", type=int, default=None, metavar="N",
                       help="show the lowest N modes (default: all)")  # fmt: skip
    modes.add_argument("--plot", default=None, metavar="FIGURE.png",
                       help="draw the mode shapes into this figure file, e.g. modes.png (its "
                       "suffix the format: .png, .pdf or .svg)")  # fmt: skip
    modes.set_defaults(func=_modes)

    reproduce = commands.add_parser(
        "reproduce",
        help="reproduce the paper (both transitions, figures, report) and go beyond it",
        description="Run both paper configurations into DIR/step.h5 and DIR/linear.h5, "
        "post-process them, draw every figure into DIR and write DIR/report.md; then a "
        "stability map over Omega x T_sb1.mean (DIR/map.h5) and the Sobol indices of the six "
        "random parameters (DIR/sobol.h5), with figures and a section of the report.",
    )
    reproduce.add_argument(
        "-o", "--output", type=Path, default=Path("paper"), help="directory (default: paper)"
    )
    reproduce.add_argument(
        "--samples", type=int, metavar="N", help="samples per shape (default: 10000)"
    )
    reproduce.add_argument("--seed", type=int, metavar="S",
                           help="seed of the parameter matrix, 0 to 2^64 - 1")  # fmt: skip
    reproduce.add_argument("--format", default="png", help="png (default), pdf or svg")
    reproduce.add_argument(
        "--compression", choices=("gzip", "none"), default="gzip",
        help="output.compression of DIR/step.h5 and DIR/linear.h5, which hold every sample's "
        "trajectories: gzip (default, lossless: the same results; about 120 MB a file at "
        "10,000 samples) or none (830 MB a file, written faster)",
    )  # fmt: skip
    reproduce.add_argument("--force", action="store_true", help="overwrite existing runs in DIR")
    reproduce.add_argument(
        "--paper-only",
        action="store_true",
        help="only the paper's study: skip the stability map and the Sobol indices",
    )
    reproduce.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    reproduce.set_defaults(func=_reproduce)
    return parser


def _ensemble_options(
    parser: argparse.ArgumentParser, *, samples: str, deterministic: str | None = None
) -> None:
    """The arguments every command that runs an ensemble shares, meaning the same in each
    (``--deterministic`` where its help is given)."""
    parser.add_argument("config", type=Path, help="TOML configuration (configs/paper_step.toml)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="HDF5 file to write")
    parser.add_argument("--samples", type=int, metavar="N", help=samples)
    parser.add_argument("--seed", type=int, metavar="S",
                        help="seed of the parameter matrix, 0 to 2^64 - 1")  # fmt: skip
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a setting by its dotted key, e.g. parameters.c_b=0.003 or "
        "parameters.T_cb1.std=0.2 (repeatable; the value is TOML, a bare word is a string)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="overwrite an existing output file (or an interrupted run of it)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted run into the same file (same configuration); does "
        "nothing if the file is complete, starts the run if there is none",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no closing line")
    parser.add_argument("--threads", type=int, metavar="N", help="kernel threads (default: all)")
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the blocks on a Dask cluster: a scheduler address (tcp://host:8786), or "
        "local[:N] for a local cluster of N worker processes (needs drillmc[dask])",
    )
    if deterministic is not None:
        parser.add_argument("--deterministic", action="store_true", help=deterministic)


def _load(args: argparse.Namespace, *, samples: int | None = None, **extra):
    """The configuration of a command that runs an ensemble, its shared options checked."""
    from .config import load_config  # noqa: PLC0415
    from .errors import ConfigError  # noqa: PLC0415

    if args.threads is not None and args.threads < 1:
        raise ConfigError("--threads", f"{args.threads} is not a positive whole number")
    if args.force and args.resume:
        raise ConfigError("--resume", "cannot be combined with --force (which starts over)")
    return load_config(args.config, overrides=args.overrides,
                       samples=args.samples if args.samples is not None else samples,
                       seed=args.seed, **extra)  # fmt: skip


def _every_sample_failed(n: int, output: Path) -> int:
    """Say that a run's every sample left the finite range, and fail: a file of NaN is no
    result (1: the run was made, unlike a refused input's 2, which leaves nothing behind)."""
    print(f"drillmc: error: every one of the {n} samples left the finite range (each is "
          f"flagged summary/nonfinite in {output}, which holds no finite trajectory): the "
          "configuration's values or initial state are beyond what the model can integrate",
          file=sys.stderr)  # fmt: skip
    return 1


def _study_failed(args: argparse.Namespace, was_complete: bool) -> int | None:
    """:func:`_every_sample_failed` for a study's run file, if every row of it failed."""
    if was_complete:
        return None
    import numpy as np  # noqa: PLC0415

    from .store import open_result  # noqa: PLC0415

    with open_result(args.output) as result:
        flagged = np.asarray(result.summary["nonfinite"]) != 0
    return _every_sample_failed(flagged.size, args.output) if flagged.all() else None


def _complete_before(args: argparse.Namespace) -> bool:
    """Whether ``--resume`` finds the output already complete (then the run computes nothing:
    :func:`drillmc.run` returns the file as it is, after checking it is the same run)."""
    if not args.resume or not args.output.is_file():
        return False
    from .store import open_result  # noqa: PLC0415

    try:
        with open_result(args.output) as result:
            return result.complete
    except DrillmcError:
        return False  # not a result: the run's own refusal says so


def _not_over_inputs(args: argparse.Namespace, config, *analyses: str) -> None:
    """Refuse an ensemble's output (its file, its ``.partial``, its study's analysis file)
    that is one of its inputs: the configuration, a parameter table, a measured drive."""
    from .files import check_not_input  # noqa: PLC0415
    from .sidecar import sidecar_path  # noqa: PLC0415
    from .store import partial_path  # noqa: PLC0415

    out = args.output
    inputs = [args.config, getattr(args, "parameters", None),
              *(p.file for p in config.parameters.values() if isinstance(getattr(p, "file",
                                                                                 None), str)),
              config.drive.file if config.drive is not None else None]  # fmt: skip
    derived = [partial_path(out), *(sidecar_path(out, k) for k in analyses)] if out.name else []
    check_not_input([out, *derived], inputs)  # no name (-o ""): refused by the run's checks


def _run_options(args: argparse.Namespace) -> dict:
    return {"force": args.force, "resume": args.resume,
            "progress": False if args.quiet else None, "threads": args.threads,
            "scheduler": args.scheduler}  # fmt: skip


def _sweep(args: argparse.Namespace) -> int:
    from . import design, sweep  # noqa: PLC0415

    grid = design.parse_grids(args.grids)
    config = _load(args, deterministic=args.deterministic)
    _not_over_inputs(args, config, sweep.KIND)
    start = time.perf_counter()
    was_complete = _complete_before(args)
    written = sweep.run(config, grid, args.output, **_run_options(args))
    if (failed := _study_failed(args, was_complete)) is not None:
        return failed
    if not args.quiet:
        elapsed = time.perf_counter() - start
        rows = grid.rows(config.n_samples)
        shape = " x ".join(map(str, grid.shape))
        if was_complete:
            print(f"{args.output} ({shape} cells x {config.n_samples} samples) was already "
                  f"complete: no sample was run; wrote its analysis {written} again from it in "
                  f"{elapsed:.1f} s", file=sys.stderr)  # fmt: skip
        else:
            print(f"wrote {args.output} ({shape} cells x {config.n_samples} samples) and "
                  f"{written} in {elapsed:.1f} s ({rows / elapsed:.0f} samples/s)",
                  file=sys.stderr)  # fmt: skip
    return 0


def _sensitivity(args: argparse.Namespace) -> int:
    from . import sensitivity  # noqa: PLC0415

    config = _load(args, samples=sensitivity.DEFAULT_SAMPLES)
    _not_over_inputs(args, config, sensitivity.KIND)
    start = time.perf_counter()
    was_complete = _complete_before(args)
    written = sensitivity.run(config, args.output, **_run_options(args))
    if (failed := _study_failed(args, was_complete)) is not None:
        return failed
    if not args.quiet:
        elapsed = time.perf_counter() - start
        print(sensitivity.table(sensitivity.load(args.output)))
        if was_complete:
            print(f"{args.output} was already complete: no sample was run; wrote its indices "
                  f"{written} again from it in {elapsed:.1f} s", file=sys.stderr)  # fmt: skip
        else:
            print(f"wrote {args.output} and {written} in {elapsed:.1f} s", file=sys.stderr)
    return 0


def _run(args: argparse.Namespace) -> int:
    from . import ensemble  # noqa: PLC0415  (keeps `drillmc --help` fast)

    config = _load(args, parameter_table=args.parameters, deterministic=args.deterministic)
    _not_over_inputs(args, config)
    start = time.perf_counter()
    was_complete = _complete_before(args)
    result = ensemble.run(config, args.output, **_run_options(args))
    failed = int((result.summary["nonfinite"] != 0).sum())
    result.close()
    elapsed = time.perf_counter() - start
    n = config.n_samples
    if failed == n and not was_complete:
        return _every_sample_failed(n, args.output)
    if not args.quiet and was_complete:
        print(f"{args.output} ({config.n_samples} samples x {config.n_times} times) was already "
              "complete: nothing was run and the file is as it was (--force runs it again)",
              file=sys.stderr)  # fmt: skip
    elif not args.quiet:
        excluded = f"; {failed} of them left the finite range (summary/nonfinite)" if failed \
            else ""  # fmt: skip
        print(
            f"wrote {args.output}: {n} samples x {config.n_times} times in {elapsed:.1f} s "
            f"({n / elapsed:.0f} samples/s){excluded}",
            file=sys.stderr,
        )
    return 0


def _post(args: argparse.Namespace) -> int:
    from . import post  # noqa: PLC0415
    from .files import check_not_input  # noqa: PLC0415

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


def _plot(args: argparse.Namespace) -> int:
    from . import plots  # noqa: PLC0415

    written = plots.plot_files(args.files, args.output, fmt=args.format, compare=args.compare)
    if not args.quiet:
        print(f"wrote {len(written)} figures into {args.output}", file=sys.stderr)
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from . import plots, report  # noqa: PLC0415
    from .errors import ConfigError  # noqa: PLC0415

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
        progress=False if args.quiet else None,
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


class Interrupted(KeyboardInterrupt):
    """A command stopped by a signal (SIGINT, SIGTERM)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def _signals_interrupt() -> Iterator[None]:
    """Turn the first SIGINT or SIGTERM into :class:`Interrupted` in the main thread, and ignore
    any after it (a second Ctrl-C while the first is being cleaned up would leave a traceback,
    or half of the clean-up) until the process exits; without a signal the previous handlers
    come back on leaving."""
    interrupted = False

    def handler(signum: int, frame: object) -> None:
        nonlocal interrupted
        interrupted = True
        for sig in previous:
            signal.signal(sig, signal.SIG_IGN)
        raise Interrupted(signum)

    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in previous:
        signal.signal(sig, handler)
    try:
        yield
    finally:
        if not interrupted:
            for sig, old in previous.items():
                signal.signal(sig, old)


def _interrupted(exc: Interrupted, args: argparse.Namespace) -> int:
    name = signal.Signals(exc.signum).name
    if args.func in (_run, _sweep, _sensitivity):
        from .sidecar import study_analysis  # noqa: PLC0415
        from .store import output_state  # noqa: PLC0415

        kept = [a for a in args.argv if a not in ("--force", "--resume")]
        again = "drillmc " + " ".join(shlex.quote(a) for a in kept) + " --resume"
        try:
            state = output_state(args.output, analysis=study_analysis)
            saved = f"{state.samples_done} of {state.n_samples} samples are saved in {state.file}"
        except DrillmcError:
            saved = "no sample was saved yet"
        print(f"drillmc: interrupted by {name}; {saved}; continue with: {again}", file=sys.stderr)
    else:
        print(f"drillmc: interrupted by {name}; every complete file is as it was",
              file=sys.stderr)  # fmt: skip
    return 128 + exc.signum


def _calibrate(args: argparse.Namespace) -> int:
    from . import calibration  # noqa: PLC0415
    from .config import check_seed  # noqa: PLC0415
    from .errors import ConfigError  # noqa: PLC0415
    from .measurement import read_measurement  # noqa: PLC0415

    base = None
    if args.model is not None:
        from .config import load_config  # noqa: PLC0415

        base = load_config(args.model)
    if args.fit is None:
        names = calibration.default_fit(base.model) if base is not None else CALIBRATION_FIT
    else:
        names = tuple(n.strip() for n in args.fit.split(",") if n.strip())
    bounds = {}
    for item in args.bounds:
        name, _, span = item.partition("=")
        lo, _, hi = span.partition(":")
        try:
            bounds[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ConfigError("--bounds", f"{item!r} is not NAME=LO:HI (e.g. k=0.1:10)") from None
        if name.strip() not in names:
            raise ConfigError("--bounds", f"{name.strip()!r} is not among the fitted {names}")
    columns = {}
    for item in (args.columns or "").split(","):
        if item.strip():
            key, sep, value = item.partition("=")
            if not sep:
                raise ConfigError("--columns", f"{item!r} is not SIGNAL=NAME")
            columns[key.strip()] = value.strip()
    if args.steps is not None and args.steps < 3 * calibration.THIN:
        raise ConfigError("--steps", f"{args.steps} steps keep no draw after the burn-in (a "
                          f"third) thinned by {calibration.THIN}; give at least "
                          f"{3 * calibration.THIN}")  # fmt: skip
    if args.threads is not None:
        if args.threads < 1:
            raise ConfigError("--threads", f"{args.threads} is not a positive whole number")
        import numba  # noqa: PLC0415

        numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    seed = check_seed("--seed", args.seed)
    output = args.output
    from .files import check_not_input  # noqa: PLC0415

    # never over its record or its model, --force or not
    check_not_input([output, *([output.with_name(output.name + ".partial")] if output.name
                               else [])], [args.data, args.model])  # fmt: skip
    calibration.check_fit_output(output, force=args.force)  # as run's, before any work
    if args.posterior:
        try:
            import emcee  # noqa: F401, PLC0415
        except ImportError:
            needs = "needs emcee: pip install 'drillmc[calibrate]'"
            raise ConfigError("--posterior", needs) from None
    record = read_measurement(args.data, columns=columns, speed_unit=args.speed_unit)
    if base is not None and not base.model.paper and base.model.top.inertia:
        kind = base.model.top.kind
        print(f"drillmc: note: {args.data.name} has no motor side; the model's {kind!r} top is "
              "run as a prescribed-speed top, at the record's top speed", file=sys.stderr)
    prob = calibration.problem(record, tuple(args.window), names, base=base, bounds=bounds,
                               columns=columns, speed_unit=args.speed_unit)  # fmt: skip
    checked = None
    if args.validate is not None:  # refused before any fitting
        from . import validation  # noqa: PLC0415

        checked = validation.problem(record, tuple(args.validate), prob, base=base,
                                     columns=columns, speed_unit=args.speed_unit)  # fmt: skip
    steps = args.steps or calibration.STEPS
    calibration.check_fit_space(output, prob, posterior_steps=steps if args.posterior else None,
                            validation=checked)  # fmt: skip
    started = time.perf_counter()
    best, baseline = _fit_with_progress(prob, seed, quiet=args.quiet)
    posterior = envelope = None
    if args.posterior:
        posterior = calibration.sample_posterior(
            prob, best, seed=seed, steps=steps, progress=not args.quiet)  # fmt: skip
        envelope = calibration.predictive(prob, posterior, seed=seed)
    validated = validation.run(checked, best) if checked is not None else None
    calibration.write_fit(output, prob, best, baseline, args.data, posterior=posterior,
                          envelope=envelope, seed=seed, replace=args.force,
                          validation=validated)  # fmt: skip
    if not args.quiet:
        values = ", ".join(f"{n} = {v:.4g}" for n, v in best.values.items())
        print(f"wrote {output} in {time.perf_counter() - started:.0f} s: {values}; cost "
              f"{best.cost:.4g} (the best Coulomb-only model: {baseline.cost:.4g})"
              + (f"; validation cost {validated.cost:.4g}" if validated else ""),
              file=sys.stderr)  # fmt: skip
    return 0


def _fit_with_progress(prob, seed: int, *, quiet: bool):
    """The fit and the constant-friction baseline, under one progress bar of candidates: its
    total the most both may run (:func:`drillmc.calibration.budget`), so the count never passes
    it; what a search stopped early or a polish converged left unused is taken off the total
    as each ends, so the count ends at the total."""
    from tqdm import tqdm  # noqa: PLC0415

    from . import calibration  # noqa: PLC0415

    most = calibration.budget(prob)
    flat_most = calibration.coulomb_budget(prob)
    with tqdm(total=most + flat_most, unit="run", desc="calibrate", disable=quiet) as bar:
        best = calibration.fit(prob, seed=seed, progress=bar.update)
        bar.total = bar.n + flat_most
        bar.refresh()
        baseline = calibration.coulomb(prob, seed=seed, progress=bar.update)
        bar.total = bar.n
        bar.refresh()
    return best, baseline


def _compare(args: argparse.Namespace) -> int:
    from . import compare  # noqa: PLC0415

    written = compare.compare(args.fits, args.output, fmt=args.format,
                              progress=not args.quiet)  # fmt: skip
    if not args.quiet:
        print(f"wrote {written['md']}, {written['h5']} and {len(compare.FIGURES)} figures",
              file=sys.stderr)  # fmt: skip
    return 0


def _info(args: argparse.Namespace) -> int:
    from . import post  # noqa: PLC0415
    from .lock import writer_name  # noqa: PLC0415
    from .sidecar import (  # noqa: PLC0415
        check_sidecar_source,
        is_analysis_file,
        read_sidecar,
        study_analysis,
    )
    from .store import open_result, output_state  # noqa: PLC0415

    if is_analysis_file(args.file):
        sidecar = read_sidecar(args.file)
        print(f"file: {sidecar.path} ({sidecar.kind} analysis, written by drillmc "
              f"{sidecar.attrs.get('drillmc_version')})")  # fmt: skip
        try:
            source = check_sidecar_source(sidecar)
        except DrillmcError as exc:
            source = f"refused: {exc}"
        print(f"source: {sidecar.source} ({source})")
        if sidecar.kind == "fit":
            from .validation import describe  # noqa: PLC0415

            for line in describe(sidecar):
                print(line)
        print("datasets: " + ", ".join(sorted(sidecar.data)))
        return 0
    state = output_state(args.file, analysis=study_analysis)
    if state.complete:
        status = "complete"
    else:
        status = f"incomplete: {state.samples_done} of {state.n_samples} samples written"
        if state.writer is not None:
            status += f", being written by {writer_name(state.writer)}"
    print(f"file: {state.file} ({status})")
    chunks = " x ".join(map(str, state.chunks)) if state.chunks else "none"
    if state.chunks is None:
        print(f"data: {state.n_samples} samples x {state.n_times} times, summary-only (no "
              "trajectories: output.trajectories = false)")  # fmt: skip
    else:
        print(f"data: {state.n_samples} samples x {state.n_times} times, {state.dtype}, chunks "
              f"{chunks}, compression {state.compression or 'none'}")  # fmt: skip
    if state.complete:
        with open_result(state.file) as result:
            print(f"post-processed: {post.status(result)}")
    print("configuration:")
    for line in _config_summary(state.config_text):
        print(f"  {line}")
    print(f"--resume would: {state.resume_action}")
    return 0


def _modes(args: argparse.Namespace) -> int:
    from .config import load_config  # noqa: PLC0415
    from .models.chain import chain_inertias  # noqa: PLC0415
    from .models.modes import format_table, natural_modes  # noqa: PLC0415

    if args.modes is not None and args.modes < 1:
        raise ConfigError("--modes", f"{args.modes} is not a number of modes >= 1")
    figure, fmt = _figure_name(args.plot) if args.plot is not None else (None, None)
    if figure is not None:
        from .files import check_not_input  # noqa: PLC0415

        check_not_input([figure], [args.config])
    # the model alone: the step and the output grid are not the modes' (numerics=False)
    config = load_config(args.config, overrides=args.overrides, numerics=False)
    # a parameter table's centre is its values' mean (--deterministic has none to give)
    values = {name: float(p.centre() if p.sample_values is None else p.sample_values.mean())
              for name, p in config.parameters.items()}  # fmt: skip
    J, k, names = chain_inertias(config.model, values)
    found = natural_modes(J, k, top_free=config.model.top.inertia)
    top = "free (a driven top)" if config.model.top.inertia else "clamped (a prescribed speed)"
    print(f"{config.model.n} inertias below the top, the top {top}; at the parameters' means")
    print(format_table(found, names, n_modes=args.modes), end="")
    if figure is not None:
        from .plots import mode_shapes, save  # noqa: PLC0415

        save(mode_shapes(found, names, n_modes=args.modes), figure, fmt)
        print(f"figure: {figure}")
    return 0


def _figure_name(text: str) -> tuple[Path, str]:
    """``modes --plot``'s figure file and its format (its suffix), refused in one line before
    any work unless it names a file (not a directory) ending in .png, .pdf or .svg."""
    from .plots import FORMATS  # noqa: PLC0415

    allowed = ", ".join(f".{f}" for f in FORMATS)
    expects = f"give a figure file such as modes.png (its suffix the format: {allowed})"
    path = Path(text)
    if not text or text.endswith(("/", os.sep)) or path.name in ("", ".", ".."):
        raise ConfigError("--plot", f"{text!r} is not a file name; {expects}")
    if path.is_dir():
        raise ConfigError("--plot", f"{text!r} is a directory; {expects}")
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        said = f"suffix {path.suffix!r}" if path.suffix else "no suffix"
        raise ConfigError("--plot", f"{text!r} has {said}; {expects}")
    return path, fmt


def _verify(args: argparse.Namespace) -> int:
    from .verify import verify_or_raise  # noqa: PLC0415

    report = verify_or_raise(args.file, progress=False if args.quiet else None)
    if not args.quiet:
        print(f"{args.file}: OK: " + "; ".join(report.checked))
    return 0


def _config_summary(text: str) -> list[str]:
    import tomllib  # noqa: PLC0415

    from .laws import PAPER_LAW  # noqa: PLC0415
    from .tops import PRESCRIBED  # noqa: PLC0415

    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return ["(unreadable)"]
    tr, sim = raw.get("transition", {}), raw.get("simulation", {})
    string, top, bit = (raw.get(s, {}) for s in ("string", "top", "bit"))
    model = f"the paper's (one inertia, a prescribed speed, {PAPER_LAW.name})"
    if string or top or bit:
        model = (f"{string.get('n', 1)} inertia(s), top {top.get('kind', PRESCRIBED.kind)}, "
                 f"law {bit.get('law', PAPER_LAW.name)}")  # fmt: skip
    lines = [
        f"model: {model}",
        f"transition: {tr.get('shape')} (step at {tr.get('step_at')})",
        f"time: t_end {sim.get('t_end')} s, dt {sim.get('dt')} s, output every "
        f"{sim.get('output_dt')} s; seed {sim.get('seed')}",
    ]
    fixed, random = [], []
    for name, value in raw.get("parameters", {}).items():
        if isinstance(value, dict):
            detail = ", ".join(f"{k}={v}" for k, v in value.items() if k != "distribution")
            random.append(f"{name} {value.get('distribution')}({detail})")
        else:
            fixed.append(f"{name}={value}")
    lines.append("fixed: " + ", ".join(fixed))
    lines += [f"random: {r}" for r in random] or ["random: none"]
    study = raw.get("study")
    if isinstance(study, dict) and study.get("kind") == "sweep":
        keys, values = study.get("keys", []), study.get("values", [])
        axes = [f"{k} ({len(v)} values)" for k, v in zip(keys, values, strict=False)]
        lines.append(f"study: sweep over {' x '.join(axes)}")
    elif isinstance(study, dict):
        lines.append(f"study: {study.get('kind')}, n = {study.get('base_samples')} per matrix")
    drive = raw.get("drive")
    if isinstance(drive, dict) and drive.get("top_speed"):
        lines.append(f"drive: measured top speed from {drive['top_speed']} (record time "
                     f"{drive.get('start', 0.0)} s at t = 0; stored in /drive); parameters.Omega "
                     "is ignored")  # fmt: skip
    if isinstance(drive, dict) and ("initial_bit_speed" in drive or "initial_twist" in drive):
        lines.append(f"initial state: bit speed {drive.get('initial_bit_speed', 0.0)} rad/s, "
                     f"twist {drive.get('initial_twist', 0.0)} rad")  # fmt: skip
    return lines

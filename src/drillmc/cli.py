"""The ``drillmc`` command: thin argument parsing over the Python API.

A user's mistake (:class:`~drillmc.errors.DrillmcError`) becomes one line on stderr and exit
status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shlex
import signal
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from ._version import __version__
from .errors import DrillmcError


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv
    try:
        return args.func(args)
    except DrillmcError as exc:
        print(f"drillmc: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `drillmc info F | head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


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
    run.add_argument(
        "--force",
        action="store_true",
        help="overwrite an existing output file (or an interrupted run of it)",
    )
    run.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted run into the same file (same configuration); does "
        "nothing if the file is complete, starts the run if there is none",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar, no closing line")
    run.add_argument("--threads", type=int, metavar="N", help="kernel threads (default: all)")
    run.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the blocks on a Dask cluster: a scheduler address (tcp://host:8786), or "
        "local[:N] for a local cluster of N worker processes (needs drillmc[dask])",
    )
    run.set_defaults(func=_run)

    info = commands.add_parser(
        "info",
        help="describe a result file: shape, configuration, completeness, what --resume would do",
        description="Describe a result file, or the interrupted run of it (OUT.h5.partial).",
    )
    info.add_argument("file", type=Path, help="HDF5 file written by `drillmc run`")
    info.set_defaults(func=_info)

    post = commands.add_parser(
        "post",
        help="post-process a complete run into its file's /post group",
        description="Compute percentile envelopes, mean and standard deviation, mean-square "
        "convergence and stick-slip statistics of a complete run, and write them into the same "
        "file under /post (replacing an earlier /post).",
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

    reproduce = commands.add_parser(
        "reproduce",
        help="reproduce the paper: both transitions, post-processing, figures and a report",
        description="Run both paper configurations into DIR/step.h5 and DIR/linear.h5, "
        "post-process them, draw every figure into DIR and write DIR/report.md.",
    )
    reproduce.add_argument(
        "-o", "--output", type=Path, default=Path("paper"), help="directory (default: paper)"
    )
    reproduce.add_argument(
        "--samples", type=int, metavar="N", help="samples per shape (default: 10000)"
    )
    reproduce.add_argument("--seed", type=int, metavar="S", help="seed of the parameter matrix")
    reproduce.add_argument("--format", default="png", help="png (default), pdf or svg")
    reproduce.add_argument("--force", action="store_true", help="overwrite existing runs in DIR")
    reproduce.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    reproduce.set_defaults(func=_reproduce)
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
    if args.force and args.resume:
        raise ConfigError("--resume", "cannot be combined with --force (which starts over)")
    start = time.perf_counter()
    try:
        with _signals_interrupt():
            result = ensemble.run(
                config,
                args.output,
                force=args.force,
                resume=args.resume,
                progress=False if args.quiet else None,
                threads=args.threads,
                scheduler=args.scheduler,
            )
    except KeyboardInterrupt as exc:
        return _interrupted(exc, args.output, args.argv)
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


def _post(args: argparse.Namespace) -> int:
    from . import post  # noqa: PLC0415

    levels = tuple(args.levels) if args.levels else post.DEFAULT_LEVELS
    analysis = post.post_file(args.file, levels)
    if not args.quiet:
        before, after = analysis.stick_slip_fraction
        print(
            f"wrote {args.file}:/post for {analysis.n_valid} samples "
            f"({analysis.n_nonfinite} non-finite excluded); stick-slip before t1 "
            f"{100 * before:.2f} %, after t2 {100 * after:.2f} %",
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
        for shape in report.SHAPES:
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
    )
    if not args.quiet:
        print(report.table(rows))
        print(
            f"\nwrote {args.output}/report.md in {time.perf_counter() - start:.1f} s",
            file=sys.stderr,
        )
    return 0


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal (SIGINT, SIGTERM)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def _signals_interrupt() -> Iterator[None]:
    """Turn SIGINT and SIGTERM into :class:`Interrupted` in the main thread, for the block."""

    def handler(signum: int, frame: object) -> None:
        raise Interrupted(signum)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _interrupted(exc: KeyboardInterrupt, output: Path, argv: list[str]) -> int:
    from .store import output_state  # noqa: PLC0415

    signum = getattr(exc, "signum", signal.SIGINT)
    kept = [a for a in argv if a not in ("--force", "--resume")]
    again = "drillmc " + " ".join(shlex.quote(a) for a in kept) + " --resume"
    try:
        state = output_state(output)
        saved = f"{state.samples_done} of {state.n_samples} samples are saved in {state.file}"
    except DrillmcError:
        saved = "no sample was saved yet"
    print(
        f"drillmc: interrupted by {signal.Signals(signum).name}; {saved}; continue with: {again}",
        file=sys.stderr,
    )
    return 128 + signum


def _info(args: argparse.Namespace) -> int:
    from .store import output_state  # noqa: PLC0415

    state = output_state(args.file)
    if state.complete:
        status = "complete"
    else:
        status = f"incomplete: {state.samples_done} of {state.n_samples} samples written"
        if state.writer is not None:
            status += f", being written by process {state.writer['pid']}"
    print(f"file: {state.file} ({status})")
    chunks = " x ".join(map(str, state.chunks)) if state.chunks else "none"
    print(f"data: {state.n_samples} samples x {state.n_times} times, {state.dtype}, chunks "
          f"{chunks}, compression {state.compression or 'none'}")  # fmt: skip
    print("post-processed (/post): " + ("yes" if state.post else "no"))
    print("configuration:")
    for line in _config_summary(state.config_text):
        print(f"  {line}")
    print(f"--resume would: {state.resume_action}")
    return 0


def _config_summary(text: str) -> list[str]:
    import tomllib  # noqa: PLC0415

    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return ["(unreadable)"]
    tr, sim = raw.get("transition", {}), raw.get("simulation", {})
    lines = [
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
    return lines

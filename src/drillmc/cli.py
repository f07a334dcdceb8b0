"""The ``drillmc`` command line: the argument parser, and each command's arguments handed to its
handler in :mod:`drillmc.commands`.

A user's mistake (:class:`~drillmc.errors.DrillmcError`) becomes one line on stderr and exit
status 2, each setting it names shown as the option that gives it
(:func:`drillmc.commands.common.one_line`); anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import shlex
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TypeAlias

from ._version import __version__
from .commands import calibrate as calibrate_command
from .commands import compare as compare_command
from .commands import info as info_command
from .commands import modes as modes_command
from .commands import plot as plot_command
from .commands import post as post_command
from .commands import reproduce as reproduce_command
from .commands import run as run_command
from .commands import sensitivity as sensitivity_command
from .commands import sweep as sweep_command
from .commands import verify as verify_command
from .commands.calibrate import CALIBRATION_FIT
from .commands.common import one_line
from .errors import DrillmcError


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
        print(f"drillmc: error: {one_line(exc)}", file=sys.stderr)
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
NEGATIVE_NUMBER = re.compile(
    r"^-(\d+\.?\d*|\.\d+)(e[+-]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE
)


#: The subparsers action of ``drillmc``'s parser, that each command's builder adds its parser to.
_Commands: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"


def _parser() -> argparse.ArgumentParser:
    """The ``drillmc`` parser: its own options, then one subparser per command, in the order
    ``drillmc --help`` lists them."""
    parser = _Parser(
        prog="drillmc",
        description="Monte Carlo ensembles of drill-string stick-slip through a rock transition.",
    )
    parser.add_argument("--version", action="version", version=f"drillmc {__version__}")
    commands = parser.add_subparsers(title="commands", required=True, metavar="COMMAND")
    for add in _COMMANDS:
        add(commands)
    return parser


# --------------------------------------------------------------------------------------------
# Each command's arguments: one builder a command, in the order ``drillmc --help`` lists them


def _add_run(commands: _Commands) -> None:
    """``drillmc run``: an ensemble into an HDF5 file."""
    run = commands.add_parser(
        "run",
        help="run an ensemble from a TOML configuration into an HDF5 file",
        description="Run the ensemble a TOML configuration describes and write it to an HDF5 "
        "file, chunk by chunk. Every setting defaults to the paper's value.",
    )
    _ensemble_options(
        run,
        samples="number of Monte Carlo samples",
        deterministic="one sample, every random parameter at its mean (a uniform at its midpoint)",
    )
    run.add_argument(
        "--parameters",
        type=Path,
        metavar="TABLE.csv",
        help="CSV table (header of parameter names, one row per sample) whose columns replace "
        "the configured parameters; the run has one sample per row",
    )
    run.set_defaults(func=run_command.handle)


def _add_sweep(commands: _Commands) -> None:
    """``drillmc sweep``: a stability map over a grid of settings."""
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
    _ensemble_options(
        sweep,
        samples="samples per cell",
        deterministic="one sample per cell, every random parameter at its mean",
    )
    sweep.set_defaults(func=sweep_command.handle)


def _add_sensitivity(commands: _Commands) -> None:
    """``drillmc sensitivity``: Sobol indices of every summary."""
    sensitivity = commands.add_parser(
        "sensitivity",
        help="Sobol indices of every summary with respect to every random parameter",
        description="Estimate the first-order and total Sobol indices of every per-sample "
        "summary with respect to every random parameter (Saltelli 2010, scipy.stats."
        "sobol_indices), with 95 %% bootstrap intervals: the N (d + 2) runs are one "
        "summary-only ensemble into S.h5, the indices go into S.sensitivity.h5 beside it.",
    )
    _ensemble_options(
        sensitivity,
        samples="N, rows of each Saltelli matrix (a power of 2, at least 2; default 256)",
    )
    sensitivity.set_defaults(func=sensitivity_command.handle)


def _add_info(commands: _Commands) -> None:
    """``drillmc info``: what a result file holds."""
    info = commands.add_parser(
        "info",
        help="describe a result file: shape, configuration, completeness, what --resume would do",
        description="Describe a result file, or the interrupted run of it (OUT.h5.partial).",
    )
    info.add_argument(
        "file", type=Path, help="HDF5 file written by `drillmc run` (or an analysis file)"
    )
    info.set_defaults(func=info_command.handle)


def _add_verify(commands: _Commands) -> None:
    """``drillmc verify``: every block's CRC32 and a file's structure."""
    verify = commands.add_parser(
        "verify",
        help="check every block's CRC32 and a file's structure (e.g. after a copy)",
        description="Read every block of a result file and check its CRC32, its structure "
        "against its stored configuration and its parameters against its seed; for an analysis "
        "file (OUT.post.h5), check it and that its source still matches, then the source. Exit "
        "status 0 if sound, 2 with what is wrong where.",
    )
    verify.add_argument("file", type=Path, help="result (OUT.h5) or analysis (OUT.post.h5) file")
    _quiet_option(verify, "no progress bar; print only errors")
    verify.set_defaults(func=verify_command.handle)


def _add_post(commands: _Commands) -> None:
    """``drillmc post``: a complete run's analysis into OUT.post.h5."""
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
    _quiet_option(post, "print nothing")
    post.set_defaults(func=post_command.handle)


def _add_plot(commands: _Commands) -> None:
    """``drillmc plot``: the paper's figures from one or more runs."""
    plot = commands.add_parser(
        "plot",
        help="draw the paper's figures from one or more runs",
        description="Draw convergence (Fig. 4), bit-speed and torque envelopes (Fig. 5, 6), "
        "the probability of being stuck, and per-sample distributions.",
    )
    plot.add_argument("files", type=Path, nargs="+", help="HDF5 files written by `drillmc run`")
    plot.add_argument("-o", "--output", type=Path, default=Path("."), help="directory for figures")
    _format_option(plot)
    plot.add_argument(
        "--compare", action="store_true", help="overlay the runs on common axes (step vs linear)"
    )
    _quiet_option(plot, "print nothing")
    plot.set_defaults(func=plot_command.handle)


def _add_calibrate(commands: _Commands) -> None:
    """``drillmc calibrate``: a fit of the model to a measured record, into FIT.h5."""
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
    _calibration_windows(calibrate)
    _calibration_fitted(calibrate)
    _calibration_search(calibrate)
    _calibration_record(calibrate)
    calibrate.add_argument("--force", action="store_true", help="overwrite an existing FIT.h5")
    _quiet_option(calibrate, "no progress bar, no summary")
    _threads_option(calibrate)
    calibrate.set_defaults(func=calibrate_command.handle)


def _calibration_windows(calibrate: argparse.ArgumentParser) -> None:
    """``calibrate``'s windows of the record: the one fitted and the one validated on."""
    calibrate.add_argument(
        "--window",
        type=float,
        nargs=2,
        required=True,
        metavar=("T0", "T1"),
        help="the record's time span to fit [s], e.g. 37 41; it must hold "
        "a whole stick-slip cycle of the record: two starts of a stuck "
        "spell of its 10 Hz low-passed bit speed",
    )
    calibrate.add_argument(
        "--validate",
        type=float,
        nargs=2,
        metavar=("T0", "T1"),
        help="after the fit, run the best fit (no refit) on this window of the record [s], "
        "from its last break-away before T0, and store it as /validate/data, /validate/fit "
        "with its cost and figures of merit; it must hold a whole stick-slip cycle and may "
        "not overlap --window",
    )


def _calibration_fitted(calibrate: argparse.ArgumentParser) -> None:
    """``calibrate``'s model and what of it is fitted, within which bounds."""
    calibrate.add_argument(
        "--fit",
        metavar="NAMES",
        help=f"comma-separated parameters to fit (default {','.join(CALIBRATION_FIT)}; with "
        "--model a chain's J, k, c of its last two inertias, c_b, its law's parameters, T_sb1 "
        "and T_cb1 where the law has them); the others keep the paper's (the model's) values",
    )
    calibrate.add_argument(
        "--model",
        type=Path,
        metavar="MODEL.toml",
        help="the model to fit (any of the layer: its [string], [top], [bit] and parameters "
        "the starting point and the fixed values); a driven top is run at the record's top "
        "speed, the record has no motor side; a field law follows the record's wob "
        "(default: the paper's)",
    )
    calibrate.add_argument(
        "--bounds",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help="search bounds of a fitted parameter in its units (repeatable; defaults: the "
        "calibration how-to)",
    )


def _calibration_search(calibrate: argparse.ArgumentParser) -> None:
    """``calibrate``'s searches and posterior sampler: whether to sample, how long, how many
    searches, from which seed."""
    calibrate.add_argument(
        "--posterior",
        action="store_true",
        help="also sample the Bayesian posterior (emcee; drillmc[calibrate])",
    )
    calibrate.add_argument(
        "--steps",
        type=int,
        metavar="N",
        help="posterior steps per walker (default 1200; the first third are burn-in)",
    )
    calibrate.add_argument(
        "--restarts",
        type=int,
        default=1,
        metavar="N",
        help="independent searches, the best polished (default 1; at most "
        "16): a fit whose searches find one minimum is reproduced",
    )
    calibrate.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="S",
        help="seed of the search and the sampler, 0 to 2^64 - 1 (default 0)",
    )


def _calibration_record(calibrate: argparse.ArgumentParser) -> None:
    """``calibrate``'s reading of the record: its variables' names and its speeds' unit."""
    calibrate.add_argument(
        "--columns",
        metavar="MAP",
        help="the record's variable names: time=NAME,top_speed=NAME,bit_speed=NAME,"
        "torque_on_bit=NAME, and wob=NAME for its weight on bit [N] (those left out are named "
        "as themselves; a CSV's wob column is read as it is)",
    )
    calibrate.add_argument(
        "--speed-unit",
        default="rad/s",
        choices=("rad/s", "rpm"),
        help="the record's unit of both speeds (default rad/s)",
    )


def _add_compare(commands: _Commands) -> None:
    """``drillmc compare``: validated fits side by side, ranked."""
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
    compare.add_argument(
        "fits",
        type=Path,
        nargs="+",
        metavar="FIT.h5",
        help="validated fit files of the same record and windows",
    )
    compare.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="CMP",
        help="writes CMP.md, CMP.h5 and CMP.<figure>.<format>; an earlier "
        "comparison of the same fits is replaced, anything else there is "
        "refused",
    )
    _format_option(compare, "figures: png (default), pdf or svg")
    _quiet_option(compare, "no progress bar, no summary")
    compare.set_defaults(func=compare_command.handle)


def _add_modes(commands: _Commands) -> None:
    """``drillmc modes``: the string's natural frequencies and mode shapes, and its damped
    modes with the top and its controller in the loop."""
    modes = commands.add_parser(
        "modes",
        help="the string's natural and damped modes [Hz] and the top's reflection",
        description="The undamped natural frequencies [Hz] and mode shapes of the string a "
        "configuration describes, at the mean of every parameter: a driven top is a free "
        "inertia (its controller is not a spring), a prescribed speed a clamp; a free top has a "
        "rigid mode at 0 Hz. Then its damped modes, linearised about steady rotation at the set "
        "speed with the top's controller and its states in the loop and the bit's law by its "
        "slope there: each oscillatory mode's frequency and damping ratio (negative: unstable), "
        "and the top's reflection coefficient |r| for the speed wave at that frequency "
        "(docs: Specification, section 10).",
    )
    modes.add_argument(
        "config",
        type=Path,
        nargs="?",
        metavar="CONFIG",
        help="TOML configuration (default: the paper's)",
    )
    modes.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a setting (repeatable)",
    )
    modes.add_argument(
        "--modes",
        type=int,
        default=None,
        metavar="N",
        help="show the lowest N modes (default: all)",
    )
    modes.add_argument(
        "--layer",
        type=int,
        choices=(1, 2),
        default=2,
        help="the rock layer whose friction linearises the bit: 2, the one after the "
        "transition (default), or 1",
    )
    modes.add_argument(
        "--plot",
        default=None,
        metavar="FIGURE.png",
        help="draw the mode shapes and the top's |r| against frequency into this figure "
        "file, e.g. modes.png (its suffix the format: .png, .pdf or .svg)",
    )
    modes.set_defaults(func=modes_command.handle)


def _add_reproduce(commands: _Commands) -> None:
    """``drillmc reproduce``: the paper's study, and the map and indices beyond it."""
    reproduce = commands.add_parser(
        "reproduce",
        help="reproduce the paper (both transitions, figures, report) and go beyond it",
        description="Run both paper configurations into DIR/step.h5 and DIR/linear.h5, "
        "post-process them, draw every figure into DIR and write DIR/report.md; then a "
        "stability map over Omega x T_sb1.mean (DIR/map.h5), the Sobol indices of the six "
        "random parameters (DIR/sobol.h5) and the step study under each kind of top-drive "
        "controller (DIR/controllers.h5), with figures and sections of the report.",
    )
    reproduce.add_argument(
        "-o", "--output", type=Path, default=Path("paper"), help="directory (default: paper)"
    )
    reproduce.add_argument(
        "--samples", type=int, metavar="N", help="samples per shape (default: 10000)"
    )
    _seed_option(reproduce)
    _format_option(reproduce)
    reproduce.add_argument(
        "--compression",
        choices=("gzip", "none"),
        default="gzip",
        help="output.compression of DIR/step.h5 and DIR/linear.h5, which hold every sample's "
        "trajectories: gzip (default, lossless: the same results; about 120 MB a file at "
        "10,000 samples) or none (830 MB a file, written faster)",
    )
    reproduce.add_argument("--force", action="store_true", help="overwrite existing runs in DIR")
    reproduce.add_argument(
        "--paper-only",
        action="store_true",
        help="only the paper's study: skip the stability map, the Sobol indices and the "
        "controllers' study",
    )
    _quiet_option(reproduce, "no progress bar, no table")
    reproduce.set_defaults(func=reproduce_command.handle)


#: The commands' builders, in the order ``drillmc --help`` lists the commands.
_COMMANDS: tuple[Callable[[_Commands], None], ...] = (
    _add_run,
    _add_sweep,
    _add_sensitivity,
    _add_info,
    _add_verify,
    _add_post,
    _add_plot,
    _add_calibrate,
    _add_compare,
    _add_modes,
    _add_reproduce,
)


# --------------------------------------------------------------------------------------------
# Options that several commands share


def _ensemble_options(
    parser: argparse.ArgumentParser, *, samples: str, deterministic: str | None = None
) -> None:
    """The arguments every command that runs an ensemble shares, meaning the same in each
    (``--deterministic`` where its help is given)."""
    parser.add_argument("config", type=Path, help="TOML configuration (configs/paper_step.toml)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="HDF5 file to write")
    parser.add_argument("--samples", type=int, metavar="N", help=samples)
    _seed_option(parser)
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
    _quiet_option(parser, "no progress bar, no closing line")
    _threads_option(parser)
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the blocks on a Dask cluster: a scheduler address (tcp://host:8786), or "
        "local[:N] for a local cluster of N worker processes (needs drillmc[dask])",
    )
    if deterministic is not None:
        parser.add_argument("--deterministic", action="store_true", help=deterministic)


def _seed_option(parser: argparse.ArgumentParser) -> None:
    """``--seed S``: the seed of a run's parameter matrix (``calibrate`` has its own, of its
    search)."""
    parser.add_argument(
        "--seed", type=int, metavar="S", help="seed of the parameter matrix, 0 to 2^64 - 1"
    )


def _threads_option(parser: argparse.ArgumentParser) -> None:
    """``--threads N``: the kernel's threads."""
    parser.add_argument("--threads", type=int, metavar="N", help="kernel threads (default: all)")


def _format_option(
    parser: argparse.ArgumentParser, text: str = "png (default), pdf or svg"
) -> None:
    """``--format``: the figures' file format, ``png`` unless given; ``text`` its help."""
    parser.add_argument("--format", default="png", help=text)


def _quiet_option(parser: argparse.ArgumentParser, text: str) -> None:
    """``--quiet``: less output; ``text``, its help, says what the command then leaves out."""
    parser.add_argument("--quiet", action="store_true", help=text)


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
    if args.func in (run_command.handle, sweep_command.handle, sensitivity_command.handle):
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
        print(f"drillmc: interrupted by {name}; every complete file is as it was", file=sys.stderr)
    return 128 + exc.signum

"""What the commands share: the one line a library error is shown as (:func:`one_line`, each
setting it names shown as the option that gives it, :data:`FLAGS`); the progress bar they hand
the library (:class:`Bar`); and for those that run an ensemble, their configuration from the
shared options, the check that no output is an input, ``drillmc.run``'s options, and the one
line that says a run's every sample failed."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ConfigError, DrillmcError

if TYPE_CHECKING:
    from tqdm import tqdm

#: The option of each setting the library's errors name (:mod:`drillmc.errors`: a keyword
#: argument of the library's, given by the option), by setting: the one table the command line
#: translates them by. A setting not here (a configuration's dotted key, ``DATA``) is shown as
#: it is.
FLAGS = {
    "base": "--model",  # drillmc.calibration.problem's model of the fit
    "bounds": "--bounds",
    "columns": "--columns",
    "deterministic": "--deterministic",
    "fmt": "--format",
    "force": "--force",
    "grid": "--grid",
    "levels": "--levels",
    "names": "--fit",  # drillmc.calibration.problem's fitted parameters
    "out_dir": "--output",
    "overrides": "--set",
    "parameter_table": "--parameters",
    "replace": "--force",  # an analysis or fit file's
    "restarts": "--restarts",
    "resume": "--resume",
    "samples": "--samples",
    "scheduler": "--scheduler",
    "seed": "--seed",
    "speed_unit": "--speed-unit",
    "stem": "-o",  # drillmc.compare.compare's
    "threads": "--threads",
    "validate_window": "--validate",
    "window": "--window",
}


def one_line(exc: DrillmcError) -> str:
    """A library error as the command line shows it: each setting it names shown as its option
    (:data:`FLAGS`: ``overrides: ...`` as ``--set: ...``)."""
    return exc.render(FLAGS)


class Bar:
    """A :class:`drillmc.progress.Progress` drawn on stderr with tqdm: a bar a piece of work the
    library reports, opened at its start (at what was done before: a resumed run's samples)
    and closed at its end.

    Parameters
    ----------
    desc, unit
        The bar's label and what it counts (tqdm's ``desc`` and ``unit``).
    terminal_only
        Draw only when stderr is a terminal, as it is when each piece of work starts.
    **options
        More of tqdm's options (``smoothing``).
    """

    def __init__(
        self, desc: str, unit: str, *, terminal_only: bool = True, **options: Any
    ) -> None:
        self.desc, self.unit, self.terminal_only, self.options = desc, unit, terminal_only, options
        self._bar: tqdm | None = None

    def start(self, total: int, done: int = 0) -> None:
        from tqdm import tqdm  # noqa: PLC0415  (not for `drillmc --help`)

        self.end()
        self._bar = tqdm(
            total=total,
            initial=done,
            desc=self.desc,
            unit=self.unit,
            disable=self.terminal_only and not sys.stderr.isatty(),
            **self.options,
        )

    def __call__(self, n: int) -> None:
        if self._bar is not None:
            self._bar.update(n)

    def end(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def progress_bar(quiet: bool, desc: str, unit: str, **options: Any) -> Bar | None:
    """The :class:`Bar` a command hands the library (``options`` as its), or with ``--quiet``
    none: the library then reports to nothing."""
    return None if quiet else Bar(desc, unit, **options)


def run_bar(quiet: bool) -> Bar | None:
    """A run's bar (samples, samples/s, ETA), on a terminal unless ``--quiet``."""
    return progress_bar(quiet, "drillmc", "sample", smoothing=0.1)


def load(args: argparse.Namespace, *, samples: int | None = None, **extra):
    """The configuration of a command that runs an ensemble, its shared options checked."""
    from ..config import load_config  # noqa: PLC0415

    if args.threads is not None and args.threads < 1:
        raise ConfigError("--threads", f"{args.threads} is not a positive whole number")
    if args.force and args.resume:
        raise ConfigError("--resume", "cannot be combined with --force (which starts over)")
    return load_config(
        args.config,
        overrides=args.overrides,
        samples=args.samples if args.samples is not None else samples,
        seed=args.seed,
        **extra,
    )


def every_sample_failed(n: int, output: Path) -> int:
    """Say that a run's every sample left the finite range, and fail: a file of NaN is no
    result (1: the run was made, unlike a refused input's 2, which leaves nothing behind)."""
    print(
        f"drillmc: error: every one of the {n} samples left the finite range (each is "
        f"flagged summary/nonfinite in {output}, which holds no finite trajectory): the "
        "configuration's values or initial state are beyond what the model can integrate",
        file=sys.stderr,
    )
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
    inputs = [
        args.config,
        getattr(args, "parameters", None),
        *(p.file for p in config.parameters.values() if isinstance(getattr(p, "file", None), str)),
        config.drive.file if config.drive is not None else None,
    ]
    derived = [partial_path(out), *(sidecar_path(out, k) for k in analyses)] if out.name else []
    check_not_input([out, *derived], inputs)  # no name (-o ""): refused by the run's checks


def run_options(args: argparse.Namespace) -> dict:
    return {
        "force": args.force,
        "resume": args.resume,
        "progress": run_bar(args.quiet),
        "threads": args.threads,
        "scheduler": args.scheduler,
    }

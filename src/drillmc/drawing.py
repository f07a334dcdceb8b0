"""Which figures each file gets, drawn and written (``drillmc plot``): a run's (the paper's
Figs. 4-6 and more, :mod:`drillmc.plots`), a study's from its analysis (a stability map, the
controllers' map, the Sobol indices) and a fit's; every name checked against the files read
before any is drawn, each figure written whole (:func:`drillmc.plots.save`)."""

from __future__ import annotations

import os
from pathlib import Path

from matplotlib.figure import Figure

from . import plots
from .errors import ConfigError, StoreError
from .store import open_result

#: Every figure a study's or a fit's file may give (:func:`_study_figures`), by its kind.
STUDY_FIGURES = {
    "fit": ("signals", "cycles", "validate_signals", "validate_cycles", "posterior", "predictive"),
    "sweep": ("stick_slip_map", "controller_map"),
    "sensitivity": ("sobol_indices",),
}


def _not_over_inputs(
    out: Path, studies: dict[Path, str | None], fmt: str, labels: list[str], compare: bool
) -> None:
    """Refuse, before any figure, a figure name that is one of the files read (a run, a
    study's or a fit's file, the analysis beside it)."""
    from .files import check_not_input  # noqa: PLC0415
    from .sidecar import sidecar_path  # noqa: PLC0415

    prefixes = ["compare"] if compare and labels else labels
    targets = [out / f"{prefix}_{name}.{fmt}" for prefix in prefixes for name in plots.FIGURES]
    targets += [
        out / f"{p.stem}_{name}.{fmt}"
        for p, kind in studies.items()
        if kind
        for name in STUDY_FIGURES.get(kind, ())
    ]
    inputs = [
        *studies,
        *(sidecar_path(p, k) for p in studies for k in ("post", "sweep", "sensitivity")),
    ]
    check_not_input(targets, inputs)


def _study_kind(path: Path) -> str | None:
    """``"sweep"`` or ``"sensitivity"`` for a study's run file, ``"fit"`` for a fit file,
    ``None`` for a plain run."""
    from .sidecar import is_analysis_file, read_sidecar  # noqa: PLC0415

    if is_analysis_file(path) and read_sidecar(path).kind == "fit":
        return "fit"
    with open_result(path) as result:
        return result.config.study.kind if result.config.study is not None else None


def _study_figures(path: Path, kind: str) -> dict[str, Figure]:
    """A study's figures by name, from its analysis (read and checked against its source)."""
    from . import sensitivity, sweep  # noqa: PLC0415

    if kind == "fit":
        return plots.fit_figures(path)
    if kind == sweep.KIND:
        sidecar, config = sweep.load(path)
        if "top.kind" in config.study.keys:
            return {"controller_map": plots.controller_map(sidecar, config)}
        return {"stick_slip_map": plots.stick_slip_map(sidecar, config)}
    if kind == sensitivity.KIND:
        return {"sobol_indices": plots.sobol_indices(sensitivity.load(path))}
    raise ValueError(kind)


def plot_files(
    paths: list[str | Path],
    out_dir: str | Path,
    fmt: str = "png",
    compare: bool = False,
    labels: list[str] | None = None,
) -> list[Path]:
    """Draw every figure for each file (or one overlaid set with ``compare``) into ``out_dir``.

    Returns
    -------
    list of Path
        The files written: ``<stem>_<figure>.<fmt>``, or ``compare_<figure>.<fmt>``.
    """
    import matplotlib  # noqa: PLC0415  (rc settings only)

    if fmt not in plots.FORMATS:
        allowed = ", ".join(plots.FORMATS)
        raise ConfigError("fmt", f"{fmt!r} is not allowed; choose one of {allowed}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise StoreError(f"cannot write figures into {str(out)!r}: it is not a directory")
    labels = labels or [None] * len(paths)
    studies = {Path(p): _study_kind(Path(p)) for p in paths}
    _not_over_inputs(
        out,
        studies,
        fmt,
        [
            label or Path(p).stem
            for p, label in zip(paths, labels, strict=True)
            if studies[Path(p)] is None
        ],
        compare,
    )
    runs = [
        plots.Run.from_file(p, label)
        for p, label in zip(paths, labels, strict=True)
        if studies[Path(p)] is None
    ]
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StoreError(f"cannot create the directory {str(out)!r}: {exc.strerror}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise StoreError(f"cannot write figures into {str(out)!r}: the directory is not writable")
    groups = {"compare": runs} if compare and runs else {run.label: [run] for run in runs}
    written = []
    with matplotlib.rc_context(plots.RC):
        for path, kind in studies.items():
            for name, fig in (_study_figures(path, kind) if kind else {}).items():
                target = out / f"{path.stem}_{name}.{fmt}"
                plots.save(fig, target, fmt)
                written.append(target)
        for prefix, group in groups.items():
            for name, draw in plots.FIGURES.items():
                if name in plots.NEEDS_TRAJECTORIES and any(
                    r.analysis.bit_speed_mean is None for r in group
                ):
                    continue  # a summary-only run: no envelopes, no P(stuck) against time
                target = out / f"{prefix}_{name}.{fmt}"
                plots.save(draw(group), target, fmt)
                written.append(target)
    return written

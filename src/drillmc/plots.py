"""Figures from post-processed results: the paper's Fig. 4-6 and the stick-slip statistics.

Matplotlib's object interface only (``Figure``, no pyplot state, no display needed). Each
function takes one or more :class:`Run` and returns a figure; several runs are overlaid on common
axes (``drillmc plot A.h5 B.h5 --compare``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from . import post
from .errors import ConfigError, StoreError
from .schema import SUMMARY_BY_NAME, TRAJECTORY_BY_NAME
from .store import open_result

FORMATS = ("png", "pdf", "svg")
N_TRAJECTORIES = 3
COLOURS = ("C0", "C3", "C2", "C1")
PAPER_SIZE = (6.5, 3.4)  # inches: one text-width figure
RC = {"font.size": 9, "axes.titlesize": 9, "legend.fontsize": 8, "axes.grid": True,
      "grid.alpha": 0.3}  # fmt: skip


@dataclass
class Run:
    """What the figures need from one result file."""

    label: str
    analysis: post.Analysis
    summary: dict[str, np.ndarray]
    t1: np.ndarray
    t2: np.ndarray
    Omega: float
    trajectories: dict[str, np.ndarray]  # a few samples, (sample, time)

    @classmethod
    def from_file(cls, path: str | Path, label: str | None = None) -> Run:
        """Read a complete result file, using its analysis file (``OUT.post.h5``) if it has
        one, else analysing it in memory; an analysis file of another result is refused."""
        path = Path(path)
        with open_result(path) as result:
            if not result.complete:
                raise StoreError(
                    f"{str(path)!r} is an incomplete run (not every sample is written); "
                    "finish it before plotting"
                )
            if post.analysis_path(path).exists():
                analysis = post.load(result)
            else:
                analysis = post.analyse(result)
            valid = np.flatnonzero(result.summary["nonfinite"] == 0)[:N_TRAJECTORIES]
            return cls(
                label=label or path.stem,
                analysis=analysis,
                summary=result.summary,
                t1=result.parameters["t1"],
                t2=result.parameters["t2"],
                Omega=float(np.median(result.parameters["Omega"])),
                trajectories={
                    name: np.asarray(getattr(result, name)[valid.tolist()])
                    for name in post.TRAJECTORIES
                } if result.has_trajectories else {},  # fmt: skip
            )


def _figure(ncols: int = 1) -> tuple[Figure, list]:
    fig = Figure(figsize=PAPER_SIZE, layout="constrained")  # "outside" legends need it
    axes = fig.subplots(1, ncols, squeeze=False)[0].tolist()
    return fig, axes


def _shade_transition(ax, runs: list[Run]) -> None:
    """Shade the ranges of t1 and t2 over the runs' samples."""
    t1 = np.concatenate([r.t1 for r in runs])
    t2 = np.concatenate([r.t2 for r in runs])
    ax.axvspan(t1.min(), t1.max(), color="0.85", zorder=0, label="range of t1, t2")
    ax.axvspan(t2.min(), t2.max(), color="0.85", zorder=0)


def convergence(runs: list[Run]) -> Figure:
    """Paper Fig. 4: mean-square convergence of bit speed and torque on bit."""
    fig, (a, b) = _figure(2)
    for colour, run in zip(COLOURS, runs, strict=False):
        n = np.arange(1, run.analysis.n_valid + 1)
        a.plot(n, run.analysis.convergence_bit_speed, color=colour, label=run.label)
        b.plot(n, run.analysis.convergence_torque_on_bit, color=colour, label=run.label)
    a.set(xlabel="number of samples n", ylabel="conv(n) of bit speed [rad s$^{-1/2}$]")
    b.set(xlabel="number of samples n", ylabel="conv(n) of torque on bit [N m s$^{1/2}$]")
    a.legend()
    fig.suptitle("Mean-square convergence")
    return fig


def envelope(runs: list[Run], name: str) -> Figure:
    """Paper Fig. 5 (``bit_speed``) or Fig. 6 (``torque_on_bit``): the percentile envelope."""
    fig, (ax,) = _figure()
    _shade_transition(ax, runs)
    units = TRAJECTORY_BY_NAME[name].units
    for colour, run in zip(COLOURS, runs, strict=False):
        a = run.analysis
        t = a.time
        q = getattr(a, f"{name}_quantiles")
        lo, hi = int(np.argmin(a.levels)), int(np.argmax(a.levels))
        prefix = f"{run.label}: " if len(runs) > 1 else ""
        width = a.levels[hi] - a.levels[lo]
        ax.fill_between(t, q[lo], q[hi], color=colour, alpha=0.25, lw=0,
                        label=f"{prefix}{width:g} % envelope")  # fmt: skip
        ax.plot(t, getattr(a, f"{name}_mean"), color=colour, lw=1.0, label=f"{prefix}mean")
        if len(runs) == 1:
            for k, traj in enumerate(run.trajectories[name]):
                ax.plot(t, traj, color="k", lw=0.3, alpha=0.35,
                        label="samples" if k == 0 else None)  # fmt: skip
    if name == "bit_speed":
        ax.axhline(runs[0].Omega, color="k", ls="--", lw=0.8, label="Omega")
    ax.set(xlabel="time t [s]", ylabel=f"{name.replace('_', ' ')} [{units}]",
           xlim=(runs[0].analysis.time[0], runs[0].analysis.time[-1]))  # fmt: skip
    fig.legend(loc="outside lower center", ncols=4)
    title = "Bit speed" if name == "bit_speed" else "Torque on bit"
    fig.suptitle(f"{title}: envelope over samples")
    return fig


def stuck_probability(runs: list[Run]) -> Figure:
    """The probability of the bit being stuck against time."""
    fig, (ax,) = _figure()
    _shade_transition(ax, runs)
    for colour, run in zip(COLOURS, runs, strict=False):
        ax.plot(run.analysis.time, run.analysis.stuck_probability, color=colour, lw=0.8,
                label=run.label)  # fmt: skip
    ax.set(xlabel="time t [s]", ylabel="P(stuck)", ylim=(0, 1.02))
    fig.legend(loc="outside lower center", ncols=3)
    fig.suptitle("Probability of the bit being stuck")
    return fig


def distributions(runs: list[Run]) -> Figure:
    """Histograms of the peak speed and of the severity before and after the transition."""
    fig, axes = _figure(3)
    labels = {
        "peak_speed": f"peak bit speed [{SUMMARY_BY_NAME['peak_speed'].units}]",
        "severity_before": "severity before t1 [1]",
        "severity_after": "severity at the end [1]",
    }
    for ax, name in zip(axes, labels, strict=True):
        values = [r.summary[name][np.isfinite(r.summary[name])] for r in runs]
        both = np.concatenate(values) if values else np.array([])
        bins = np.histogram_bin_edges(both, bins=40) if both.size else 10
        for colour, run, v in zip(COLOURS, runs, values, strict=False):
            ax.hist(v, bins=bins, color=colour, alpha=0.5, label=run.label)
        ax.set(xlabel=labels[name], ylabel="samples")
        if name != "peak_speed" and both.size:
            ax.set_yscale("log")  # a few stick-slip samples beside the many that settle
    axes[0].legend()
    fig.suptitle("Per-sample distributions")
    return fig


#: The figures drawn from the trajectories' statistics (not for a summary-only run).
NEEDS_TRAJECTORIES = ("fig5_bit_speed_envelope", "fig6_torque_envelope", "stuck_probability")

FIGURES = {
    "fig4_convergence": convergence,
    "fig5_bit_speed_envelope": lambda runs: envelope(runs, "bit_speed"),
    "fig6_torque_envelope": lambda runs: envelope(runs, "torque_on_bit"),
    "stuck_probability": stuck_probability,
    "distributions": distributions,
}


def save(fig: Figure, target: Path, fmt: str) -> None:
    """Save a figure under ``target`` whole: drawn into ``target.partial``, then renamed, so a
    kill or a full disk leaves the earlier figure (or none), never half of one."""
    partial = target.with_name(target.name + ".partial")
    try:
        fig.savefig(partial, dpi=200, format=fmt)
        os.replace(partial, target)
    except OSError as exc:
        partial.unlink(missing_ok=True)
        reason = exc.strerror or str(exc)
        raise StoreError(f"cannot write the figure {str(target)!r}: {reason}") from None
    except BaseException:
        partial.unlink(missing_ok=True)
        raise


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

    if fmt not in FORMATS:
        allowed = ", ".join(FORMATS)
        raise ConfigError("--format", f"{fmt!r} is not allowed; choose one of {allowed}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise StoreError(f"cannot write figures into {str(out)!r}: it is not a directory")
    labels = labels or [None] * len(paths)
    runs = [Run.from_file(p, label) for p, label in zip(paths, labels, strict=True)]
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StoreError(f"cannot create the directory {str(out)!r}: {exc.strerror}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise StoreError(f"cannot write figures into {str(out)!r}: the directory is not writable")
    groups = {"compare": runs} if compare else {run.label: [run] for run in runs}
    written = []
    with matplotlib.rc_context(RC):
        for prefix, group in groups.items():
            for name, draw in FIGURES.items():
                if name in NEEDS_TRAJECTORIES and any(r.analysis.bit_speed_mean is None
                                                      for r in group):  # fmt: skip
                    continue  # a summary-only run: no envelopes, no P(stuck) against time
                target = out / f"{prefix}_{name}.{fmt}"
                save(draw(group), target, fmt)
                written.append(target)
    return written

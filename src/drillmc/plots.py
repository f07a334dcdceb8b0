"""Figures from post-processed results: the paper's Fig. 4-6 and the stick-slip statistics;
a sweep's stability map and a sensitivity study's Sobol indices.

Matplotlib's object interface only (``Figure``, no pyplot state, no display needed). Each
function takes one or more :class:`Run` and returns a figure; several runs are overlaid on common
axes (``drillmc plot A.h5 B.h5 --compare``).
"""

from __future__ import annotations

import os
import secrets
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from . import post
from .errors import StoreError
from .schema import SUMMARY_BY_NAME, TRAJECTORY_BY_NAME
from .store import open_result

FORMATS = ("png", "pdf", "svg")
N_TRAJECTORIES = 3
COLOURS = ("C0", "C3", "C2", "C1")
PAPER_SIZE = (6.5, 3.4)  # inches: one text-width figure
RC = {
    "font.size": 9,
    "axes.titlesize": 9,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
}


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
                Omega=float(np.median(result.parameters["Omega"]))
                if "Omega" in result.parameters
                else float(np.nanmedian(result.summary["peak_speed"])) / 2,
                trajectories={
                    name: np.asarray(getattr(result, name)[valid.tolist()])
                    for name in post.TRAJECTORIES
                }
                if result.has_trajectories
                else {},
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
        ax.fill_between(
            t, q[lo], q[hi], color=colour, alpha=0.25, lw=0, label=f"{prefix}{width:g} % envelope"
        )
        ax.plot(t, getattr(a, f"{name}_mean"), color=colour, lw=1.0, label=f"{prefix}mean")
        if len(runs) == 1:
            for k, traj in enumerate(run.trajectories[name]):
                ax.plot(
                    t, traj, color="k", lw=0.3, alpha=0.35, label="samples" if k == 0 else None
                )
    if name == "bit_speed":
        ax.axhline(runs[0].Omega, color="k", ls="--", lw=0.8, label="Omega")
    ax.set(
        xlabel="time t [s]",
        ylabel=f"{name.replace('_', ' ')} [{units}]",
        xlim=(runs[0].analysis.time[0], runs[0].analysis.time[-1]),
    )
    fig.legend(loc="outside lower center", ncols=4)
    title = "Bit speed" if name == "bit_speed" else "Torque on bit"
    fig.suptitle(f"{title}: envelope over samples")
    return fig


def stuck_probability(runs: list[Run]) -> Figure:
    """The probability of the bit being stuck against time."""
    fig, (ax,) = _figure()
    _shade_transition(ax, runs)
    for colour, run in zip(COLOURS, runs, strict=False):
        ax.plot(
            run.analysis.time,
            run.analysis.stuck_probability,
            color=colour,
            lw=0.8,
            label=run.label,
        )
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


def mode_shapes(
    modes, names, n_modes: int | None = None, reflection: tuple | None = None
) -> Figure:
    """The string's mode shapes (``drillmc modes --plot``): each mode's amplitude at every
    inertia, top to bottom, labelled with its frequency [Hz]; the lowest ``n_modes`` (by default
    all, at most :data:`MODE_LEGEND`). ``reflection``: ``(f [Hz], |r|)`` of the top, drawn in a
    panel beside them with the modes' frequencies marked."""
    fig, axes = _figure(2 if reflection is not None else 1)
    ax = axes[0]
    if reflection is not None:
        f, r = reflection
        right = axes[1]
        right.plot(f, r, color="C0")
        for m in range(min(len(modes.frequencies), MODE_LEGEND)):
            if modes.frequencies[m] > 0:
                right.axvline(modes.frequencies[m], color="0.7", lw=0.8, ls="--")
        right.set_xlabel("frequency [Hz]")
        right.set_ylabel("|r| of a speed wave at the top")
        right.set_ylim(0.0, 1.05)
        right.set_title("top's reflection", fontsize="medium")
    # all of them by default, up to MODE_LEGEND: a thousand overlaid shapes cannot be read
    count = min(len(modes.frequencies), MODE_LEGEND if n_modes is None else n_modes)
    depth = np.arange(len(names))
    # A long string (up to 1000 inertias) is drawn as lines: a marker per inertia, a label per
    # tick and a legend entry per mode took most of a minute to draw and could not be read.
    marker = "o" if len(names) <= MODE_MARKERS else None
    for m in range(count):
        ax.plot(
            modes.shapes[m],
            depth,
            marker=marker,
            label=f"mode {modes.numbers[m]}: {modes.frequencies[m]:.4g} Hz",
        )
    ax.axvline(0.0, color="0.6", lw=0.8)
    ticks = np.unique(np.linspace(0, len(names) - 1, min(len(names), MODE_TICKS)).round())
    ax.set_yticks(ticks, [names[int(i)] for i in ticks])
    ax.invert_yaxis()
    ax.set_xlabel("amplitude (largest 1)")
    ax.set_title("undamped mode shapes, top to bottom", fontsize="medium")
    if count <= MODE_LEGEND:
        fig.legend(loc="outside right upper", fontsize="small")
    else:
        ax.set_title(
            f"undamped mode shapes, top to bottom (the lowest {count}: "
            f"{modes.frequencies[0]:.4g} to {modes.frequencies[count - 1]:.4g} Hz)"
        )
    return fig


#: Most inertias drawn with a marker each, inertias labelled on the depth axis, and modes named
#: in a legend, in :func:`mode_shapes`.
MODE_MARKERS = 60
MODE_TICKS = 15
MODE_LEGEND = 20


def save(fig: Figure, target: Path, fmt: str, metadata: dict[str, str] | None = None) -> None:
    """Save a figure under ``target`` whole: drawn into a new file of its own beside it
    (``NAME.png.<unique>.partial``, created exclusively, never through a link), then renamed
    over ``target``, so a kill or a full disk leaves the earlier figure (or none), never half
    of one, and two plotters drawing into one directory at once each rename only a figure
    they drew whole (the last rename stays). ``metadata``: the file's own (matplotlib's
    ``savefig(metadata=...)``, e.g. PNG ``Description``)."""
    partial, fd = _new_partial(target)
    try:
        with os.fdopen(fd, "wb") as handle:
            fig.savefig(handle, dpi=200, format=fmt, metadata=metadata)
        os.replace(partial, target)
    except OSError as exc:
        partial.unlink(missing_ok=True)
        reason = exc.strerror or str(exc)
        raise StoreError(f"cannot write the figure {str(target)!r}: {reason}") from None
    except BaseException:
        partial.unlink(missing_ok=True)
        raise


def _new_partial(target: Path) -> tuple[Path, int]:
    """A file created for ``target``'s drawing under a name no other process uses (``O_EXCL``:
    never an existing file or a link), with the permissions a plain file gets (the umask's)."""
    for _ in range(100):
        partial = target.with_name(f"{target.name}.{os.getpid()}.{secrets.token_hex(4)}.partial")
        try:
            fd = os.open(partial, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise StoreError(
                f"cannot write the figure {str(target)!r}: {exc.strerror or exc}"
            ) from None
        return partial, fd
    raise StoreError(f"cannot write the figure {str(target)!r}: no free name for its drawing")


def stick_slip_map(sidecar, config) -> Figure:
    """A sweep's P(stick-slip) before t1 and after t2: curves with their 95 % intervals (one
    grid key) or heat maps (the first two keys; any further key at its first value), the axes
    named by the settings' long names and units, with the paper model's linear-stability
    boundary of steady sliding (:func:`drillmc.sweep.stability_margin` = 0, the other
    parameters at their means) where a key sets one of its parameters. Legends sit below
    the axes, off the data."""
    from . import sweep  # noqa: PLC0415

    grid, data = config.study, sidecar.data
    dims = grid.dims[:2]
    first = tuple(slice(None) if d in dims else 0 for d in grid.dims)
    centres = sweep.centres(config)
    names = [sweep.stability_parameter(k) if centres is not None else None for k in grid.keys[:2]]
    labels = [_axis_label(key, config.model) for key in grid.keys[:2]]
    fig, axes = _figure(2)
    for ax, window, layer in zip(axes, ("before", "after"), (1, 2), strict=True):
        fraction = data[f"stick_slip_{window}_fraction"][first]
        title = f"P(stick-slip {'before t1' if window == 'before' else 'after t2'})"
        if len(dims) == 1:
            x = data[dims[0]]
            low, high = (data[f"stick_slip_{window}_fraction_{e}"][first] for e in ("low", "high"))
            ax.fill_between(x, low, high, color="C0", alpha=0.25, label="95 % Wilson interval")
            ax.plot(x, fraction, "o-", color="C0", label=title)
            if names[0] is not None:
                fine = np.linspace(x.min(), x.max(), 2001)
                margin = sweep.stability_margin({**centres, names[0]: fine}, layer)
                for i, crossing in enumerate(fine[1:][np.diff(np.sign(margin)) != 0]):
                    ax.axvline(
                        crossing,
                        color="C3",
                        ls="--",
                        label=None if i else f"linear stability boundary, layer {layer}",
                    )
            ax.set(xlabel=labels[0], ylabel=title, ylim=(-0.02, 1.02))
            _legend_below(ax)
            continue
        x, y = data[dims[0]], data[dims[1]]
        mesh = ax.pcolormesh(x, y, fraction.T, shading="nearest", vmin=0, vmax=1, cmap="viridis")
        if any(n is not None for n in names):
            X, Y = np.meshgrid(
                np.linspace(x.min(), x.max(), 400), np.linspace(y.min(), y.max(), 400)
            )
            p = {**centres, **{n: v for n, v in zip(names, (X, Y), strict=True) if n}}
            margin = sweep.stability_margin(p, layer)
            if margin.min() < 0 < margin.max():
                ax.contour(X, Y, margin, levels=[0.0], colors="C3", linestyles="--")
                ax.plot([], [], "C3--", label=f"linear stability boundary, layer {layer}")
                _legend_below(ax)
        fig.colorbar(mesh, ax=ax, label=title)
        ax.set(xlabel=labels[0], ylabel=labels[1], title=title)
    rest = [f"{k} = {v[0]}" for k, v in zip(grid.keys[2:], grid.values[2:], strict=True)]
    fig.suptitle(
        f"Stability map, {config.samples_per_cell} samples a cell"
        + (f" ({', '.join(rest)})" if rest else "")
    )
    return fig


#: The significance level the comparison of kinds of top marks (McNemar's exact test).
SIGNIFICANCE = 0.05


def controller_map(sidecar, config) -> Figure:
    """A sweep over kinds of top (``--grid top.kind=...``), kind against kind on the same rock:
    in the top row each kind's P(stick-slip after t2), in the bottom row each later kind's
    difference from the first, its cells significant at 5 % (McNemar's exact test on the
    paired samples) marked with a dot. Over the grid's first two other keys: heat maps, or
    curves with their 95 % Wilson intervals for one key (any further key at its first
    value)."""
    grid, data = config.study, sidecar.data
    axis = grid.keys.index("top.kind")
    kinds = [str(k) for k in grid.values[axis]]
    others = [i for i in range(len(grid.keys)) if i != axis][:2]
    dims = [grid.dims[i] for i in others]
    labels = [_axis_label(grid.keys[i], config.model) for i in others]
    first = tuple(slice(None) if i in others or i == axis else 0 for i in range(len(grid.keys)))

    def of(name: str, k: int) -> np.ndarray:
        return np.take(data[name][first], k, axis=axis)

    n = len(kinds)
    fig = Figure(figsize=(4.0 * n, 6.4), layout="constrained")
    axes = fig.subplots(2, n, squeeze=False)
    for k, kind in enumerate(kinds):
        top, bottom = axes[0][k], axes[1][k]
        p, diff, sig = (
            of("stick_slip_after_fraction", k),
            of("stick_slip_after_difference", k),
            of("stick_slip_after_difference_p", k) < SIGNIFICANCE,
        )
        if not dims:  # the kinds alone: bars
            low, high = (
                of("stick_slip_after_fraction_low", k),
                of("stick_slip_after_fraction_high", k),
            )
            top.bar([0], [p], yerr=[[p - low], [high - p]], color=f"C{k}")
            top.set(xticks=[], ylim=(0, 1.02), ylabel="P(stick-slip after t2)", title=kind)
        elif len(dims) == 1:
            x = data[dims[0]]
            low, high = (
                of("stick_slip_after_fraction_low", k),
                of("stick_slip_after_fraction_high", k),
            )
            top.fill_between(x, low, high, color=f"C{k}", alpha=0.25)
            top.plot(x, p, "o-", color=f"C{k}")
            top.set(xlabel=labels[0], ylabel="P(stick-slip after t2)", ylim=(-0.02, 1.02))
            top.set_title(kind)
        else:
            x, y = data[dims[0]], data[dims[1]]
            mesh = top.pcolormesh(x, y, p.T, shading="nearest", vmin=0, vmax=1, cmap="viridis")
            top.set(xlabel=labels[0], ylabel=labels[1], title=f"{kind}: P(stick-slip after t2)")
            if k == n - 1:
                fig.colorbar(mesh, ax=top, label="P(stick-slip after t2)")
        if k == 0:
            bottom.axis("off")
            bottom.text(
                0.5,
                0.5,
                f"below: each kind less {kind},\n{config.samples_per_cell} paired samples a cell;"
                f"\ndots: significant at {SIGNIFICANCE:.0%}\n(McNemar's exact test)",
                ha="center",
                va="center",
                transform=bottom.transAxes,
            )
            continue
        if len(dims) < 2:
            x = data[dims[0]] if dims else np.zeros(1)
            bottom.axhline(0.0, color="0.5", lw=0.8)
            bottom.plot(x, np.atleast_1d(diff), "o-" if dims else "o", color=f"C{k}")
            bottom.plot(x[np.atleast_1d(sig)], np.atleast_1d(diff)[np.atleast_1d(sig)], "k.", ms=9)
            bottom.set(
                xlabel=labels[0] if dims else "",
                ylabel=f"difference from {kinds[0]}",
                ylim=(-1.02, 1.02),
            )
            continue
        mesh = bottom.pcolormesh(x, y, diff.T, shading="nearest", vmin=-1, vmax=1, cmap="RdBu_r")
        X, Y = np.meshgrid(x, y, indexing="ij")
        bottom.plot(X[sig], Y[sig], "k.", ms=4)
        bottom.set(xlabel=labels[0], ylabel=labels[1], title=f"{kind} less {kinds[0]}")
        if k == n - 1:
            fig.colorbar(mesh, ax=bottom, label="difference in P(stick-slip after t2)")
    rest = [
        f"{grid.keys[i]} = {grid.values[i][0]}"
        for i in range(len(grid.keys))
        if i != axis and i not in others
    ]
    fig.suptitle(
        f"Kinds of top on the same rock, {config.samples_per_cell} samples a cell"
        + (f" ({', '.join(rest)})" if rest else "")
    )
    return fig


def _axis_label(key: str, model) -> str:
    """``long name [units]`` of a grid key (:func:`drillmc.sweep.axis_label`)."""
    from .sweep import axis_label  # noqa: PLC0415

    long_name, units = axis_label(key, model)
    return f"{long_name} [{units}]" if units not in ("", "1") else long_name


def _legend_below(ax) -> None:
    """The axes' legend under the axes, outside the data."""
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), fontsize="small", frameon=False)


def sobol_indices(sidecar) -> Figure:
    """A sensitivity study's first-order and total Sobol indices of a few summaries, with their
    95 % bootstrap intervals as whiskers."""
    from .sensitivity import TABLE_SUMMARIES  # noqa: PLC0415

    data = sidecar.data
    parameters = [str(p) for p in data["parameter"]]
    summaries = [str(s) for s in data["summary"]]
    shown = [s for s in TABLE_SUMMARIES if s in summaries]
    fig, axes = _figure(2)
    x = np.arange(len(parameters))
    width = 0.8 / max(1, len(shown))
    for ax, index in zip(axes, ("S1", "ST"), strict=True):
        for k, (name, colour) in enumerate(zip(shown, [f"C{i}" for i in range(10)], strict=False)):
            i = summaries.index(name)
            value = data[index][i]
            low, high = data[f"{index}_low"][i], data[f"{index}_high"][i]
            err = np.nan_to_num(np.clip([value - low, high - value], 0, None))
            ax.bar(
                x + (k - (len(shown) - 1) / 2) * width,
                value,
                width,
                yerr=err,
                color=colour,
                capsize=2,
                label=name,
            )
        ax.set_xticks(x, parameters)
        highs = [np.nanmax(data[f"{index}_high"][summaries.index(n)]) for n in shown]
        top = np.nanmax([1.0, *highs])
        ax.set(
            ylabel=f"{'first-order' if index == 'S1' else 'total'} Sobol index {index}",
            ylim=(0, max(1.05, 1.05 * top)),
        )
    axes[1].legend(fontsize=7)
    fig.suptitle(
        f"Sobol indices (n = {sidecar.attrs.get('base_samples')}, 95 % bootstrap intervals)"
    )
    return fig


def _low_passed(fit, name: str) -> np.ndarray:
    """A fit file's signal ``name`` (``data/bit_speed``, ``validate/fit/torque_on_bit``, ...)
    low-passed by the calibration's filter (10 Hz), on its time grid."""
    from .measurement import low_pass  # noqa: PLC0415

    time = fit.data[f"{name.rpartition('/')[0]}/time"]
    return low_pass(fit.data[name], float(np.median(np.diff(time))))


def fit_signals(fit, group: str = "") -> Figure:
    """A fit's bit speed and torque on bit against time: measured (as recorded, and low-passed
    at 10 Hz) and fitted (low-passed by the same filter); ``group`` ``"validate/"``: on its
    validation window."""
    d = {name[len(group) :]: v for name, v in fit.data.items() if name.startswith(group)}
    t = d["data/time"]
    fig = Figure(figsize=(PAPER_SIZE[0], 1.6 * PAPER_SIZE[1]), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    labels = ("bit speed [rad/s]", "torque channel [N m]")
    for ax, name, label in zip(axes, ("bit_speed", "torque_on_bit"), labels, strict=True):
        ax.plot(t, d[f"data/{name}"], color="0.75", lw=0.6, label="measured")
        ax.plot(
            t,
            _low_passed(fit, f"{group}data/{name}"),
            color="k",
            lw=1.0,
            label="measured, 10 Hz low-pass",
        )
        ax.plot(
            d["fit/time"],
            _low_passed(fit, f"{group}fit/{name}"),
            color="C0",
            lw=1.0,
            label="fitted, 10 Hz low-pass",
        )
        ax.set(ylabel=label)
    axes[0].plot(t, d["data/top_speed"], color="C1", lw=0.6, alpha=0.7, label="top speed (drive)")
    axes[0].legend(loc="upper right", ncols=2)
    axes[1].set(xlabel="time [s]")
    if group:
        t0, t1 = (float(v) for v in fit.attrs["validate_window"])
        fig.suptitle(
            f"Validation on {t0:g}-{t1:g} s of {fit.attrs.get('source')} (no refit): "
            f"cost {fit.attrs['validate_cost']:.3g} (fit window "
            f"{fit.attrs['cost']:.3g})"
        )
    else:
        fig.suptitle(
            f"Calibration against {fit.attrs.get('source')}: cost "
            f"{fit.attrs['cost']:.3g} (Coulomb only {fit.attrs['cost_coulomb']:.3g})"
        )
    return fig


def fit_cycles(fit, group: str = "") -> Figure:
    """The hysteresis cycles, torque on bit against bit speed (10 Hz low-pass), measured and
    fitted, overlaid; ``group`` ``"validate/"``: on its validation window."""
    fig, (ax,) = _figure(1)
    for part, colour, label in (("data", "k", "measured"), ("fit", "C0", "fitted")):
        ax.plot(
            _low_passed(fit, f"{group}{part}/bit_speed"),
            _low_passed(fit, f"{group}{part}/torque_on_bit"),
            color=colour,
            lw=0.8,
            label=label,
        )
    where = "validation window, no refit" if group else "fit window"
    ax.set(
        xlabel="bit speed [rad/s]",
        ylabel="torque channel [N m]",
        title=f"Hysteresis cycle (10 Hz low-pass; {where})",
    )
    ax.legend()
    return fig


def fit_posterior(fit) -> Figure:
    """Pair plots of the posterior draws: histograms on the diagonal, scatter below, the best
    fit marked."""
    names = str(fit.attrs["fitted"]).split(",")
    n = len(names)
    fig = Figure(figsize=(PAPER_SIZE[0], PAPER_SIZE[0]), layout="constrained")
    axes = fig.subplots(n, n, squeeze=False)
    for i, yi in enumerate(names):
        for j, xj in enumerate(names):
            ax = axes[i][j]
            if j > i:
                ax.set_axis_off()
                continue
            x = fit.data[f"posterior/{xj}"]
            if i == j:
                ax.hist(x, bins=30, color="C0")
                ax.axvline(float(fit.data[f"best/{xj}"]), color="C3", lw=0.8)
                ax.set_yticks([])
            else:
                ax.plot(x, fit.data[f"posterior/{yi}"], ".", ms=1, color="C0", alpha=0.3)
                ax.plot(
                    float(fit.data[f"best/{xj}"]), float(fit.data[f"best/{yi}"]), "+", color="C3"
                )
            ax.tick_params(labelsize=5)
            if i == n - 1:
                ax.set_xlabel(xj, fontsize=7)
            if j == 0 and i > 0:
                ax.set_ylabel(yi, fontsize=7)
    fig.suptitle(f"Posterior ({len(fit.data['posterior/draw'])} draws; best fit in red)")
    return fig


def fit_predictive(fit) -> Figure:
    """The posterior predictive 99 % envelope of the low-passed bit speed around the measured
    one."""
    d = fit.data
    t = d["fit/time"]
    fig, (ax,) = _figure(1)
    ax.fill_between(
        t,
        d["predictive/bit_speed_low"],
        d["predictive/bit_speed_high"],
        color="C0",
        alpha=0.3,
        lw=0,
        label="99 % posterior predictive",
    )
    ax.plot(
        d["data/time"],
        _low_passed(fit, "data/bit_speed"),
        color="k",
        lw=0.8,
        label="measured, 10 Hz low-pass",
    )
    ax.set(xlabel="time [s]", ylabel="bit speed [rad/s]")
    ax.legend(loc="upper right")
    return fig


def fit_figures(path: Path) -> dict[str, Figure]:
    """A fit file's figures by name (the posterior's only where it has one, the validation's
    only where it has one)."""
    from .sidecar import check_sidecar_source, read_sidecar  # noqa: PLC0415

    fit = read_sidecar(path, "fit")
    check_sidecar_source(fit)
    figures = {"signals": fit_signals(fit), "cycles": fit_cycles(fit)}
    if "validate/fit/time" in fit.data:
        figures |= {
            "validate_signals": fit_signals(fit, "validate/"),
            "validate_cycles": fit_cycles(fit, "validate/"),
        }
    if "posterior/draw" in fit.data:
        figures |= {"posterior": fit_posterior(fit), "predictive": fit_predictive(fit)}
    return figures


def _grid(n: int, height: float) -> tuple[Figure, list]:
    """A figure of ``n`` panels, up to three a row."""
    cols = min(n, 3)
    rows = -(-n // cols)
    fig = Figure(figsize=(PAPER_SIZE[0], height * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel().tolist()
    for ax in axes[n:]:
        ax.set_axis_off()
    return fig, axes[:n]


def comparison_cycles(rows) -> Figure:
    """``drillmc compare``: each model's hysteresis cycle on the validation window over the
    record's (10 Hz low-pass), a panel a model, in the order of the ranking."""
    ranked = sorted(rows, key=lambda r: r.rank)
    fig, axes = _grid(len(ranked), 0.8 * PAPER_SIZE[1])
    for ax, r in zip(axes, ranked, strict=True):
        fit = r.entry.sidecar
        ax.plot(
            _low_passed(fit, "validate/data/bit_speed"),
            _low_passed(fit, "validate/data/torque_on_bit"),
            color="k",
            lw=0.7,
            label="record",
        )
        ax.plot(
            _low_passed(fit, "validate/fit/bit_speed"),
            _low_passed(fit, "validate/fit/torque_on_bit"),
            color="C0",
            lw=0.7,
            label="model",
        )
        width = r.merit["validate"][1].cycle_width
        ax.set_title(f"{r.rank}. {r.entry.label}: width {width:.2g} N m", fontsize=7)
        ax.tick_params(labelsize=6)
    axes[0].legend(fontsize=6)
    record = ranked[0].merit["validate"][0].cycle_width
    fig.supxlabel("bit speed [rad/s]", fontsize=8)
    fig.supylabel("torque channel [N m]", fontsize=8)
    fig.suptitle(f"Hysteresis cycles on the validation window (record's width {record:.2g} N m)")
    return fig


def comparison_signals(rows) -> Figure:
    """``drillmc compare``: each model's bit speed and torque on the validation window against
    time over the record's (10 Hz low-pass), a row a model, in the order of the ranking."""
    ranked = sorted(rows, key=lambda r: r.rank)
    fig = Figure(
        figsize=(PAPER_SIZE[0], 0.7 * PAPER_SIZE[1] * len(ranked) + 0.6), layout="constrained"
    )
    axes = fig.subplots(len(ranked), 2, squeeze=False, sharex=True)
    for row, r in zip(axes, ranked, strict=True):
        fit = r.entry.sidecar
        t = fit.data["validate/data/time"]
        for ax, name, unit in zip(
            row, ("bit_speed", "torque_on_bit"), ("rad/s", "N m"), strict=True
        ):
            ax.plot(
                t, _low_passed(fit, f"validate/data/{name}"), color="k", lw=0.7, label="record"
            )
            ax.plot(t, _low_passed(fit, f"validate/fit/{name}"), color="C0", lw=0.7, label="model")
            ax.set_ylabel(f"[{unit}]", fontsize=7)
            ax.tick_params(labelsize=6)
        row[0].set_title(f"{r.rank}. {r.entry.label}: bit speed", fontsize=7)
        row[1].set_title(
            f"torque channel (validation cost {r.entry.validate_cost:.3g})", fontsize=7
        )
    axes[0][0].legend(fontsize=6, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]", fontsize=7)
    fig.suptitle("Signals on the validation window (10 Hz low-pass; no model was fitted on it)")
    return fig


def comparison_ranking(rows) -> Figure:
    """``drillmc compare``: each model's cost on the validation window (the ranking) beside its
    cost on the fit window, best first, with its BIC above the best."""
    ranked = sorted(rows, key=lambda r: r.rank)
    fig, (ax,) = _figure(1)
    width, height = PAPER_SIZE
    fig.set_size_inches(width, max(height, 0.45 * len(ranked) + 1.0))  # two label lines a model
    y = np.arange(len(ranked))
    ax.barh(
        y - 0.2,
        [r.entry.validate_cost for r in ranked],
        height=0.4,
        color="C0",
        label="validation window (ranked)",
    )
    ax.barh(y + 0.2, [r.entry.cost for r in ranked], height=0.4, color="0.6", label="fit window")
    best = min((r.bic for r in ranked if np.isfinite(r.bic)), default=np.nan)
    ax.set_yticks(
        y,
        [f"{r.rank}. {r.entry.label}\n(k {r.entry.k}, BIC +{r.bic - best:.3g})" for r in ranked],
        fontsize=7,
    )
    ax.invert_yaxis()
    ax.set(xlabel="cost (dimensionless)", title="Ranking on the validation window")
    ax.legend(fontsize=7)
    return fig

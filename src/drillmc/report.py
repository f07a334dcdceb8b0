"""The paper's study from scratch: both transitions run, post-processed, drawn and reported,
and the two studies the paper could not afford.

:func:`reproduce` is what ``drillmc reproduce`` (the main job) does: ``DIR/step.h5`` and
``DIR/linear.h5`` with their analyses (``DIR/step.post.h5``, ...), every figure, and
``DIR/report.md`` with the table that :func:`table` prints; then (unless ``paper_only``) a
stability map of the step transition over ``Omega x T_sb1.mean`` (``DIR/map.h5``,
``DIR/map.sweep.h5``) and the Sobol indices of its six random parameters (``DIR/sobol.h5``,
``DIR/sobol.sensitivity.h5``), with their figures and a section of the report that states what
they show (:func:`beyond`).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import design, drawing, ensemble, post, sensitivity, sweep
from .config import Config, load_config
from .errors import StoreError
from .progress import Progress, given

SHAPES = ("step", "linear")
#: The studies beyond the paper: their files in DIR.
STUDIES = ("map", "sobol", "controllers")
#: The stability map's grid (step transition) and samples per cell.
MAP_GRID = ("parameters.Omega=2:26:13", "parameters.T_sb1.mean=5.0:7.0:5")
MAP_SAMPLES = 64
#: The sensitivity study's rows per Saltelli matrix (n (d + 2) = 2048 runs for d = 6).
SOBOL_SAMPLES = 256
#: The paper's question with a driven top (issue 30 point 7): the step study's string and rock
#: under each kind of top on the same samples, the paper's prescribed speed first, then a top
#: drive of ten times the bit's inertia at the paper's Omega under each controller, tuned to the
#: one-inertia string (zeta = sqrt(k J_b) = 0.048 N m s/rad): the stiff PI of Simulator4nDOF,
#: the soft speed (impedance tuning, half the top's inertia compensated) and the Z-torque with
#: gains of its own, as the field case's (k_p = 4 zeta, a small k_i, g = 0.25: its impedance
#: and stiff tunings are linearly unstable here; 4 ms low-passes, which the paper's 10 ms step
#: follows). Data, as a configuration's ``[top.kinds.KIND]`` tables say it.
CONTROLLER_TOPS = """
[top.kinds.pi]
J = 0.318
c_r = 0.0
tune = "stiff"

[top.kinds.soft_speed]
J = 0.318
c_r = 0.0
tune = "impedance"
J_c = 0.159

[top.kinds.z_torque]
J = 0.318
c_r = 0.0
tune = "none"
k_p = 0.1927
k_i = 0.01
g = 0.25
zeta = 0.04818
lp = 0.004
"""
#: Its samples a kind.
CONTROLLER_SAMPLES = 1000
#: Summaries the report ranks the parameters of.
RANKED = ("stick_slip_after", "severity_after", "peak_speed", "int_w2")
#: The paper runs' ``output.compression``: gzip (lossless) keeps them a seventh of 1.6 GB.
DEFAULT_COMPRESSION = "gzip"
#: The start-up stick ends by about 4.1 s: the envelope's minimum is taken after this [s].
AFTER_STARTUP = 5.0


@dataclass
class ShapeReport:
    """One transition's row of the report."""

    shape: str
    config: Config
    analysis: post.Analysis
    seconds: float

    @property
    def samples_per_second(self) -> float:
        return self.config.n_samples / self.seconds

    def speed_envelope(self) -> tuple[float, float]:
        """Minimum of the lowest and maximum of the highest bit-speed level, t > 5 s [rad/s]."""
        a = self.analysis
        late = a.time > AFTER_STARTUP
        q = a.bit_speed_quantiles
        return float(q[np.argmin(a.levels), late].min()), float(q[np.argmax(a.levels)].max())


def paper_config(shape: str, n_samples: int | None = None, seed: int | None = None) -> Config:
    """The paper's configuration for one transition shape, built from the defaults.

    Built from :data:`~drillmc.config.DEFAULTS` (docs/spec.md section 4), not read from
    ``configs/paper_<shape>.toml``: an installed package has no ``configs/``, and a run must not
    depend on where it is started. The two files write the same configuration out key by key
    (``tests/test_config_files.py`` holds them equal).

    Parameters
    ----------
    shape
        ``"step"`` or ``"linear"`` (``transition.shape``).
    n_samples, seed
        Replace ``simulation.n_samples`` (10,000) and ``simulation.seed`` (20171203).

    Raises
    ------
    ConfigError
        A shape, sample count or seed that is not allowed.
    """
    return load_config(None, overrides=[f"transition.shape={shape}"], samples=n_samples, seed=seed)


def reproduce(
    out_dir: str | Path,
    n_samples: int | None = None,
    *,
    seed: int | None = None,
    force: bool = False,
    progress: Progress | None = None,
    fmt: str = "png",
    paper_only: bool = False,
    compression: str = DEFAULT_COMPRESSION,
) -> list[ShapeReport]:
    """Run, post-process and draw both paper transitions into ``out_dir``, then (unless
    ``paper_only``) the stability map and the Sobol indices; write the report.

    The two runs store every sample's trajectories (the envelopes are quantiles over every
    sample at every output time), with ``compression`` (``output.compression``): gzip by
    default, lossless, so every value, envelope, statistic and figure is the same as without
    it (``"none"``), in about a seventh of the space (10,000 samples a shape: 830 MB a file
    without it). ``progress`` is told of every run's samples, a piece of work a run (as
    :func:`drillmc.run` tells it)."""
    progress = given(progress)  # before any work
    out = Path(out_dir)
    configs = {
        shape: paper_config(shape, n_samples, seed).replace(compression=compression)
        for shape in SHAPES
    }
    runs = dict(configs) if paper_only else configs | _study_configs(seed)
    _make_directory(out, runs, force=force)  # every check before any work
    rows = []
    for shape, config in configs.items():
        path = out / f"{shape}.h5"
        start = time.perf_counter()
        ensemble.run(config, path, force=force, progress=progress).close()
        seconds = time.perf_counter() - start
        rows.append(ShapeReport(shape, config, post.post_file(path), seconds))
    paths = [out / f"{shape}.h5" for shape in SHAPES]
    figures = drawing.plot_files(paths, out, fmt=fmt)
    figures += drawing.plot_files(paths, out, fmt=fmt, compare=True)
    text = markdown(rows, [f.name for f in figures])
    if not paper_only:
        base = paper_config("step", seed=seed)
        options = {"force": force, "progress": progress}
        sweep.run(
            base.replace(n_samples=MAP_SAMPLES),
            design.parse_grids(MAP_GRID),
            out / "map.h5",
            **options,
        )
        sensitivity.run(base.replace(n_samples=SOBOL_SAMPLES), out / "sobol.h5", **options)
        kinds, grid = controller_study(seed)
        sweep.run(kinds, grid, out / "controllers.h5", **options)
        studies = [out / f"{name}.h5" for name in STUDIES]
        extra = [f.name for f in drawing.plot_files(studies, out, fmt=fmt)]
        driven = [f for f in extra if f.startswith("controllers_")]
        text += beyond(out / "map.h5", out / "sobol.h5", [f for f in extra if f not in driven])
        text += controllers(out / "controllers.h5", driven)
    report = out / "report.md"
    partial = report.with_name(report.name + ".partial")
    try:
        partial.write_text(text)
        os.replace(partial, report)  # whole, or the earlier one
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise StoreError(f"cannot write {str(report)!r}: {exc.strerror or exc}") from None
    return rows


def _study_configs(seed: int | None) -> dict[str, Config]:
    """The studies' run configurations by file stem, as :func:`drillmc.sweep.run` and
    :func:`drillmc.sensitivity.run` make them (for the disk space they need)."""
    from .config import with_study  # noqa: PLC0415

    base = paper_config("step", seed=seed)
    sobol = base.replace(n_samples=SOBOL_SAMPLES)
    return {
        "map": with_study(base.replace(n_samples=MAP_SAMPLES), design.parse_grids(MAP_GRID)),
        "sobol": with_study(sobol, sensitivity.design(sobol)),
        "controllers": with_study(*controller_study(seed)),
    }


def controller_study(seed: int | None = None) -> tuple[Config, design.Grid]:
    """The step study under each kind of top (:data:`CONTROLLER_TOPS`): its configuration
    (:data:`CONTROLLER_SAMPLES` samples a kind) and its grid over ``top.kind``, the paper's
    prescribed speed first."""
    import tomllib  # noqa: PLC0415

    from .config import config_from_dict  # noqa: PLC0415
    from .tops import PRESCRIBED  # noqa: PLC0415

    raw = paper_config("step", CONTROLLER_SAMPLES, seed).to_dict()
    raw["top"] = tomllib.loads(CONTROLLER_TOPS)["top"]
    kinds = (PRESCRIBED.kind, *raw["top"]["kinds"])
    return config_from_dict(raw), design.Grid(("top.kind",), (kinds,))


def _make_directory(out: Path, runs: dict[str, Config], *, force: bool) -> None:
    """Check, before any work, that ``out`` can be made (or is) a directory to write into, that
    nothing in it is in the way (:func:`drillmc.store.check_writable`: a run's file that
    exists, without ``force``; anything but a regular file where a file goes) and that the runs'
    files fit the free space (:func:`drillmc.store.check_space`); then make it.

    Raises
    ------
    StoreError
        One line: ``out`` or one of its parents is a file (not a directory), the nearest
        existing one is not writable (a read-only mount), or the checks above fail.
    """
    from .files import file_kind  # noqa: PLC0415
    from .store import check_space, check_writable, estimated_bytes  # noqa: PLC0415

    probe = out
    while not os.path.lexists(probe) and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir():
        kind = "a regular file" if probe.is_file() else file_kind(os.lstat(probe).st_mode)
        raise StoreError(
            f"cannot write into {str(out)!r}: {str(probe)!r} is {kind}, not a "
            "directory; give another {out_dir}",
            refers=("out_dir",),
        )
    if not os.access(probe, os.W_OK | os.X_OK):
        raise StoreError(
            f"cannot write into {str(out)!r}: directory {str(probe)!r} is not writable"
        )
    if probe == out:
        for name in runs:
            check_writable(out / f"{name}.h5", force=force)
        analyses = [post.analysis_path(out / f"{s}.h5") for s in SHAPES]
        if "map" in runs:
            analyses += [
                sweep.analysis_path(out / "map.h5"),
                sensitivity.analysis_path(out / "sobol.h5"),
                sweep.analysis_path(out / "controllers.h5"),
            ]
        for path in [*analyses, out / "report.md"]:
            check_writable(path, force=True)  # replaced whole; refused if not a regular file
    check_space(probe / "report.md", sum(estimated_bytes(c) for c in runs.values()))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StoreError(f"cannot make the directory {str(out)!r}: {exc.strerror}") from None


def table(rows: list[ShapeReport]) -> str:
    """The report's markdown table: one column per transition shape."""

    def fraction(r: ShapeReport, i: int) -> str:
        a = r.analysis
        return (
            f"{100 * a.stick_slip_fraction[i]:.2f} % "
            f"[{100 * a.stick_slip_low[i]:.2f}, {100 * a.stick_slip_high[i]:.2f}]"
        )

    def envelope(r: ShapeReport) -> tuple[str, str]:
        lo, hi = r.speed_envelope()
        omega = float(np.median(r.config.parameters["Omega"].bounds))
        return f"{lo:.3g}", f"{hi:.1f} ({hi / omega:.2f} Omega)"

    lines = {
        "samples (valid)": [f"{r.config.n_samples} ({r.analysis.n_valid})" for r in rows],
        "stick-slip before t1 (95 % CI)": [fraction(r, 0) for r in rows],
        "stick-slip after t2 (95 % CI)": [fraction(r, 1) for r in rows],
        "speed envelope min, t > 5 s [rad/s]": [envelope(r)[0] for r in rows],
        "speed envelope max [rad/s]": [envelope(r)[1] for r in rows],
        "conv(N), bit speed [rad s^-1/2]": [
            f"{r.analysis.convergence_bit_speed[-1]:.4g}" for r in rows
        ],
        "change over last 10 % of samples": [
            f"{100 * r.analysis.convergence_change('bit_speed'):.3f} %" for r in rows
        ],
        "conv(N), torque on bit [N m s^1/2]": [
            f"{r.analysis.convergence_torque_on_bit[-1]:.4g}" for r in rows
        ],
        "change over last 10 % of samples ": [
            f"{100 * r.analysis.convergence_change('torque_on_bit'):.3f} %" for r in rows
        ],
        "run time [s]": [f"{r.seconds:.1f}" for r in rows],
        "samples/s": [f"{r.samples_per_second:.0f}" for r in rows],
    }
    header = "| | " + " | ".join(r.shape for r in rows) + " |"
    rule = "|---|" + "---|" * len(rows)
    body = [f"| {name.strip()} | " + " | ".join(values) + " |" for name, values in lines.items()]
    return "\n".join([header, rule, *body])


def markdown(rows: list[ShapeReport], figures: list[str]) -> str:
    """The whole report: the table and every figure."""
    levels = rows[0].analysis.levels
    parts = [
        "# drillmc: reproduction of COBEM-2017-0341",
        "",
        f"{rows[0].config.n_samples} samples per transition shape, dt = {rows[0].config.dt} s, "
        f"t_end = {rows[0].config.t_end} s, seed {rows[0].config.seed}. Envelope levels "
        f"{', '.join(f'{v:g}' for v in levels)} %; intervals are 95 % Wilson score intervals.",
        "",
        table(rows),
        "",
    ]
    for name in figures:
        parts += [f"![{name}]({name})", ""]
    return "\n".join(parts)


def beyond(map_path: Path, sobol_path: Path, figures: list[str]) -> str:
    """The report's section on the stability map and the Sobol indices: what they show, in
    numbers read from their analyses."""
    sidecar, config = sweep.load(map_path)
    data = sidecar.data
    omega, means = data["Omega"], data["T_sb1_mean"]
    centres = sweep.centres(config)
    critical = sweep.critical_speed({**centres, "T_sb1": 6.0}, 1)
    lines = [
        "",
        "## Beyond the paper",
        "",
        f"### Stability map (step transition, {config.samples_per_cell} samples a cell, common "
        "random numbers)",
        "",
        "Where P(stick-slip before t1) falls through 1/2 as the top-drive speed rises, for each "
        "mean static friction of the upper layer (linear interpolation between cells):",
        "",
        "| T_sb1 mean [N m] | Omega at P = 1/2 [rad/s] | linear stability boundary Omega* "
        "[rad/s] |",
        "|---|---|---|",
    ]
    edges = [
        _crossing(omega, data["stick_slip_before_fraction"][:, j], 0.5) for j in range(len(means))
    ]
    for mean, edge in zip(means, edges, strict=True):
        star = sweep.critical_speed({**centres, "T_sb1": float(mean)}, 1)
        lines.append(
            f"| {mean:.2f} | {'not in the map' if edge is None else f'{edge:.1f}'} | {star:.2f} |"
        )
    j = int(np.argmin(abs(means - 6.0)))
    p = data["stick_slip_before_fraction"][:, j]
    sure = omega[(p >= 0.95) & (omega > critical)]
    rising = all(isinstance(e, float) for e in edges) and bool(np.all(np.diff(edges) > 0))
    at_paper = np.flatnonzero(np.isclose(omega, 20.0))
    lines += [
        "",
        f"Steady sliding at the paper's means is linearly unstable only below Omega* = "
        f"{critical:.2f} rad/s (gamma_b (T_sb - T_cb) exp(-gamma_b Omega) > c + c_b)"
        + (
            f", yet stick-slip before t1 is near-certain (P >= 0.95) up to Omega = "
            f"{sure.max():g} rad/s: above Omega* stable sliding and a stick-slip cycle "
            "coexist, and the start-up from rest decides which the bit settles on."
            if sure.size
            else "."
        )
        + (
            " A larger static friction moves the edge of the stick-slip band to higher speeds."
            if rising
            else ""
        )
        + (
            f" At the paper's Omega = 20 rad/s and T_sb1 mean = {means[j]:g} N m, P = "
            f"{p[at_paper[0]]:.2f} [{data['stick_slip_before_fraction_low'][at_paper[0], j]:.2f}"
            f", {data['stick_slip_before_fraction_high'][at_paper[0], j]:.2f}]."
            if at_paper.size
            else ""
        ),
        "",
    ]
    indices = sensitivity.load(sobol_path)
    d = indices.data
    summaries = [str(x) for x in d["summary"]]
    names = [str(x) for x in d["parameter"]]
    lines += [
        f"### Sobol indices (step transition, n = {indices.attrs['base_samples']}, "
        f"{indices.attrs['base_samples'] * (len(names) + 2)} runs)",
        "",
        "| summary | largest total index ST [95 % interval] | negligible (ST interval < 0.05) |",
        "|---|---|---|",
    ]
    for name in RANKED:
        i = summaries.index(name)
        st = d["ST"][i]
        if not np.isfinite(st).any():
            continue
        k = int(np.nanargmax(st))
        small = [names[j] for j in range(len(names)) if d["ST_high"][i, j] < 0.05]
        lines.append(
            f"| {name} | {names[k]}: {st[k]:.2f} [{d['ST_low'][i, k]:.2f}, "
            f"{d['ST_high'][i, k]:.2f}] | {', '.join(small) or 'none'} |"
        )
    ranked = [summaries.index(n) for n in RANKED]
    never = [names[j] for j in range(len(names)) if np.all(d["ST_high"][ranked, j] < 0.05)]
    lines += [
        "",
        (
            f"{', '.join(never)} matter to none of these summaries (every ST interval below "
            "0.05). "
            if never
            else ""
        )
        + "ST above 1 is the estimator's sampling error at this n; --samples in "
        "`drillmc sensitivity` narrows the intervals as 1/sqrt(n).",
        "",
    ]
    for name in figures:
        lines += [f"![{name}]({name})", ""]
    return "\n".join(lines)


def controllers(path: Path, figures: list[str]) -> str:
    """The report's section on the paper's question with a driven top: each kind's
    P(stick-slip after t2) against the prescribed speed's on the same rock samples
    (:func:`drillmc.sweep.kinds_report`), and each controller's least damped mode with the top
    in the loop (:func:`drillmc.models.damping.damped_modes` at the parameters' means, the
    layer after the transition)."""
    from .models.damping import damped_modes  # noqa: PLC0415

    sidecar, config = sweep.load(path)
    lines = [
        "### The paper's question with a driven top",
        "",
        "The step study's string and rock, the top driven instead of held at the paper's "
        "constant speed: a top drive of 10 J_b = 0.318 kg m2 under each controller at the "
        "paper's Omega (`drillmc.report.CONTROLLER_TOPS`). " + sweep.kinds_report(sidecar, config),
        "",
        "Each kind's least damped mode, linearised about steady rotation at Omega in the lower "
        "layer (`drillmc modes`):",
        "",
        "| kind | f [Hz] | damping ratio | linearly |",
        "|---|---|---|---|",
    ]
    unstable = []
    for cell in config.cells:
        values = {name: float(p.centre()) for name, p in cell.parameters.items()}
        modes = damped_modes(cell.model, values, layer=2)
        k = int(np.argmin(modes.damping))
        lines.append(
            f"| {cell.model.top.kind} | {modes.frequencies[k]:.4g} | {modes.damping[k]:+.3g} | "
            f"{'stable' if modes.stable else 'unstable'} |"
        )
        unstable += [] if modes.stable else [cell.model.top.kind]
    lines.append("")
    if unstable:
        lines += [
            f"Linearly unstable here: {', '.join(unstable)}. Such a top's oscillation grows "
            "instead of sticking (its median severity says how far): a low P(stick-slip) is "
            "then no success.",
            "",
        ]
    for name in figures:
        lines += [f"![{name}]({name})", ""]
    return "\n".join(lines)


def _crossing(x: np.ndarray, p: np.ndarray, level: float) -> float | None:
    """The first ``x`` where ``p`` falls through ``level`` (linear between points)."""
    for k in range(len(x) - 1):
        if p[k] >= level > p[k + 1]:
            return float(x[k] + (x[k + 1] - x[k]) * (p[k] - level) / (p[k] - p[k + 1]))
    return None

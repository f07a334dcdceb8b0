"""Stability maps (``drillmc sweep``): a grid of settings run as one summary-only ensemble, and
its analysis per cell.

Every cell of the grid (:class:`drillmc.design.Grid`) is the plain run of its settings with the
same seed (common random numbers), so neighbouring cells differ by the settings alone and a
map's differences are not sampling noise. The run file ``MAP.h5`` is an ordinary summary-only
result (``drillmc info``, ``verify``, ``--resume``, ``--scheduler`` as for any run); the analysis
``MAP.sweep.h5`` beside it (:mod:`drillmc.sidecar`'s rules) holds, per cell, the variables of
:data:`drillmc.schema.SWEEP`, with one dimension per grid key.

The linear stability of steady sliding explains a map's shape. Linearised about ``w = Omega``,
the slip equation's damping is ``c + c_b - gamma_b (T_sb - T_cb) exp(-gamma_b Omega)``, so
sliding at the top-drive speed is unstable (stick-slip must follow) where
:func:`stability_margin` ``> 0``, i.e. below ``Omega* = ln(gamma_b (T_sb - T_cb) / (c + c_b)) /
gamma_b`` (5.0 rad/s for the paper's means); above it stable sliding and a stick-slip cycle can
coexist, and the start-up decides.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .config import Config, with_study
from .design import CATEGORICAL, ROCK_SCALE, Grid
from .errors import StoreError
from .post import wilson_interval
from .schema import GRID, SWEEP, SWEEP_KINDS
from .sidecar import Sidecar, Variable, check_output, read_analysis, sidecar_path, write_analysis
from .store import Result

KIND = "sweep"
#: Quantile levels of the per-cell distributions.
QUANTILES = (0.05, 0.5, 0.95)
#: The parameters of the linear stability of steady sliding, by layer.
LAYER_PARAMETERS = {1: ("T_sb1", "T_cb1"), 2: ("T_sb2", "T_cb2")}
STABILITY_PARAMETERS = ("gamma_b", "c", "c_b", "Omega", "T_sb1", "T_cb1", "T_sb2", "T_cb2")


def analysis_path(result: str | Path) -> Path:
    """``MAP.h5`` -> ``MAP.sweep.h5``."""
    return sidecar_path(result, KIND)


def run(config: Config, grid: Grid, path: str | Path, **options: object) -> Path:
    """Run the grid ``grid`` over ``config`` (``n_samples`` per cell) into ``path`` and write
    its analysis beside it.

    ``options`` are :func:`drillmc.run`'s (``force``, ``resume``, ``progress``, ``threads``,
    ``scheduler``); ``resume`` on a complete map writes its analysis again.

    Returns
    -------
    Path
        The analysis file, ``MAP.sweep.h5``.
    """
    from . import ensemble  # noqa: PLC0415  (the kernel only when a study is run)

    check_output(analysis_path(path), KIND, path)  # every name it writes, before any work
    return ensemble.run_and_analyse(with_study(config, grid), path, write, **options)


def analyse(result: Result) -> dict[str, Variable]:
    """The per-cell statistics of a complete sweep (:data:`drillmc.schema.SWEEP`).

    Raises
    ------
    StoreError
        ``result`` is not a sweep.
    """
    grid = result.config.study
    if not isinstance(grid, Grid):
        raise StoreError(f"{str(result.path)!r} is not a sweep (drillmc sweep)")
    shape, per_cell = grid.shape, result.config.samples_per_cell

    def cells(name: str) -> np.ndarray:
        return np.asarray(result.summary[name]).reshape(*shape, per_cell)

    valid = cells("nonfinite") == 0
    n_valid = valid.sum(axis=-1)
    data: dict[str, np.ndarray] = {"quantile": np.array(QUANTILES), "n_valid": n_valid}
    for window in ("before", "after"):
        count = (cells(f"stick_slip_{window}") * valid).sum(axis=-1)
        name = f"stick_slip_{window}_fraction"
        data[name] = np.where(n_valid > 0, count / np.maximum(n_valid, 1), np.nan)
        data[f"{name}_low"], data[f"{name}_high"] = wilson_interval(count, n_valid)
    with warnings.catch_warnings():  # a cell with no valid sample gets NaN, said in n_valid
        warnings.simplefilter("ignore", RuntimeWarning)
        for name in ("stuck_fraction", "stuck_fraction_after"):
            data[f"{name}_mean"] = np.nanmean(np.where(valid, cells(name), np.nan), axis=-1)
        for name in ("severity_before", "severity_after", "peak_speed"):
            q = np.nanquantile(np.where(valid, cells(name), np.nan), QUANTILES, axis=-1)
            data[f"{name}_quantiles"] = np.moveaxis(q, 0, -1)
    schema = SWEEP
    if "top.kind" in grid.keys:
        axis = grid.keys.index("top.kind")
        after, severity = cells("stick_slip_after"), cells("severity_after")
        data |= kind_differences(after, severity, valid, axis)
        schema = SWEEP + SWEEP_KINDS
    variables = {
        dim: Variable(
            (dim,),
            np.asarray(values),
            axis_label(key, result.config.model)[1],
            f"grid axis {key}: {axis_label(key, result.config.model)[0]}",
        )
        for dim, key, values in zip(grid.dims, grid.keys, grid.values, strict=True)
    }
    for var in schema:
        dims = tuple(d for axis in var.dims for d in (grid.dims if axis == GRID else (axis,)))
        variables[var.name] = Variable(dims, data[var.name], var.units, var.long_name)
    return variables


def kind_differences(
    after: np.ndarray, severity: np.ndarray, valid: np.ndarray, axis: int
) -> dict[str, np.ndarray]:
    """Each cell of a sweep over kinds of top against the cell of the first kind at the same
    other settings, over the samples valid in both (:data:`drillmc.schema.SWEEP_KINDS`).

    ``after`` (stick-slip after the transition, 0 or 1), ``severity`` and ``valid`` are per
    cell and sample, ``(*grid, samples)``, the kinds on axis ``axis``. The samples of two
    cells are the same rock, so the fractions are paired: their difference is the discordant
    pairs' (``b`` samples stick under the kind and not under the first, ``c`` the reverse),
    ``(b - c) / n``, and its significance McNemar's exact test, ``P = min(1, 2 F(min(b, c); b +
    c, 1/2))`` with ``F`` the binomial CDF (``1`` where no pair is discordant)."""
    from scipy.stats import binom  # noqa: PLC0415

    def first(a: np.ndarray) -> np.ndarray:
        return np.take(a, [0], axis=axis)

    both = valid & first(valid)
    n = both.sum(axis=-1)
    mine, theirs = after.astype(bool) & both, first(after).astype(bool) & both
    b, c = (mine & ~theirs).sum(axis=-1), (~mine & theirs).sum(axis=-1)
    p = np.minimum(1.0, 2.0 * binom.cdf(np.minimum(b, c), b + c, 0.5))
    with warnings.catch_warnings():  # a cell with no valid pair gets NaN, said in n_valid
        warnings.simplefilter("ignore", RuntimeWarning)
        mine_s = np.nanmedian(np.where(both, severity, np.nan), axis=-1)
        theirs_s = np.nanmedian(np.where(both, first(severity), np.nan), axis=-1)
    return {
        "stick_slip_after_difference": np.where(n > 0, (b - c) / np.maximum(n, 1), np.nan),
        "stick_slip_after_difference_p": np.where(b + c > 0, p, 1.0),
        "severity_after_median_difference": mine_s - theirs_s,
    }


def kinds_report(sidecar: Sidecar, config: Config, level: float = 0.05) -> str:
    """The report section of a sweep over kinds of top (``--grid top.kind=...``), as Markdown:
    per kind, over the grid's other cells, the mean P(stick-slip after t2), the cells where it
    is at least 1/2, the median of the cells' median severity after t2, and against the first
    kind the cells where it sticks less or more often, significant at ``level`` (McNemar's
    exact test on the paired samples, :func:`kind_differences`)."""
    grid, data = config.study, sidecar.data
    axis = grid.keys.index("top.kind")
    kinds = [str(k) for k in grid.values[axis]]
    median = data["severity_after_quantiles"][..., QUANTILES.index(0.5)]
    others = [k for k in grid.keys if k != "top.kind"]
    cells = grid.n_cells // len(kinds)
    lines = [
        f"Kinds of top compared on the same rock samples: {', '.join(kinds)}, over "
        + (f"{' x '.join(others)} ({cells} cells" if others else "(1 cell")
        + f", {config.samples_per_cell} samples each). Against {kinds[0]}: the cells where "
        f"the kind sticks after t2 less or more often, significant at {level:.0%} (McNemar's "
        "exact test on the paired samples).",
        "",
        "| kind | mean P(stick-slip after t2) | cells with P >= 0.5 | median severity after t2 "
        f"| less often than {kinds[0]} | more often |",
        "|---|---|---|---|---|---|",
    ]
    for k, kind in enumerate(kinds):
        p = np.take(data["stick_slip_after_fraction"], k, axis=axis)
        d = np.take(data["stick_slip_after_difference"], k, axis=axis)
        sig = np.take(data["stick_slip_after_difference_p"], k, axis=axis) < level
        sev = np.take(median, k, axis=axis)
        less, more = (
            ("", "")
            if k == 0
            else (str(int((sig & (d < 0)).sum())), str(int((sig & (d > 0)).sum())))
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            lines.append(
                f"| {kind} | {np.nanmean(p):.3f} | {int((p >= 0.5).sum())} of {p.size} | "
                f"{np.nanmedian(sev):.3g} | {less} | {more} |"
            )
    return "\n".join(lines) + "\n"


def axis_label(key: str, model) -> tuple[str, str]:
    """A grid axis's long name and UDUNITS units, from the declarations: a parameter's
    (``parameters.T_sb1.mean`` -> ``("static torque, layer 1 (mean)", "N m")``, and the model
    sections' settings through the parameter they set: ``top.k_p``, ``string.k[1]``), a
    geometry section's, or a setting's (``simulation.dt``)."""
    from .models.sections import (  # noqa: PLC0415
        SECTION_FIELDS,
        is_geometry_setting,
        setting_parameters,
    )
    from .settings import SECTIONS  # noqa: PLC0415

    if key in CATEGORICAL:
        return ("kind of top" if key == "top.kind" else "tuning of the top's gains"), "1"
    if key == ROCK_SCALE:
        return "scale on the rock's layer torques", "1"
    specs = {spec.name: spec for spec in model.parameters}
    parts = key.split(".")
    names = setting_parameters(key, model)
    if names is not None and is_geometry_setting(key):
        units, long_name = SECTION_FIELDS.get(parts[-1], ("1", key))
        section = key.split("]")[0].split("[")[-1] if "[" in key else ""
        return (f"{long_name} {int(section) + 1}" if section else long_name), units
    if names is not None:  # a model section's setting: the parameter it sets
        spec = specs[names[0]]
        return spec.long_name, spec.units
    if parts[0] == "parameters" and len(parts) > 1 and parts[1] in specs:
        spec, rest = specs[parts[1]], parts[2:]
        if rest and rest[-1] not in ("mean", "std"):  # a distribution's shape: no units
            return f"{spec.long_name} ({'.'.join(rest)})", "1"
        return spec.long_name + (f" ({rest[-1]})" if rest else ""), spec.units
    setting = SECTIONS.get(parts[0], {}).get(parts[-1])
    if setting is not None:
        return setting.meaning.split(",")[0], setting.units or "1"
    return key, "1"


def write(result: Result) -> Path:
    """Write the analysis of the complete sweep ``result`` into ``MAP.sweep.h5`` beside it."""
    grid = result.config.study
    variables = analyse(result)
    attrs = {
        "title": "drillmc sweep: stick-slip statistics per cell of a grid of settings",
        "grid_keys": ", ".join(grid.keys) if isinstance(grid, Grid) else "",
        "samples_per_cell": result.config.samples_per_cell,
        "interval": "95 % Wilson score",
        "common_random_numbers": "every cell drawn from the same seed",
    }
    return write_analysis(result, KIND, variables, attrs)


def load(path: str | Path) -> tuple[Sidecar, Config]:
    """The analysis of the sweep ``MAP.h5`` and the sweep's configuration, the analysis refused
    if its source changed since (:func:`drillmc.sidecar.read_analysis`)."""
    return read_analysis(path, KIND, "sweep")


def stability_margin(p: Mapping[str, np.ndarray | float], layer: int) -> np.ndarray:
    """``gamma_b (T_sb - T_cb) exp(-gamma_b Omega) - (c + c_b)`` [N m s/rad] of rock layer
    ``layer`` (1 or 2): steady sliding at ``Omega`` is linearly unstable where it is ``> 0``."""
    T_sb, T_cb = (np.asarray(p[n], float) for n in LAYER_PARAMETERS[layer])
    gamma_b, Omega = np.asarray(p["gamma_b"], float), np.asarray(p["Omega"], float)
    return gamma_b * (T_sb - T_cb) * np.exp(-gamma_b * Omega) - (p["c"] + p["c_b"])


def critical_speed(p: Mapping[str, float], layer: int) -> float:
    """``Omega*`` [rad/s]: below it steady sliding in ``layer`` is unstable (NaN: never)."""
    T_sb, T_cb = (p[n] for n in LAYER_PARAMETERS[layer])
    ratio = p["gamma_b"] * (T_sb - T_cb) / (p["c"] + p["c_b"])
    return float(np.log(ratio) / p["gamma_b"]) if ratio > 0 and p["gamma_b"] > 0 else np.nan


def stability_parameter(key: str) -> str | None:
    """The stability parameter a grid key of the paper's model sets (``parameters.T_sb1.mean``
    -> ``T_sb1``, ``top.speed`` -> ``Omega``, ``bit.gamma_b`` -> ``gamma_b``)."""
    parts = key.split(".")
    if key == "top.speed":
        return "Omega"
    if parts[0] == "bit" and parts[1:] == ["gamma_b"]:
        return "gamma_b"
    if parts[0] != "parameters" or parts[1] not in STABILITY_PARAMETERS:
        return None
    return parts[1] if len(parts) == 2 or parts[2:] == ["mean"] else None


def centres(config: Config) -> dict[str, float] | None:
    """Each stability parameter's centre (a random one's mean) in the first cell of a sweep;
    ``None`` for a model other than the paper's, which :func:`stability_margin` is not."""
    if not config.model.paper:
        return None
    cell = config.cells[0]
    return {name: float(cell.parameters[name].centre()) for name in STABILITY_PARAMETERS}

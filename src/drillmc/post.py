"""Post-processing: what an analysis reports (docs/spec.md section 6), from a complete result.

- Percentile envelopes of bit speed and torque on bit at every output time (exact quantiles,
  numpy's ``linear`` method), with mean and standard deviation, computed by blocks of time so
  memory stays bounded however many samples there are.
- Mean-square convergence ``conv(n) = sqrt((1/n) sum_{j<=n} int_0^T x_j^2 dt)``, n = 1..N.
- Stick-slip statistics: fractions of samples in stick-slip before t1 and after t2 with 95 %
  Wilson score intervals, the probability of being stuck against time, and the distributions of
  peak speed and severity per window.

Samples flagged ``nonfinite`` are excluded everywhere and counted.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .errors import ConfigError, StoreError
from .schema import POST, TRAJECTORY_NAMES
from .sidecar import (
    Variable,
    check_output,
    check_source,
    read_sidecar,
    sidecar_path,
    write_sidecar,
)
from .store import Result, open_result

#: Envelope levels [%]: the paper's 99 % envelope and the median.
DEFAULT_LEVELS: tuple[float, ...] = (0.5, 50.0, 99.5)
#: Levels [%] at which the per-sample distributions are summarised.
DISTRIBUTION_LEVELS: tuple[float, ...] = (0.0, 1.0, 5.0, 25.0, 50.0, 75.0, 95.0, 99.0, 100.0)
#: Memory for one block of times of every sample [bytes].
BLOCK_BYTES = 256 * 2**20
QUANTILE_METHOD = "linear"
Z_95 = 1.959963984540054
WINDOWS = ("before", "after")
TRAJECTORIES = TRAJECTORY_NAMES
DISTRIBUTIONS = ("peak_speed", "severity_before", "severity_after")
#: What a summary-only run (``output.trajectories = false``) cannot give: ``None`` in its
#: :class:`Analysis`, absent from its analysis file (whose ``needs_trajectories`` lists them).
NEEDS_TRAJECTORIES = (
    "bit_speed_quantiles",
    "bit_speed_mean",
    "bit_speed_std",
    "torque_on_bit_quantiles",
    "torque_on_bit_mean",
    "torque_on_bit_std",
    "stuck_probability",
)


@dataclass
class Analysis:
    """Everything ``drillmc post`` computes; arrays over time have time as the last axis.

    Attributes
    ----------
    time : (time,) s
    levels : (level,) %
    bit_speed_quantiles : (level, time) rad/s
    bit_speed_mean, bit_speed_std : (time,) rad/s
    torque_on_bit_quantiles : (level, time) N m
    torque_on_bit_mean, torque_on_bit_std : (time,) N m
    stuck_probability : (time,) fraction of samples stuck (bit speed exactly 0)
    convergence_bit_speed : (n,) rad s^-1/2, ``conv(n)`` over the first n valid samples
    convergence_torque_on_bit : (n,) N m s^1/2
    stick_slip_count, stick_slip_fraction, stick_slip_low, stick_slip_high : (window,)
        Samples in stick-slip before t1 and after t2, their fraction and 95 % Wilson interval.
    distribution_levels : (dist_level,) %
    peak_speed, severity_before, severity_after : (dist_level,) quantiles over samples
    n_samples, n_valid : all samples, and those not flagged non-finite

    The arrays over time (:data:`NEEDS_TRAJECTORIES`) are ``None`` for a summary-only run; the
    convergence needs only the per-sample integrals, so every run has it.
    """

    time: np.ndarray
    levels: np.ndarray
    bit_speed_quantiles: np.ndarray | None
    bit_speed_mean: np.ndarray | None
    bit_speed_std: np.ndarray | None
    torque_on_bit_quantiles: np.ndarray | None
    torque_on_bit_mean: np.ndarray | None
    torque_on_bit_std: np.ndarray | None
    stuck_probability: np.ndarray | None
    convergence_bit_speed: np.ndarray
    convergence_torque_on_bit: np.ndarray
    stick_slip_count: np.ndarray
    stick_slip_fraction: np.ndarray
    stick_slip_low: np.ndarray
    stick_slip_high: np.ndarray
    distribution_levels: np.ndarray
    peak_speed: np.ndarray
    severity_before: np.ndarray
    severity_after: np.ndarray
    n_samples: int
    n_valid: int

    @property
    def n_nonfinite(self) -> int:
        return self.n_samples - self.n_valid

    def convergence_change(self, name: str = "bit_speed", tail: float = 0.1) -> float:
        """Relative change of ``conv(n)`` over the last ``tail`` fraction of the samples."""
        conv = getattr(self, f"convergence_{name}")
        start = max(int(math.floor((1.0 - tail) * len(conv))) - 1, 0)
        return float(abs(conv[-1] - conv[start]) / conv[-1])


def wilson_interval(
    k: int | np.ndarray, n: int | np.ndarray, z: float = Z_95
) -> tuple[np.ndarray, np.ndarray]:
    """The Wilson score interval of binomial proportions ``k/n`` (elementwise; NaN where
    ``n == 0``)."""
    k = np.asarray(k, dtype=float)
    n = np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        denom = 1.0 + z * z / n
        centre = (p + z * z / (2 * n)) / denom
        half = z / denom * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # exact at the ends (rounding leaves centre - half ~1e-17 at k = 0)
    low = np.where(k == 0, 0.0, np.clip(centre - half, 0.0, 1.0))
    high = np.where(k == n, 1.0, np.clip(centre + half, 0.0, 1.0))
    empty = n == 0
    return np.where(empty, np.nan, low), np.where(empty, np.nan, high)


def convergence(integrals: np.ndarray) -> np.ndarray:
    """``conv(n) = sqrt(cumsum(integrals)[n-1] / n)`` for n = 1..N."""
    return np.sqrt(np.cumsum(integrals) / np.arange(1, len(integrals) + 1))


def time_block_size(n_samples: int, n_times: int, itemsize: int, chunk_times: int) -> int:
    """Times per block: a whole chunk width if it fits :data:`BLOCK_BYTES`, else less."""
    fits = max(1, BLOCK_BYTES // max(1, n_samples * itemsize))
    return int(min(n_times, chunk_times, fits))


def analyse(
    result: Result,
    levels: tuple[float, ...] = DEFAULT_LEVELS,
    time_block: int | None = None,
) -> Analysis:
    """Post-process a complete result.

    Parameters
    ----------
    result
        From :func:`drillmc.run` or :func:`drillmc.open_result`.
    levels
        Envelope levels in percent, each in [0, 100].
    time_block
        Output times processed at once; by default a chunk width that fits in memory.

    Raises
    ------
    StoreError
        The result is incomplete.
    ConfigError
        A level outside [0, 100].
    """
    levels_arr = np.asarray(levels, dtype=float)
    if (
        levels_arr.ndim != 1
        or levels_arr.size == 0
        or not np.all((levels_arr >= 0) & (levels_arr <= 100))
    ):
        raise ConfigError(
            "levels", f"envelope levels must be percentages in [0, 100], got {list(levels)}"
        )
    if not result.complete:
        where = f" {str(result.path)!r}" if result.path else ""
        raise StoreError(
            f"the run{where} is incomplete (not every sample is written); finish it before "
            "post-processing"
        )
    valid = result.summary["nonfinite"] == 0
    n_valid = int(valid.sum())
    if n_valid == 0:
        raise StoreError("every sample is flagged non-finite; nothing to analyse")
    if result.has_trajectories:
        out = _over_time(result, valid, levels_arr, time_block)
    else:  # a summary-only run: what needs the trajectories is absent, and says so
        out = dict.fromkeys(NEEDS_TRAJECTORIES)
    s = result.summary
    counts = np.array(
        [int(s["stick_slip_before"][valid].sum()), int(s["stick_slip_after"][valid].sum())]
    )
    low, high = wilson_interval(counts, n_valid)
    dist_levels = np.asarray(DISTRIBUTION_LEVELS)
    distributions = {
        name: _nan_quantiles(s[name][valid].astype(float), dist_levels) for name in DISTRIBUTIONS
    }
    return Analysis(
        time=np.asarray(result.time),
        levels=levels_arr,
        convergence_bit_speed=convergence(s["int_w2"][valid]),
        convergence_torque_on_bit=convergence(s["int_T2"][valid]),
        stick_slip_count=counts,
        stick_slip_fraction=counts / n_valid,
        stick_slip_low=low,
        stick_slip_high=high,
        distribution_levels=dist_levels,
        n_samples=result.n_samples,
        n_valid=n_valid,
        **distributions,
        **out,
    )


def _over_time(
    result: Result, valid: np.ndarray, levels: np.ndarray, time_block: int | None
) -> dict[str, np.ndarray]:
    """The envelopes, means, standard deviations and P(stuck) at every output time, computed by
    blocks of whole chunk columns of time, so memory stays bounded."""
    n_times = len(result.time)
    chunk_times = _chunk_times(result)
    if time_block is None:
        itemsize = np.dtype(result.bit_speed.dtype).itemsize
        time_block = time_block_size(result.n_samples, n_times, itemsize, chunk_times)
    out: dict[str, np.ndarray] = {}
    for name in TRAJECTORIES:
        out[f"{name}_quantiles"] = np.empty((len(levels), n_times))
        out[f"{name}_mean"] = np.empty(n_times)
        out[f"{name}_std"] = np.empty(n_times)
    out["stuck_probability"] = stuck = np.empty(n_times)
    all_valid = bool(valid.all())
    for start in range(0, n_times, time_block):
        cols = slice(start, min(start + time_block, n_times))
        for name in TRAJECTORIES:
            block = np.asarray(getattr(result, name)[:, cols])
            if not all_valid:
                block = block[valid]
            out[f"{name}_quantiles"][:, cols] = np.quantile(
                block, levels / 100.0, axis=0, method=QUANTILE_METHOD
            )
            out[f"{name}_mean"][cols] = block.mean(axis=0, dtype=np.float64)
            out[f"{name}_std"][cols] = block.std(axis=0, dtype=np.float64)
            if name == "bit_speed":
                stuck[cols] = (block == 0).mean(axis=0)
            del block
    return out


def _nan_quantiles(values: np.ndarray, levels: np.ndarray) -> np.ndarray:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return np.full(levels.shape, np.nan)
    return np.quantile(values, levels / 100.0, method=QUANTILE_METHOD)


def _chunk_times(result: Result) -> int:
    chunks = getattr(result.bit_speed, "chunks", None)
    return int(chunks[1]) if chunks else len(result.time)


# --------------------------------------------------------------------------------------------
# In an analysis file of its own beside the result: OUT.post.h5 (drillmc.sidecar)

KIND = "post"

_SCALES = {"level": "levels", "dist_level": "distribution_levels"}


def analysis_path(result: str | Path) -> Path:
    """Where the post-processing of result ``OUT.h5`` lives: ``OUT.post.h5`` beside it."""
    return sidecar_path(result, KIND)


def write(path: str | Path, analysis: Analysis, source: Result) -> Path:
    """Write ``analysis`` of ``source`` into its own file ``path`` (crash-safely, whole).

    Returns
    -------
    Path
        ``path``.
    """
    variables = {}
    for var in POST:
        name = var.name
        if name == "window":
            data = np.array(WINDOWS)
        elif name == "n":
            data = np.arange(1, analysis.n_valid + 1)
        else:
            data = getattr(analysis, _SCALES.get(name, name))
        if data is not None:
            variables[name] = Variable(var.dims, data, var.units, var.long_name)
    attrs = {
        "title": "drillmc post-processing: envelopes, convergence, stick-slip statistics",
        "quantile_method": QUANTILE_METHOD,
        "n_samples": analysis.n_samples,
        "n_valid": analysis.n_valid,
        "n_nonfinite": analysis.n_nonfinite,
        "interval": "95 % Wilson score",
        "needs_trajectories": ", ".join(n for n in NEEDS_TRAJECTORIES if n not in variables),
    }
    if source.path is None:
        raise StoreError("only a result file can have an analysis file")
    return write_sidecar(path, KIND, source.path, source.identity, variables, attrs)


def load(result: Result) -> Analysis:
    """The analysis of ``result`` from ``OUT.post.h5``, refused if it is not of this result.

    Raises
    ------
    StoreError
        There is no analysis file, or it is damaged, or its source changed since.
    """
    if result.path is None:
        raise StoreError("an in-memory result has no analysis file")
    path = analysis_path(result.path)
    if not path.exists():
        raise StoreError(f"{str(path)!r} does not exist; run `drillmc post {result.path}` first")
    sidecar = read_sidecar(path, KIND)
    check_source(sidecar, result.identity)
    data, attrs = sidecar.data, sidecar.attrs
    values: dict[str, object] = {}
    try:
        for f in fields(Analysis):
            if f.name in ("n_samples", "n_valid"):
                values[f.name] = int(attrs[f.name])
            elif f.name in NEEDS_TRAJECTORIES and f.name not in data:
                values[f.name] = None  # a summary-only run's
            else:
                key = {v: k for k, v in _SCALES.items()}.get(f.name, f.name)
                values[f.name] = data[key]
    except KeyError as exc:
        raise StoreError(f"{str(path)!r} is damaged: {exc.args[0]!r} is missing") from None
    return Analysis(**values)


def post_file(path: str | Path, levels: tuple[float, ...] = DEFAULT_LEVELS) -> Analysis:
    """Post-process a complete result file into ``OUT.post.h5`` beside it (``drillmc post``).

    The result is only read; an earlier analysis file of it is replaced whole once the new one
    is complete, and anything else at its name is refused before any work
    (:func:`drillmc.sidecar.check_output`).
    """
    with open_result(path) as result:
        check_output(analysis_path(path), KIND, path)
        analysis = analyse(result, levels)
        write(analysis_path(path), analysis, result)
    return analysis


def status(result: Result) -> str:
    """One line on the analysis file of ``result``: absent, up to date, or why it is refused."""
    path = analysis_path(result.path) if result.path is not None else None
    if path is None or not os.path.lexists(path):
        return "none"
    try:
        load(result)
    except StoreError as exc:
        return f"{path.name}, refused: {exc}"
    return f"{path.name} (up to date)"

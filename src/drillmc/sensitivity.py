"""Global sensitivity (``drillmc sensitivity``): first-order and total Sobol indices of every
scalar summary with respect to every random parameter, with bootstrap 95 % intervals.

The estimator is :func:`scipy.stats.sobol_indices` (Saltelli et al. 2010, the estimator SALib's
``sobol.analyze`` also uses): scipy is a dependency already, is well kept, and its
bootstrap (:func:`scipy.stats.bootstrap`, percentile intervals, resampled from the seed)
gives intervals of both indices where SALib gives a normal half-width. The ``n (d + 2)``
rows it asks for (:class:`drillmc.design.Saltelli`: ``A``, ``B``, ``AB_1 .. AB_d``, the
parameters through their inverse CDFs) are one ensemble through the
kernel, store, ``--resume`` and ``--scheduler``; :func:`indices` reduces any such rows'
outputs, so a function with known indices (Ishigami) checks the same path.

A summary that is not finite in every row (a sample flagged non-finite) gets NaN indices; a
summary that does not vary (variance 0) gets indices 0 and NaN intervals.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import Config, with_study
from .design import Saltelli
from .errors import StoreError
from .schema import SENSITIVITY, SUMMARY_NAMES
from .sidecar import Sidecar, Variable, check_output, read_analysis, sidecar_path, write_analysis
from .store import Result

KIND = "sensitivity"
#: The summaries indices are computed of: every per-sample summary but the non-finite flag.
SUMMARIES = tuple(name for name in SUMMARY_NAMES if name != "nonfinite")
#: ``n`` when none is given: 256 (d + 2) runs, 2048 for the paper's six random parameters.
DEFAULT_SAMPLES = 256
#: The least ``n``: the bootstrap resamples each matrix's ``n`` rows, and one row has no
#: spread to resample (``study.base_samples`` is held to it too).
MIN_SAMPLES = 2
#: The summaries :func:`table` shows.
TABLE_SUMMARIES = (
    "stick_slip_after",
    "severity_after",
    "peak_speed",
    "int_w2",
    "stick_slip_period",
)
#: Bootstrap resamples of the intervals.
N_RESAMPLES = 999
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Indices:
    """Sobol indices, ``(s, d)`` each: ``s`` outputs, ``d`` parameters."""

    S1: np.ndarray
    S1_low: np.ndarray
    S1_high: np.ndarray
    ST: np.ndarray
    ST_low: np.ndarray
    ST_high: np.ndarray


def indices(values: np.ndarray, n: int, d: int, *, seed: int = 0) -> Indices:
    """Sobol indices from the outputs of the ``n (d + 2)`` Saltelli rows.

    Parameters
    ----------
    values
        ``(n (d + 2), s)``: the ``s`` outputs of rows ``A``, ``B``, ``AB_1 .. AB_d``, in the
        order of :func:`drillmc.sampling.saltelli_stack`.
    n, d
        Rows per matrix (a power of 2) and parameters.
    seed
        Of the bootstrap's resampling.
    """
    from scipy.stats import bootstrap  # noqa: PLC0415

    values = np.asarray(values, float)
    if values.ndim == 1:
        values = values[:, None]
    if values.shape[0] != n * (d + 2):
        raise ValueError(f"{values.shape[0]} rows are not n (d + 2) = {n * (d + 2)}")
    s = values.shape[1]
    out = {name: np.full((s, d), np.nan) for name in Indices.__dataclass_fields__}
    finite = np.isfinite(values).all(axis=0)
    if finite.any():
        v = values[:, finite].T  # (s', rows)
        f = {
            "f_A": v[:, :n],
            "f_B": v[:, n : 2 * n],
            "f_AB": np.stack([v[:, (2 + i) * n : (3 + i) * n] for i in range(d)]),
        }
        found = _first_total(f, n)
        # SobolResult.bootstrap draws from fresh entropy; a bootstrap over the rows' index from
        # the seed keeps an analysis reproducible bit for bit (percentile intervals: BCa's
        # jackknife would ask the estimator for n - 1 rows, which it refuses)
        boot = bootstrap(
            [np.arange(n)],
            lambda idx: _first_total({k: a[..., idx] for k, a in f.items()}, n),
            method="percentile",
            n_resamples=N_RESAMPLES,
            confidence_level=CONFIDENCE,
            vectorized=False,
            rng=np.random.default_rng(seed),
        )
        low, high = boot.confidence_interval
        for key, array in (
            ("S1", found[0]),
            ("ST", found[1]),
            ("S1_low", low[0]),
            ("S1_high", high[0]),
            ("ST_low", low[1]),
            ("ST_high", high[1]),
        ):
            out[key][finite] = np.asarray(array, float).reshape(-1, d)
    return Indices(**out)


def _first_total(f: dict[str, np.ndarray], n: int) -> np.ndarray:
    """``(2, s, d)``: the first-order and total indices of the evaluations ``f``."""
    from scipy.stats import sobol_indices  # noqa: PLC0415

    with np.errstate(invalid="ignore", divide="ignore"):
        found = sobol_indices(func=f, n=n)
    return np.stack(
        [
            np.reshape(found.first_order, (len(f["f_A"]), -1)),
            np.reshape(found.total_order, (len(f["f_A"]), -1)),
        ]
    )


def analysis_path(result: str | Path) -> Path:
    """``S.h5`` -> ``S.sensitivity.h5``."""
    return sidecar_path(result, KIND)


def run(config: Config, path: str | Path, **options: object) -> Path:
    """The Sobol indices of ``config``'s random parameters: ``config.n_samples`` is ``n`` (a
    power of 2), the ``n (d + 2)`` rows run into ``path``, the indices written beside it.

    Returns
    -------
    Path
        The analysis file, ``S.sensitivity.h5``.
    """
    from . import ensemble  # noqa: PLC0415  (the kernel only when a study is run)

    check_output(analysis_path(path), KIND, path)  # every name it writes, before any work
    return ensemble.run_and_analyse(with_study(config, design(config)), path, write, **options)


def design(config: Config) -> Saltelli:
    """The Saltelli design of ``config``: ``n = config.n_samples``, its random parameters.

    Raises
    ------
    ConfigError
        ``n`` is below :data:`MIN_SAMPLES` (2) or not a power of 2, or no parameter is
        random.
    """
    from .errors import ConfigError  # noqa: PLC0415

    n = config.n_samples
    if n < MIN_SAMPLES:
        raise ConfigError(
            "samples",
            f"{n} is too few: n is at least {MIN_SAMPLES} (the "
            "bootstrap intervals resample the rows of each matrix), a power of 2 "
            f"(2, 4, 8, ...; default {DEFAULT_SAMPLES})",
        )
    if n & (n - 1):
        below = 1 << (n.bit_length() - 1)
        raise ConfigError(
            "samples",
            f"{n} is not a power of 2 (Sobol points balance only "
            f"then), e.g. {below} or {2 * below}",
        )
    names = config.random_names
    if not names:
        raise ConfigError("parameters", "no parameter is random: there is nothing to rank")
    return Saltelli(n, names)


def analyse(result: Result) -> dict[str, Variable]:
    """The indices of a complete sensitivity study (:data:`drillmc.schema.SENSITIVITY`)."""
    study = result.config.study
    if not isinstance(study, Saltelli):
        raise StoreError(f"{str(result.path)!r} is not a sensitivity study")
    names = tuple(f.name for f in result.config.summaries if f.name != "nonfinite")
    values = np.column_stack([np.asarray(result.summary[name], float) for name in names])
    values[np.asarray(result.summary["nonfinite"]) != 0] = np.nan
    found = indices(values, study.base_samples, study.d, seed=result.config.seed)
    data = {
        "summary": np.array(names),
        "parameter": np.array(study.names),
        **{k: getattr(found, k) for k in Indices.__dataclass_fields__},
    }
    return {v.name: Variable(v.dims, data[v.name], v.units, v.long_name) for v in SENSITIVITY}


def write(result: Result) -> Path:
    """Write the indices of the complete study ``result`` into ``S.sensitivity.h5``."""
    study = result.config.study
    attrs = {
        "title": "drillmc sensitivity: Sobol indices of the summaries",
        "estimator": "Saltelli et al. 2010, scipy.stats.sobol_indices",
        "base_samples": study.base_samples if isinstance(study, Saltelli) else 0,
        "interval": f"{100 * CONFIDENCE:g} % bootstrap percentile ({N_RESAMPLES} resamples)",
    }
    return write_analysis(result, KIND, analyse(result), attrs)


def load(path: str | Path) -> Sidecar:
    """The indices of the study ``S.h5``, refused if its source changed since
    (:func:`drillmc.sidecar.read_analysis`)."""
    return read_analysis(path, KIND, "sensitivity")[0]


def table(sidecar: Sidecar, summaries: tuple[str, ...] = TABLE_SUMMARIES) -> str:
    """Total indices ``ST`` (and their intervals) of a few summaries, as a plain-text table,
    with a note naming any index outside [0, 1] as sampling error (a variance share is not)."""
    names = [str(x) for x in sidecar.data["parameter"]]
    rows = [str(x) for x in sidecar.data["summary"]]
    width = max(len(n) for n in summaries) + 2
    lines = [
        "total Sobol index ST [95 % interval]".ljust(width),
        " " * width + "".join(f"{n:>20}" for n in names),
    ]
    outside = []
    for name in summaries:
        if name not in rows:
            continue
        i = rows.index(name)
        cells = [
            f"{st:6.3f} [{lo:5.2f},{hi:5.2f}]"
            if np.isfinite(st) and np.isfinite(lo)
            else f"{st:6.3f}" + " " * 13
            for st, lo, hi in zip(
                sidecar.data["ST"][i],
                sidecar.data["ST_low"][i],
                sidecar.data["ST_high"][i],
                strict=True,
            )
        ]
        lines.append(name.ljust(width) + "".join(f"{c:>20}" for c in cells))
        st = np.asarray(sidecar.data["ST"][i], float)
        outside += [
            f"{name}/{names[j]} {st[j]:.3f}"
            for j in range(len(names))
            if np.isfinite(st[j]) and not 0.0 <= st[j] <= 1.0
        ]
    n = sidecar.attrs.get("base_samples")
    at = f"n = {int(n)}" if n else "this n"
    if outside:
        lines.append(
            f"note: an index outside [0, 1] is the estimator's sampling error at {at}, "
            f"not a share of the variance (here {', '.join(outside)}); --samples "
            "narrows the intervals as 1/sqrt(n)"
        )
    return "\n".join(lines)

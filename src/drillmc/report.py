"""The paper's study from scratch: both transitions run, post-processed, drawn and reported.

:func:`reproduce` is what ``drillmc reproduce`` (the main job) does: ``DIR/step.h5`` and
``DIR/linear.h5`` with their analyses (``DIR/step.post.h5``, ...), every figure, and
``DIR/report.md`` with the table that :func:`table` prints.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import ensemble, plots, post
from .config import Config, load_config
from .errors import StoreError

SHAPES = ("step", "linear")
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

    Built from :data:`~drillmc.config.DEFAULTS` (MODEL.md section 4), not read from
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
    progress: bool | None = None,
    fmt: str = "png",
) -> list[ShapeReport]:
    """Run, post-process and draw both paper transitions into ``out_dir``; write the report."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    configs = {shape: paper_config(shape, n_samples, seed) for shape in SHAPES}
    for shape, config in configs.items():
        path = out / f"{shape}.h5"
        start = time.perf_counter()
        ensemble.run(config, path, force=force, progress=progress).close()
        seconds = time.perf_counter() - start
        rows.append(ShapeReport(shape, config, post.post_file(path), seconds))
    paths = [out / f"{shape}.h5" for shape in SHAPES]
    figures = plots.plot_files(paths, out, fmt=fmt)
    figures += plots.plot_files(paths, out, fmt=fmt, compare=True)
    report = out / "report.md"
    partial = report.with_name(report.name + ".partial")
    try:
        partial.write_text(markdown(rows, [f.name for f in figures]))
        os.replace(partial, report)  # whole, or the earlier one
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise StoreError(f"cannot write {str(report)!r}: {exc.strerror or exc}") from None
    return rows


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

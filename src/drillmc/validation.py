"""Validation of a calibration on a window of the record the fit never saw (``drillmc
calibrate ... --validate T0 T1``).

The best fit is run again, not refitted, on the validation window: driven by the record's top
speed from the record's last break-away at or before ``T0`` (the rule of the fit's own start,
:func:`drillmc.calibration.problem`: the same start state, each inertia's twist from the fit's
``T_sb1``), the burn-in before ``T0`` unscored. A window that is empty, outside the record,
holds no whole stick-slip cycle of it (:data:`drillmc.calibration.WINDOW_STICKS` starts of a
stuck spell) or overlaps the fit window is refused in one line, keyed ``validate_window``
(the window's name in ``FIT.h5``), before any fitting.

What it stores in ``FIT.h5`` (:func:`drillmc.calibration.write_fit`): ``/validate/data/*`` and
``/validate/fit/*``, laid out as ``/data`` and ``/fit`` are (the same datasets, units and long
names, on the record's grid over the validation window), and root attributes ``validate_*``:
the window, the run's start, the cost and its terms, the number of its residuals, and the
figures of merit (:mod:`drillmc.merit`) of the record and of the fit.

**The validation cost** is the calibration's (:func:`drillmc.calibration.cost_terms`: the same
two terms, weights, bins and normalisation by the record's standard deviations over the window)
computed from what the file stores: the 10 Hz filter runs over the validation window's samples
alone (:func:`score`), so that ``verify`` (and anyone) recomputes it from ``/validate/data`` and
``/validate/fit`` exactly. The fit's own ``cost`` filters from the fit run's start (its burn-in
included); the two rules differ only by the filter's edge transient over the first and last few
tens of milliseconds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import calibration as cal
from . import merit
from .errors import ConfigError
from .measurement import Measurement, low_pass

if TYPE_CHECKING:
    from .config import Config
    from .sidecar import Sidecar

#: The group the validation lives under in a fit file.
GROUP = "validate/"


def problem(
    record: Measurement,
    window: tuple[float, float],
    fit: cal.Problem,
    *,
    base: Config | None = None,
    columns: dict[str, str] | None = None,
    speed_unit: str = "rad/s",
) -> cal.Problem:
    """The run of ``fit``'s model over the validation ``window`` ``(T0, T1)`` [s] of
    ``record``: the same fitted names and fixed values (``base``), started at the record's last
    break-away at or before ``T0``.

    Raises
    ------
    ConfigError
        Keyed ``validate_window``: the window is empty, not inside the record, overlaps the fit
        window, holds no whole stick-slip cycle, or the record never breaks away before its
        end.
    """
    v0, v1 = (float(t) for t in window)
    t0, t1 = fit.window
    try:
        record.window(v0, v1)  # inside the record, not empty: said first
    except ConfigError as exc:
        raise ConfigError("validate_window", exc.message, refers=exc.refers) from None
    if v0 < t1 and t0 < v1:
        raise ConfigError(
            "validate_window",
            f"[{v0:g}, {v1:g}] s overlaps the fit window "
            f"({{window}}) [{t0:g}, {t1:g}] s; validate on a window the fit never "
            "saw",
            refers=("window",),
        )
    return cal.problem(
        record,
        (v0, v1),
        fit.names,
        base=base,
        bounds=dict(zip(fit.names, fit.bounds, strict=True)),
        columns=columns,
        speed_unit=speed_unit,
        key="validate_window",
    )


def scoring(data: Measurement) -> cal.Problem:
    """What the calibration's cost compares over a window's record ``data`` (every sample in
    the window), its filter run over the window alone: a problem with no model (``config``
    ``None``), for :func:`drillmc.calibration.cost_terms` only."""
    speed = low_pass(data.bit_speed, data.dt)
    torque = low_pass(data.torque_on_bit, data.dt)
    edges = np.linspace(speed.min(), speed.max(), cal.CYCLE_BINS + 1)
    return cal.Problem(
        data=data,
        window=(float(data.time[0]), float(data.time[-1])),
        config=None,
        names=(),
        bounds=(),  # type: ignore[arg-type]
        in_window=np.ones(len(data.time), bool),
        speed=speed,
        torque=torque,
        cycle=merit.hysteresis(speed[None], torque[None], edges, data.dt)[0],
        edges=edges,
    )


def score(
    data: Measurement,
    bit_speed: np.ndarray,
    torque: np.ndarray,
    weights: Mapping[str, float] | None = None,
) -> tuple[cal.Terms, int]:
    """The validation cost's terms of model signals (rows on ``data``'s grid: bit speed
    [rad/s], torque [N m], as the channels report them) against the record ``data`` of the
    window, summed by ``weights`` (``None``: the calibration's), and the number of its
    independent residuals (:func:`drillmc.calibration.residual_count`)."""
    prob = scoring(data)
    terms = cal.cost_terms(prob, np.atleast_2d(bit_speed), np.atleast_2d(torque), weights)
    return terms, cal.residual_count(prob)


@dataclass(frozen=True)
class Validation:
    """The best fit run on the validation window."""

    problem: cal.Problem
    """The validation run's: the record from its start (a break-away) to the window's end."""
    signals: cal.Signals
    """The best fit's, from the run's start (one row)."""
    terms: cal.Terms
    """The validation cost's terms (:func:`score`)."""
    n: int
    """Its independent residuals."""
    measured: merit.Merit
    fitted: merit.Merit

    @property
    def cost(self) -> float:
        return float(self.terms.total[0])

    def variables(self) -> dict:
        """``/validate/data/*``, ``/validate/fit/*``: laid out as ``/data``, ``/fit``."""
        return cal.window_variables(self.problem, self.signals, GROUP)

    def attrs(self) -> dict:
        """The fit file's ``validate_*`` root attributes."""
        out = {
            "validate_window": np.array(self.problem.window),
            "validate_start": float(self.problem.data.time[0]),
            "validate_cost": self.cost,
            "validate_cost_speed": float(self.terms.speed[0]),
            "validate_cost_cycle": float(self.terms.cycle[0]),
            "validate_cost_rest": float(self.terms.rest[0]),
            "validate_cost_hold": float(self.terms.hold[0]),
            "validate_residuals_n": self.n,
            "validate_cost_rule": "the calibration's cost of /validate/fit against "
            "/validate/data, the 10 Hz filter over the validation window alone",
        }
        for name, value in self.measured.as_dict().items():
            out[f"validate_measured_{name}"] = value
        for name, value in self.fitted.as_dict().items():
            out[f"validate_fitted_{name}"] = value
        return out


def run(prob: cal.Problem, best: cal.Fit) -> Validation:
    """Run ``best`` (no refit) over the validation problem ``prob`` (:func:`problem`)."""
    out = cal.signals(prob, best.x[None])
    keep = prob.in_window
    data = prob.data.select(keep)
    w, T = out.speed_reading[:, keep], out.torque_reading[:, keep]
    terms, n = score(data, w, T)
    return Validation(
        problem=prob,
        signals=out,
        terms=terms,
        n=n,
        measured=merit.figures(data.bit_speed, data.torque_on_bit, data.dt),
        fitted=merit.figures(w[0], T[0], data.dt),
    )


def stored(
    data: dict[str, np.ndarray], group: str = GROUP
) -> tuple[Measurement, np.ndarray, np.ndarray]:
    """A fit file's window as it stores it (``group`` ``""``: the fit window's ``/data`` and
    ``/fit``; ``"validate/"``: the validation's): the record, and the fit's bit speed and
    torque above the bit."""
    d = f"{group}data"
    record = Measurement(
        data[f"{d}/time"],
        data[f"{d}/top_speed"],
        data[f"{d}/bit_speed"],
        data[f"{d}/torque_on_bit"],
        source="",
    )
    return record, data[f"{group}fit/bit_speed"], data[f"{group}fit/torque_on_bit"]


def weights_of(attrs: Mapping) -> dict[str, float]:
    """The cost's weights a fit file was written by (its ``cost_weights``; drillmc 0.9.0's
    without).

    Raises
    ------
    ValueError
        ``cost_weights`` cannot be read.
    """
    return cal.read_weights(attrs.get("cost_weights", cal.describe_weights(cal.WEIGHTS_090)))


def is_validated(sidecar: Sidecar) -> bool:
    """Whether a fit file (:class:`drillmc.sidecar.Sidecar`) holds a validation."""
    return f"{GROUP}fit/time" in sidecar.data and "validate_cost" in sidecar.attrs


def check(sidecar: Sidecar) -> tuple[list[str], list[str]]:
    """What ``verify`` checks of a fit file's validation: ``/validate`` laid out as ``/data``
    and ``/fit`` (the same datasets, shapes agreeing), and its cost and figures of merit
    recomputed from the stored arrays equal to the stored ones. Returns ``(checked,
    problems)``, phrases."""
    data, attrs = sidecar.data, sidecar.attrs
    if not any(name.startswith(GROUP) for name in data) and "validate_cost" not in attrs:
        return [], []
    fit = sorted(n for n in data if n.split("/")[0] in ("data", "fit"))
    theirs = sorted(n[len(GROUP) :] for n in data if n.startswith(GROUP))
    if fit != theirs or "validate_cost" not in attrs:
        return [], [
            f"/validate is not laid out as /data and /fit (it has {', '.join(theirs)}; "
            f"they have {', '.join(fit)})"
        ]
    lengths = {len(data[f"{GROUP}{n}"]) for n in fit}
    if len(lengths) != 1:
        return [], ["/validate's datasets are of different lengths"]
    record, w, T = stored(data)
    try:
        weights = weights_of(attrs)
    except ValueError as exc:
        return [], [f"its cost_weights {attrs.get('cost_weights')!r} cannot be read: {exc}"]
    terms, n = score(record, w, T, weights)
    problems = []
    cost = float(terms.total[0])
    if not np.isclose(cost, float(attrs["validate_cost"]), rtol=1e-9, atol=0.0):
        problems.append(
            f"the validation cost recomputed from /validate, {cost:.6g}, is not "
            f"the stored {float(attrs['validate_cost']):.6g}"
        )
    if n != int(attrs.get("validate_residuals_n", -1)):
        problems.append(f"/validate has {n} residuals, not the stored validate_residuals_n")
    for who, signals in (
        ("measured", (record.bit_speed, record.torque_on_bit)),
        ("fitted", (w, T)),
    ):
        for name, value in merit.figures(*signals, record.dt).as_dict().items():
            if not np.isclose(
                value,
                float(attrs.get(f"validate_{who}_{name}", np.nan)),
                rtol=1e-9,
                atol=1e-12,
                equal_nan=True,
            ):
                problems.append(f"validate_{who}_{name} differs from /validate's")
    if problems:
        return [], problems
    t0, t1 = (float(t) for t in attrs["validate_window"])
    return [
        f"its validation on [{t0:g}, {t1:g}] s is laid out as /data and /fit, and its cost "
        f"({cost:.4g}) and figures of merit recompute from it"
    ], []


def describe(sidecar: Sidecar) -> list[str]:
    """``info``'s lines about a fit file's validation (none without one)."""
    if not is_validated(sidecar):
        return []
    a = sidecar.attrs
    t0, t1 = (float(t) for t in a["validate_window"])
    f0, f1 = (float(t) for t in a["window"])
    lines = [
        f"fit window: [{f0:g}, {f1:g}] s (from {float(a['start']):g} s), cost "
        f"{float(a['cost']):.4g}",
        f"validation: [{t0:g}, {t1:g}] s (from the break-away at "
        f"{float(a['validate_start']):g} s, no refit), cost {float(a['validate_cost']):.4g} "
        f"({_terms(a)}; {int(a['validate_residuals_n'])} residuals)",
    ]
    for name, (units, _) in merit.FIGURES.items():
        lines.append(
            f"  {name}: record {float(a[f'validate_measured_{name}']):.4g}, fit "
            f"{float(a[f'validate_fitted_{name}']):.4g} {units}"
        )
    return lines


def _terms(attrs: Mapping) -> str:
    """The validation cost's terms as ``info`` shows them: ``speed 0.01, cycle 0.02, ...``
    (those the file has)."""
    return ", ".join(
        f"{name} {float(attrs[f'validate_cost_{name}']):.4g}"
        for name in cal.WEIGHTS
        if f"validate_cost_{name}" in attrs
    )

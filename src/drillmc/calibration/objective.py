"""The calibration's cost (docs/how-to/calibration.md, "What is fitted, and how"): the 10 Hz
low-passed bit speed in time, the hysteresis cycle, the bit's rest and the torque while it is
held, weighted by :data:`WEIGHTS`, one value a candidate of an ensemble.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..measurement import low_pass
from ..merit import hysteresis
from .definition import Problem, accurate, parameter_rows, rest, simulate, stick_cutoff

#: The cost's terms and their weights (:func:`residuals`): the low-passed bit speed in time,
#: the hysteresis cycle, and the stuck spells, the bit's rest and the torque while it is held.
WEIGHTS = {"speed": 0.5, "cycle": 0.25, "rest": 0.125, "hold": 0.125}


#: drillmc 0.9.0's weights (the bit speed and the cycle alone), by which its fits are verified.
WEIGHTS_090 = {"speed": 0.75, "cycle": 0.25}


@dataclass(frozen=True)
class Terms:
    """The cost's terms (:data:`WEIGHTS`), one value a candidate each, and their weighted sum.
    ``weights``: the rule they are summed by (a fit file's ``cost_weights``: drillmc 0.9.0's
    fits had ``speed`` and ``cycle`` alone)."""

    speed: np.ndarray
    cycle: np.ndarray
    rest: np.ndarray
    hold: np.ndarray
    weights: Mapping[str, float] = field(default_factory=lambda: dict(WEIGHTS))

    @property
    def total(self) -> np.ndarray:
        return sum(weight * getattr(self, name) for name, weight in self.weights.items())


def describe_weights(weights: Mapping[str, float] = WEIGHTS) -> str:
    """A fit file's ``cost_weights``: ``"speed 0.5, cycle 0.25, rest 0.125, hold 0.125"``."""
    return ", ".join(f"{name} {weight}" for name, weight in weights.items())


def read_weights(text: str) -> dict[str, float]:
    """The weights a fit file's ``cost_weights`` names (:func:`describe_weights`).

    Raises
    ------
    ValueError
        Not that form, or a term the cost does not have.
    """
    out = {}
    for item in str(text).split(","):
        name, _, weight = item.strip().partition(" ")
        if name not in WEIGHTS:
            raise ValueError(f"the cost has no term {name!r}")
        out[name] = float(weight)
    return out


def residuals(prob: Problem, w: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, ...]:
    """The cost's residuals of simulated signals ``w``, ``T`` (rows on ``prob.data``'s grid),
    dimensionless, one array a term of :data:`WEIGHTS` (``inf`` for a candidate that left the
    finite range):

    - ``speed``: the low-passed bit speed's over the window in units of the measured one's
      standard deviation;
    - ``cycle``: the hysteresis cycle's per (branch, bin) the measurement visits, in units of
      the measured torque's;
    - ``rest``: :func:`rest`'s over the window, in units of the measured one's standard
      deviation: the stuck spells, how long and how deep;
    - ``hold``: the torque low-passed at :data:`STICK_CUTOFF` while the record's bit rests,
      each sample weighted by the record's :func:`rest` (normalised to a mean of one), in units
      of the measured torque's standard deviation: what the torque does in the stuck spells.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        wf = low_pass(w, prob.data.dt)[:, prob.in_window]
        Tf = low_pass(T, prob.data.dt)[:, prob.in_window]
        speed = (wf - prob.speed) / np.std(prob.speed)
        cycles = hysteresis(wf, Tf, prob.edges, prob.data.dt)
        seen = np.isfinite(prob.cycle)
        miss = np.ptp(prob.torque)  # a bin the model never visits: the torque's range off
        cycle = np.where(
            np.isfinite(cycles[:, seen]), cycles[:, seen] - prob.cycle[seen], miss
        ) / np.std(prob.torque)
        resting = (rest(w, prob.data.dt)[:, prob.in_window] - prob.rest) / prob.rest_scale
        Ts = low_pass(T, prob.data.dt, stick_cutoff(prob.data.dt))[:, prob.in_window]
        hold = np.sqrt(prob.rest / prob.rest_mean) * (Ts - prob.held_torque) / np.std(prob.torque)
    bad = ~(
        np.isfinite(w).all(axis=1) & np.isfinite(T).all(axis=1) & np.isfinite(speed).all(axis=1)
    )
    for term in (speed, cycle, resting, hold):
        term[bad] = np.inf
    return speed, cycle, resting, hold


def cost_terms(
    prob: Problem, w: np.ndarray, T: np.ndarray, weights: Mapping[str, float] | None = None
) -> Terms:
    """The cost's terms of simulated signals ``w``, ``T``: the mean squares of
    :func:`residuals`, summed by ``weights`` (``None``: :data:`WEIGHTS`)."""
    with np.errstate(over="ignore", invalid="ignore"):
        squares = [np.mean(r**2, axis=1) for r in residuals(prob, w, T)]
    return Terms(*squares, weights=dict(weights or WEIGHTS))


def cost(prob: Problem, X: np.ndarray) -> np.ndarray:
    """The cost of candidates ``X`` (``(n, d)`` search coordinates), one ensemble; ``inf`` for
    a candidate with ``T_sb1 < T_cb1`` or one that left the finite range."""
    X = np.atleast_2d(X)
    P = parameter_rows(prob, X)
    index = prob.config.model.index
    ordered = P[:, index["T_sb1"]] >= P[:, index["T_cb1"]] if "T_sb1" in index else True
    feasible = ordered & accurate(prob, P)  # only these are integrated
    total = np.full(len(X), np.inf)
    if feasible.any():
        total[feasible] = cost_terms(prob, *simulate(prob, X[feasible])).total
    return np.where(np.isfinite(total), total, np.inf)

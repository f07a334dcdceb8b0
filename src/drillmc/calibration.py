"""Calibration against a measured record: the cost, the global fit, the posterior.

A rig's record (:mod:`drillmc.measurement`) gives the top-drive speed, the bit speed and the
torque on bit. The model is driven by the measured top speed (``[drive] top_speed``, docs/spec.md
section 1) and its free parameters are fitted so that the simulated bit speed and torque on bit
match the measured ones over a window, by one cost (:func:`cost`, :data:`WEIGHTS`):

    J = 1/2 mean((w_f - w_f,meas)^2) / var(w_f,meas)
      + 1/4 mean((T_cycle - T_cycle,meas)^2) / var(T_f,meas)
      + 1/8 mean((r - r_meas)^2) / var(r_meas)
      + 1/8 mean(r_meas / mean(r_meas) (T_s - T_s,meas)^2) / var(T_f,meas)

``w_f``, ``T_f`` are the signals low-passed at 10 Hz (:func:`drillmc.measurement.low_pass`, as
Lobo et al. 2020 do, the same filter for both); ``T_cycle`` is the hysteresis cycle, the mean
low-passed torque in each of :data:`CYCLE_BINS` bins of low-passed bit speed, separately on the
accelerating and the decelerating branch (a bin the measurement visits and the model does not
counts as the torque's whole range off). The first term keeps the phase and the figures a
drilling engineer reads off the bit speed (stuck time, period, peak), the second the torque's
level and the cycle's shape and sense, which a time shift does not change. The last two see
the stuck spells at :data:`STICK_CUTOFF` (50 Hz, where the rig's channels still carry signal;
at 10 Hz a 25-40 ms spell is a shallow dip that a bit which never stops matches nearly as
well): ``r = clip(1 - w_s/W_REST, 0, 1)`` of the bit speed low-passed there (:func:`rest`: how
long and how deep the bit rests), and ``T_s``, the torque low-passed there, compared in the
samples where the record's bit rests (what the torque does while the bit is held: the
record's falls). drillmc 0.9.0 had the first two alone, weighted 3/4 and 1/4
(:data:`WEIGHTS_090`); its fits are verified by their own rule (``cost_weights``).

What the channels report of the model is the model's sensors' (``[sensors]``,
:mod:`drillmc.sensors`, docs/spec.md section 9): by default the torque in the shaft just above
the bit, ``T_string = c*(Omega - w) + k*phi``, and the bit speed, through an ideal instrument;
``torque = "bit"`` reads the torque on the bit instead, the friction's reaction ``T_fb =
T_string - c_b w - J_b dw/dt`` (the kernel's ``torque_on_bit``, which drops where the bit
stops), and an instrument (a first-order lag ``tau_torque``, ``tau_speed``, or a second-order
low-pass) filters both channels as the rig's instrument does, from the run's start, before the
cost's own filters. The sensors' parameters are fitted like the model's (:func:`sensor_values`).
:func:`string_torque` computes the paper model's shaft torque from the simulated bit speed.

Where each run starts: at a break-away of the measured bit (the end of a stuck spell, at or
before the window's start), a known state: ``w = 0`` and the string's torque at the static
friction torque, ``c*Omega + k*phi = T_sb`` (each candidate its own twist). The run covers the
burn-in before the window and the window; the cost and the files see only the window.

Any model of the layer (``--model MODEL.toml``: its ``[string]``, ``[top]``, ``[bit]`` and
parameters the starting point and the fixed values) is calibrated the same way, through the
model (:attr:`drillmc.config.Config.model`): its parameter columns, one rock layer (the law's
layer quantities collapsed, ``X2 = X1``), and a chain's run started at the record's last
break-away in a quasi-static state (every inertia above the bit at the record's top speed, the
bit stuck, each spring carrying ``T_sb1``: ``phi_i = T_sb/k_i``, ``phi_N = (T_sb - c_N Omega)/
k_N``; :func:`chain_state`), its measured torque the kernel's ``string_torque``
(``S_N = c_N (w_(N-1) - w_N) + k_N phi_N``), its steps checked by the model's own limits
(:meth:`~drillmc.models.chain.Chain.stable_step`, :meth:`~drillmc.models.chain.Chain.
growth_rate_bound`). A chain's default ``--fit`` (:func:`default_fit`): the string's ``J``,
``k``, ``c`` of the last two inertias, ``c_b``, the law's parameters, ``T_sb1`` and ``T_cb1``
where the law has them; its steps are the record's interval, or the model's ``simulation.dt``
where that is finer and divides it. The record has no motor side, so a driven top (``[top]
kind = "pi"`` or ``"torque"``) is run as a prescribed-speed top (:func:`prescribed_top`): its
inertia turns at the record's top speed.
A law scaled by the weight on bit (``field``) follows the record's ``wob`` channel where it has
one (``[drive] wob``: piecewise linear between the samples, ``WOB1 = WOB2`` the record's largest,
for the step checks), and ``WOB1`` is then no parameter to fit.

A population of candidates is one ensemble through the kernel (each candidate a row of the
parameter matrix): :func:`fit` runs ``scipy.optimize.differential_evolution(vectorized=True)``,
:func:`sample_posterior` ``emcee`` with ``vectorize=True``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Protocol

import numpy as np

from .config import Config, check_seed, config_from_dict
from .errors import ConfigError
from .files import sha256
from .kernel import advance, blocks, start
from .measurement import STUCK_BELOW, Measurement, check_filter, low_pass, statistics
from .merit import hysteresis
from .schema import PARAMETER_INDEX, PARAMETER_NAMES, SUMMARY_NAMES
from .sensors import Sensors
from .sensors import is_log_scale as sensor_log_scale
from .tops import PRESCRIBED


class Validation(Protocol):
    """What :func:`write_fit` writes of a validation (a :class:`drillmc.validation.Validation`).

    A protocol, not the class: :mod:`drillmc.validation` is built on this module (its problem,
    signals and cost), so this module imports nothing of it.
    """

    def variables(self) -> dict:
        """``/validate/data/*``, ``/validate/fit/*``."""
        ...

    def attrs(self) -> dict:
        """The fit file's ``validate_*`` root attributes."""
        ...


#: Parameters fitted by default (one rock layer: the fitted configuration has no transition).
DEFAULT_FIT = ("J_b", "k", "c", "c_b", "gamma_b", "T_sb1", "T_cb1")
#: Parameters a calibration may fit.
FITTABLE = ("J_b", "k", "c", "c_b", "gamma_b", "T_sb1", "T_cb1")
#: Default search bounds (a laboratory rig's scale: inertia 1e-4..1 kg m2, stiffness 1e-2..1e2
#: N m/rad, torques up to 10 N m); the scale parameters are searched in log space.
BOUNDS = {
    "J_b": (1e-4, 1.0),
    "k": (1e-2, 1e2),
    "c": (1e-5, 1.0),
    "c_b": (1e-5, 1.0),
    "gamma_b": (1e-2, 10.0),
    "T_sb1": (0.0, 10.0),
    "T_cb1": (0.0, 10.0),
}
LOG_SCALE = ("J_b", "k", "c", "c_b", "gamma_b")
#: A chain's string parameters (``J_i``, ``k_i``, ``c_i``, ``d_i``): their default bounds by
#: kind, the paper's inertia's, stiffness's and damping's (all searched in log space).
STRING_BOUNDS = {"J": BOUNDS["J_b"], "k": BOUNDS["k"], "c": BOUNDS["c"], "d": BOUNDS["c_b"]}
#: The largest ``h |lambda|`` of classical RK4 on the negative real axis: a chain's
#: :meth:`~drillmc.models.chain.Chain.stable_step` is this over its fastest rate, so
#: ``dt <= STIFF_LIMIT / RK4_REAL_LIMIT * stable_step`` is the paper's ``dt * fastest <=
#: STIFF_LIMIT``.
RK4_REAL_LIMIT = 2.785
#: The cost's terms and their weights (:func:`residuals`): the low-passed bit speed in time,
#: the hysteresis cycle, and the stuck spells, the bit's rest and the torque while it is held.
WEIGHTS = {"speed": 0.5, "cycle": 0.25, "rest": 0.125, "hold": 0.125}
#: drillmc 0.9.0's weights (the bit speed and the cycle alone), by which its fits are verified.
WEIGHTS_090 = {"speed": 0.75, "cycle": 0.25}
#: The cut-off [Hz] at which the stuck spells are seen (:func:`rest`, the ``hold`` term): half
#: the ~100 Hz the rig's channels carry; at the 10 Hz of the speed term a 25-40 ms stuck spell
#: is a shallow dip that a bit that never stops matches nearly as well.
STICK_CUTOFF = 50.0
#: The bit speed [rad/s] at and above which the bit does not rest at all (:func:`rest`):
#: ten times the merit's stuck threshold, so that a dip to near rest counts in part.
W_REST = 3.0
#: Bins of low-passed bit speed over which the hysteresis cycle is compared.
CYCLE_BINS = 16
#: Starts of stuck spells the measured bit speed must show in the window (10 Hz low-passed,
#: below STUCK_BELOW): two, one whole stick-slip cycle, whose period, stuck time and peak a
#: fit is judged by (a shorter window fits noise: `--window 37 37.001` is 2 samples).
WINDOW_STICKS = 2
#: Differential evolution: candidates per parameter, generations at most (the rig's fit stops
#: by about 160), the spread of the population's costs, relative to their mean, at which it
#: stops earlier, and its crossover probability (0.9: the parameters are strongly correlated;
#: 0.7 stalled the synthetic recovery at 10 times its cost).
POPULATION = 15
GENERATIONS = 200
#: Most independent searches a fit may make (``--restarts``).
MAX_RESTARTS = 16
TOLERANCE = 1e-4
RECOMBINATION = 0.9
#: scipy's mutation strategy: the best candidate plus a scaled difference of two others (the
#: rig's two-inertia model has two minima; ``benchmarks.rig_search`` compares strategies).
STRATEGY = "best1bin"
#: The posterior's walkers (each move hands half of them to the kernel as one ensemble),
#: steps, of which the first third are burn-in, and thinning.
WALKERS = 64
STEPS = 1200
THIN = 10
#: The largest ``h * rate`` a candidate may need of RK4: ``h = dt`` against its fastest rate in
#: slip, ``max((c + c_b)/J_b, sqrt(k/J_b))``, and ``h = dt/refine`` against the near-zero growth
#: rate (docs/spec.md section 5; a configuration is refused past it, a candidate costs ``inf``).
STIFF_LIMIT = 0.5
#: Residual spacing of the likelihood: the 10 Hz filter's Nyquist interval, 1/(2 * 10 Hz).
LIKELIHOOD_SPACING = 0.05  # s
#: Posterior draws behind the predictive envelope, and its quantile levels.
PREDICTIVE_DRAWS = 200
PREDICTIVE_LEVELS = (0.005, 0.995)


@dataclass(frozen=True)
class Problem:
    """What a calibration fits: the measured window, the base configuration of every run, the
    fitted parameters and their search space."""

    data: Measurement
    """The record from the run's start (a break-away) to the window's end."""
    window: tuple[float, float]
    """``(T0, T1)``, the record's time [s] over which the cost and the files compare."""
    config: Config
    """Every run's configuration: driven by the record's top speed from ``data.time[0]``,
    one sample, one rock layer."""
    names: tuple[str, ...]
    """The fitted parameters, in the order of a candidate's coordinates."""
    bounds: tuple[tuple[float, float], ...]
    """Their bounds in their own units."""
    in_window: np.ndarray
    """Which of ``data``'s samples lie in the window (boolean)."""
    speed: np.ndarray
    """The measured low-passed bit speed over the window [rad/s]."""
    torque: np.ndarray
    """The measured low-passed torque on bit over the window [N m]."""
    cycle: np.ndarray
    """The measured hysteresis cycle: mean low-passed torque per (branch, speed bin) [N m],
    NaN where the measurement has no sample."""
    edges: np.ndarray
    """The speed bins' edges [rad/s]."""
    coulomb_only: bool = False
    """The law's constant-friction member: the static friction torque follows the Coulomb one
    (``T_sb1 = T_cb1``) and the law's :attr:`~drillmc.laws.base.Law.constant` values hold (the
    field law's ``a_2 = 0``): no decay."""

    @cached_property
    def rest(self) -> np.ndarray:
        """The measured bit's :func:`rest` over the window (the filter from the run's start)."""
        return rest(self.data.bit_speed, self.data.dt)[self.in_window]

    @cached_property
    def rest_scale(self) -> float:
        """Its standard deviation (1 where it is constant: a window that never rests)."""
        return float(np.std(self.rest)) or 1.0

    @cached_property
    def rest_mean(self) -> float:
        """Its mean (1 where it never rests)."""
        return float(np.mean(self.rest)) or 1.0

    @cached_property
    def held_torque(self) -> np.ndarray:
        """The measured torque low-passed at :data:`STICK_CUTOFF` over the window [N m]."""
        return low_pass(self.data.torque_on_bit, self.data.dt,
                        stick_cutoff(self.data.dt))[self.in_window]  # fmt: skip

    @property
    def search_bounds(self) -> list[tuple[float, float]]:
        """The bounds in search coordinates (the log of a scale parameter)."""
        return [_to_search(n, np.array(b)).tolist() for n, b in zip(self.names, self.bounds,
                                                                   strict=True)]  # fmt: skip


def problem(
    record: Measurement,
    window: tuple[float, float],
    names: Sequence[str] | None = None,
    *,
    base: Config | None = None,
    bounds: dict[str, tuple[float, float]] | None = None,
    drive_file: str | Path | None = None,
    columns: dict[str, str] | None = None,
    speed_unit: str = "rad/s",
    key: str = "--window",
) -> Problem:
    """The calibration of ``record`` over ``window``.

    Parameters
    ----------
    record
        The whole record (its part before the window gives the burn-in).
    window
        ``(T0, T1)`` [s].
    names
        The parameters to fit (:func:`fittable`); the others keep ``base``'s values; ``None``:
        :func:`default_fit`.
    base
        The model and the values of the parameters not fitted (their centres; the paper's by
        default): ``--model MODEL.toml``. A driven top is run as a prescribed-speed top
        (:func:`prescribed_top`: the record has no motor side). A ``field`` law follows the
        record's weight on bit where it has one (``record.wob``).
    bounds
        Search bounds by parameter, replacing :data:`BOUNDS`'.
    drive_file, columns, speed_unit
        The record's file as ``[drive] top_speed`` names it in the fitted configuration, and
        how it is read (``None``: the record's own resolved path, and its SHA-256 as
        ``drive.sha256``).
    key
        The option that gave the window, naming it in the errors (``--validate``: a
        validation's window, :mod:`drillmc.validation`).

    Raises
    ------
    ConfigError
        A name is not fittable or repeated, a bound is empty or outside the physics, the window
        does not fit the record or holds no whole stick-slip cycle of it
        (:data:`WINDOW_STICKS`), the record is sampled too slowly for the cost's filter
        (:func:`drillmc.measurement.check_filter`), or the record never breaks away before the
        window's end.
    """
    if base is not None and not base.model.paper and base.model.top.inertia:
        base = prescribed_top(base)  # the record has no motor side: its top speed drives
    model = base.model if base is not None else None
    sensors = base.sensors if base is not None else Sensors()
    wob = record.wob is not None and model is not None and model.law.layer == ("WOB",)
    allowed = (fittable(model, wob=wob) if model is not None else FITTABLE) + sensors.names
    if names is None:
        names = default_names(base)
    names = tuple(names)
    for name in names:
        if name not in allowed:
            raise ConfigError("--fit", f"{name!r} cannot be fitted; choose among "
                              f"{', '.join(allowed)}")  # fmt: skip
    if len(set(names)) != len(names) or not names:
        raise ConfigError("--fit", "name each parameter once, at least one")
    chain = model is not None and not model.paper
    limits = (default_bounds(model, base) if chain else dict(BOUNDS)) \
        | {n: sensors.bounds(n) for n in sensors.names} | dict(bounds or {})  # fmt: skip
    for name, (lo, hi) in limits.items():
        if (chain or name in sensors.names) and name not in names:
            continue  # a chain's, a sensor's other parameters keep their values
        log = _log_scale(name)
        least = "0 < lo" if log else "0 <= lo"
        if not ((0.0 < lo if log else 0.0 <= lo) and lo < hi and math.isfinite(hi)):
            raise ConfigError("--bounds", f"{name}: [{lo}, {hi}] is not {least} < hi")
    t0, t1 = window
    try:
        inside = record.window(t0, t1)  # checks the window against the record
    except ConfigError as exc:
        raise ConfigError(key, exc.message) from None
    check_filter(record)  # a rate the cost's 10 Hz filter needs
    _check_informative(inside, (t0, t1), columns, key)
    start_time = _start_time(record, t0, t1, key)
    half = 0.5 * record.dt
    data = record.select((record.time >= start_time - half) & (record.time <= t1 + half))
    _check_drive(data, t1, base, names, columns, key)
    in_window = data.time >= t0 - 0.5 * data.dt
    digest = record.digest if drive_file is None else ""
    drive_file = drive_file if drive_file is not None else record.path or record.source
    config = _run_config(base, data, drive_file, columns, speed_unit, digest)
    speed = low_pass(data.bit_speed, data.dt)[in_window]
    torque = low_pass(data.torque_on_bit, data.dt)[in_window]
    _check_cycle(speed, data.dt, t0, t1, key)
    edges = np.linspace(speed.min(), speed.max(), CYCLE_BINS + 1)
    return Problem(data=data, window=(float(t0), float(t1)), config=config, names=names,
                   bounds=tuple(limits[n] for n in names), in_window=in_window, speed=speed,
                   torque=torque, cycle=hysteresis(speed[None], torque[None], edges, data.dt)[0],
                   edges=edges)  # fmt: skip


def _channel(signal: str, columns: dict[str, str] | None) -> str:
    """A record's channel as a message names it: the signal, and the file's name for it where
    ``--columns`` gave one."""
    name = (columns or {}).get(signal)
    return f"{signal} ({name!r})" if name and name != signal else signal


def _check_informative(
    inside: Measurement,
    window: tuple[float, float],
    columns: dict[str, str] | None = None,
    key: str = "--window",
) -> None:
    """Refuse a window over which a channel the cost compares, the bit speed or the torque,
    is constant: it carries no information, and the cost divides each term by the measured
    channel's spread over the window (zero: the cost is NaN or huge whatever the candidate).
    A window of fewer than two samples is left to the whole-cycle rule (:func:`_check_cycle`)."""
    t0, t1 = window
    if len(inside.time) < 2:
        return
    for signal, unit, term in (("bit_speed", "rad/s", "speed"), ("torque_on_bit", "N m",
                                                                   "cycle")):  # fmt: skip
        values = getattr(inside, signal)
        if np.ptp(values) == 0.0:
            raise ConfigError(key, f"the record's {_channel(signal, columns)} is "
                              f"{values[0]:.6g} {unit} throughout [{t0:g}, {t1:g}] s: a "
                              "constant channel carries no information, and the cost divides "
                              f"its {term} term by the channel's spread (zero here); fit a "
                              "window where it varies")  # fmt: skip


def _check_drive(
    data: Measurement,
    t1: float,
    base: Config | None,
    names: Sequence[str],
    columns: dict[str, str] | None = None,
    key: str = "--window",
) -> None:
    """Refuse a run whose drive cannot tell the fitted parameters apart: a top speed that is 0
    throughout the run (nothing drives the string), or a ``field`` law whose weight on bit is 0
    throughout the run (the record's ``wob``, or a ``WOB1`` of 0 not fitted where the record
    has none), whose torque ``WOB a_0 (...)`` is then 0 whatever the law's parameters. A
    constant, non-zero top speed is the paper's own drive and is not refused."""
    span = f"the run [{data.time[0]:g}, {t1:g}] s (from the break-away before the window)"
    if not np.any(data.top_speed):
        raise ConfigError(key, f"the record's {_channel('top_speed', columns)} is 0 throughout "
                          f"{span}: nothing drives the string, so the model's bit only lets go "
                          "of its starting twist whatever its parameters; fit a window where "
                          "the top drive turns")  # fmt: skip
    if base is None or base.model.law.layer != ("WOB",):
        return
    law = f"the {base.model.law.name} law's torque is WOB a_0 (...), 0 whatever its parameters"
    if data.wob is not None:
        if not np.any(data.wob):
            raise ConfigError(key, f"the record's {_channel('wob', columns)} is 0 N throughout "
                              f"{span}: {law}, so the cost is the frictionless bit's; fit a "
                              "record (or a window) whose weight on bit is measured")  # fmt: skip
    elif "WOB1" not in names and base.parameters["WOB1"].centre() == 0.0:
        raise ConfigError("--model", f"parameters.WOB1 is 0 N and the record has no wob "
                          f"channel: {law}, so the cost is the frictionless bit's; give WOB1 "
                          "a value, fit it (--fit), or name the record's wob (--columns "
                          "wob=NAME)")  # fmt: skip


def _check_cycle(
    speed: np.ndarray, dt: float, t0: float, t1: float, key: str = "--window"
) -> None:
    """Refuse a window whose measured (low-passed) bit speed holds no whole stick-slip cycle:
    fewer than :data:`WINDOW_STICKS` starts of a stuck spell."""
    starts = statistics(speed, dt, filtered=True).n_stick
    if starts < WINDOW_STICKS:
        what = "a fit" if key == "--window" else "a validation"
        raise ConfigError(key, f"[{t0:g}, {t1:g}] s holds {starts} start(s) of a stuck "
                          f"spell of the measured bit (10 Hz low-passed, below {STUCK_BELOW} "
                          f"rad/s); {what} needs a whole stick-slip cycle, {WINDOW_STICKS} "
                          "starts: widen the window")  # fmt: skip


def _start_time(record: Measurement, t0: float, t1: float, key: str = "--window") -> float:
    """The last break-away of the measured bit at or before ``t0`` (the first after it if
    there is none), where a run starts: the end of a stuck spell of the low-passed speed, at
    its last upward zero crossing within the spell (the bit starts from rest there)."""
    w = low_pass(record.bit_speed, record.dt)
    stuck = w < STUCK_BELOW
    ends = np.flatnonzero(stuck[:-1] & ~stuck[1:])  # last stuck sample of each spell
    releases = []
    for end in ends:
        begin = end
        while begin > 0 and stuck[begin - 1]:
            begin -= 1
        rising = np.flatnonzero((w[begin:end] <= 0.0) & (w[begin + 1 : end + 1] > 0.0))
        releases.append(record.time[begin + rising[-1] + 1] if rising.size else record.time[end])
    releases = np.array(releases)
    before = releases[releases <= t0 + 1e-9]
    if before.size:
        return float(before[-1])
    after = releases[releases < t1]
    if not after.size:
        raise ConfigError(key, f"the bit never breaks away from a stuck spell "
                          f"(below {STUCK_BELOW} rad/s) before {t1} s: no state to start "
                          "from")  # fmt: skip
    return float(after[0])


def _run_config(
    base: Config | None,
    data: Measurement,
    drive_file: str | Path,
    columns: dict[str, str] | None,
    speed_unit: str,
    digest: str = "",
) -> Config:
    """One sample, fixed parameters, one rock layer, driven by the record from its start."""
    if base is None:
        from .config import load_config  # noqa: PLC0415

        base = load_config(None)
    values = {n: float(p.centre()) for n, p in base.parameters.items()}
    span = round((data.time[-1] - data.time[0]) / data.dt) * data.dt
    values |= {lower: values[upper] for upper, lower in _second_layer(base.model).items()}
    values |= {"t1": span + 1.0, "t2": span + 2.0}
    wob = data.wob is not None and base.model.law.layer == ("WOB",)
    if wob:  # the record's WOB drives the law; the step checks see its largest
        values |= dict.fromkeys(("WOB1", "WOB2"), float(np.max(data.wob)))
    raw = {
        "parameters": values,
        "transition": {"shape": "linear"},
        "simulation": {"t_end": span, "dt": data.dt, "output_dt": data.dt, "n_samples": 1},
        "output": {"dtype": "float64", "chunk_times": 4096},
        "drive": {"top_speed": str(drive_file), "sha256": digest, "start": float(data.time[0]),
                  "columns": dict(columns or {}), "speed_unit": speed_unit,
                  "wob": wob},  # fmt: skip
    }
    if not base.sensors.is_default:  # what the channels report: the cost's
        raw["sensors"] = base.sensors.to_table()
    if not base.model.paper:  # the model's sections, and its numerics
        whole = base.to_dict()
        raw |= {key: whole[key] for key in ("string", "top", "bit") if key in whole}
        raw["simulation"] |= {"refine": base.refine, "refine_speed": base.refine_speed}
        steps = data.dt / base.dt
        if base.dt < data.dt and abs(steps - round(steps)) < 1e-9 * steps:
            raw["simulation"]["dt"] = data.dt / round(steps)  # the model's finer step
    # the drive's knots are the record's own, shifted onto the run's clock
    knots = (data.time - data.time[0], data.top_speed) + ((data.wob,) if wob else ())
    return config_from_dict(raw, drive_values=knots)


def prescribed_top(base: Config) -> Config:
    """``base`` with its driven top (``[top] kind = "torque"`` or ``"pi"``: an inertia turned
    by a motor) replaced by a prescribed-speed top, the top's parameters dropped: the record
    has no motor side, so its top speed drives the string below the top, as the top's own
    inertia would if it followed the record exactly."""
    raw = base.to_dict()
    raw["top"] = {"kind": PRESCRIBED.kind}
    gone = {p.name for p in base.model.top.parameters}
    raw["parameters"] = {n: v for n, v in raw["parameters"].items() if n not in gone}
    raw.pop("drive", None)
    return config_from_dict(raw)


def _log_scale(name: str) -> bool:
    """A scale parameter, searched in log space: the paper's (:data:`LOG_SCALE`) and a chain's
    string parameters (``J_i``, ``k_i``, ``c_i``, ``d_i``)."""
    kind, _, number = name.partition("_")
    return name in LOG_SCALE or (kind in STRING_BOUNDS and number.isdigit()) \
        or sensor_log_scale(name)  # fmt: skip


def _to_search(name: str, value: np.ndarray) -> np.ndarray:
    return np.log(value) if _log_scale(name) else value


def _from_search(name: str, x: np.ndarray) -> np.ndarray:
    return np.exp(x) if _log_scale(name) else x


def _second_layer(model) -> dict[str, str]:
    """The law's lower-layer parameters by their upper-layer one (``T_cb2`` by ``T_cb1``...):
    one rock layer collapses each onto the other."""
    from .models.chain import LAYERS  # noqa: PLC0415

    return {LAYERS[q][0].name: LAYERS[q][1].name for q in model.law.layer}


def fittable(model, *, wob: bool = False) -> tuple[str, ...]:
    """The parameters a calibration of ``model`` may fit: the paper's :data:`FITTABLE`; a
    chain's every parameter but the lower layer's (one rock layer), the transition's times,
    the Karnopp band and a prescribed top's speed (the record's); with a measured weight on bit
    (``wob``: the record's drives a ``field`` law) not ``WOB1`` either."""
    if model.paper:
        return FITTABLE
    skip = {*_second_layer(model).values(), "t1", "t2", "D_v",
            *(p.name for p in model.top.parameters)}  # fmt: skip
    if wob:
        skip |= set(_second_layer(model))
    return tuple(n for n in model.names if n not in skip)


def default_fit(model) -> tuple[str, ...]:
    """What ``--fit`` fits by default, what the record identifies: the paper's
    :data:`DEFAULT_FIT`; for a chain the string's ``J``, ``k`` and ``c`` of its last two
    inertias, ``c_b``, the law's parameters and, for a law with a static and a Coulomb torque
    (``karnopp_exp``, ``stribeck``, ``coulomb``), ``T_sb1`` and ``T_cb1``. A law scaled by the
    weight on bit (``field``) fits its ``a_0 .. a_3`` but not ``WOB1``: the torque is ``WOB
    a_0 (...)``, so ``a_0`` and ``WOB1`` are one scale (and a measured WOB is the record's)."""
    if model.paper:
        return DEFAULT_FIT
    string = model.string_names
    last = tuple(nm for kind in ("J", "k", "c") for nm in string[kind][-2:])
    upper = tuple(n for n in ("T_sb1", "T_cb1") if n in _second_layer(model))
    return (*last, "c_b", *(p.name for p in model.law.parameters), *upper)


def default_names(base: Config | None) -> tuple[str, ...]:
    """What ``--fit`` fits by default of the model ``base`` (``None``: the paper's):
    :func:`default_fit` of its model, and every parameter of its sensors' instrument
    (``tau_torque``, ``tau_speed`` of a ``lag``)."""
    if base is None:
        return DEFAULT_FIT
    return default_fit(base.model) + base.sensors.names


def default_bounds(model, base: Config | None = None) -> dict[str, tuple[float, float]]:
    """The default search bounds of ``model``'s fittable parameters: :data:`BOUNDS` by name, a
    string parameter's kind's (:data:`STRING_BOUNDS`), else a decade either side of ``base``'s
    value, not below the spec's lower limit (0 to 10 for a value of zero)."""
    out = {}
    for spec in model.parameters:
        kind, _, number = spec.name.partition("_")
        if spec.name in BOUNDS:
            out[spec.name] = BOUNDS[spec.name]
        elif kind in STRING_BOUNDS and number.isdigit():
            out[spec.name] = STRING_BOUNDS[kind]
        else:
            value = abs(float(base.parameters[spec.name].centre())) if base is not None \
                and spec.name in base.parameters else 0.0  # fmt: skip
            low = max(spec.low, 0.0) if math.isfinite(spec.low) else 0.0
            out[spec.name] = (max(value / 10.0, low), value * 10.0) if value > 0.0 \
                else (low, 10.0)  # fmt: skip
    return out


def parameter_rows(prob: Problem, X: np.ndarray) -> np.ndarray:
    """The parameter matrix of candidates ``X`` (``(n, len(names))``, search coordinates):
    the base configuration's values with the fitted ones replaced, one rock layer."""
    X = np.atleast_2d(X)
    model = prob.config.model
    index = model.index
    P = np.empty((X.shape[0], len(model.names)))
    for name, p in prob.config.parameters.items():
        P[:, index[name]] = p.centre()
    for j, name in enumerate(prob.names):
        if name in index:  # not a sensor's
            P[:, index[name]] = _from_search(name, X[:, j])
    if prob.coulomb_only and "T_sb1" in index:
        P[:, index["T_sb1"]] = P[:, index["T_cb1"]]
    if prob.coulomb_only:
        for name, value in model.law.constant:
            P[:, index[name]] = value
    for upper, lower in _second_layer(model).items():
        P[:, index[lower]] = P[:, index[upper]]
    return np.ascontiguousarray(P)


def sensor_values(prob: Problem, X: np.ndarray) -> dict[str, np.ndarray]:
    """The fitted sensor parameters of candidates ``X`` (search coordinates), by name, one
    value a candidate (the sensors' other parameters keep their fixed values)."""
    X = np.atleast_2d(X)
    own = prob.config.sensors.names
    return {n: _from_search(n, X[:, j]) for j, n in enumerate(prob.names) if n in own}


def chain_state(prob: Problem, P: np.ndarray) -> np.ndarray:
    """A chain's state at the run's start, a break-away, one row a candidate (the kernel's
    rows: twists, speeds): quasi-static, every inertia above the bit at the record's top speed
    ``Omega``, the bit at rest and stuck, each spring carrying the static friction torque
    ``T_sb1``: ``phi_i = T_sb/k_i`` above the bit, ``phi_N = (T_sb - c_N Omega)/k_N`` (a law
    without a static torque: the springs carry none, ``T_sb = 0``)."""
    model = prob.config.model
    index, names, n = model.index, model.string_names, model.n
    omega = prob.data.top_speed[0]
    T_sb = P[:, index["T_sb1"]] if "T_sb1" in index else np.zeros(len(P))
    y = np.zeros((len(P), model.n_state))
    for i, nm in enumerate(names["k"]):
        y[:, i] = T_sb / P[:, index[nm]]
    y[:, n - 1] -= P[:, index[names["c"][-1]]] * omega / P[:, index[names["k"][-1]]]
    y[:, n : 2 * n - 1] = omega
    return y


def initial_twist(prob: Problem, P: np.ndarray) -> np.ndarray:
    """Each candidate's twist at the run's start, a break-away: ``c*Omega + k*phi = T_sb``
    [rad]."""
    c, k, T_sb = (P[:, PARAMETER_INDEX[n]] for n in ("c", "k", "T_sb1"))
    return (T_sb - c * prob.data.top_speed[0]) / k


@dataclass(frozen=True)
class Signals:
    """Simulated signals on the record's time grid from the run's start, a row a candidate."""

    bit_speed: np.ndarray
    """[rad/s]"""
    friction_torque: np.ndarray
    """The torque on bit ``T_fb`` [N m], the kernel's ``torque_on_bit``."""
    string_torque: np.ndarray
    """The torque in the shaft just above the bit [N m]."""
    speed_reading: np.ndarray | None = None
    """The bit speed as the speed channel reports it [rad/s] (the sensors')."""
    torque_reading: np.ndarray | None = None
    """The torque as the torque channel reports it [N m]: the sensors' reading of the torque
    (:attr:`string_torque` or :attr:`friction_torque`) through their instrument."""


def signals(prob: Problem, X: np.ndarray) -> Signals:
    """The :class:`Signals` of candidates ``X`` (search coordinates), as one ensemble, with
    what the record's channels report of them (:func:`sensed`)."""
    return sensed(prob, _model_signals(prob, X), X)


def sensed(prob: Problem, out: Signals, X: np.ndarray) -> Signals:
    """``out`` with the channels' readings: the bit speed and the sensors' torque, each
    through their instrument at the candidates' values (docs/spec.md section 9), started at
    the run's start with the output equal to the input."""
    sensors, dt = prob.config.sensors, prob.data.dt
    values = sensor_values(prob, X)
    torque = getattr(out, sensors.torque.signal)
    return replace(out, speed_reading=sensors.report("speed", out.bit_speed, dt, values),
                   torque_reading=sensors.report("torque", torque, dt, values))  # fmt: skip


def _model_signals(prob: Problem, X: np.ndarray) -> Signals:
    """The model's signals of candidates ``X``, one ensemble through the kernel."""
    P = parameter_rows(prob, X)
    config = prob.config.replace(n_samples=len(P))
    n = len(P)
    if not config.model.paper:
        return _chain_signals(prob, config, P)
    w = np.empty((n, config.n_times))
    T = np.empty_like(w)
    phi0 = initial_twist(prob, P)
    state = start(n, 0.0, phi0)
    advance(config, P, state, (0, config.n_times), w, T, np.empty((n, len(SUMMARY_NAMES))))
    w, T = w[:, : len(prob.data.time)], T[:, : len(prob.data.time)]
    return Signals(w, T, string_torque(prob, P, phi0, w))


def _chain_signals(prob: Problem, config: Config, P: np.ndarray) -> Signals:
    """A chain's :class:`Signals` through the kernel's interface, each candidate started in
    its :func:`chain_state`; the measured torque's counterpart is the kernel's
    ``string_torque``."""
    n, m = len(P), config.model
    state = blocks.start(config, n)
    state[:, : m.n_state] = chain_state(prob, P)  # the bit at rest: stuck, as start has it
    outputs = blocks.allocate(config, n, config.n_times, fill=None, dtype="float64")
    summary = np.empty((n, blocks.summary_width(config)))
    blocks.advance(config, P, state, (0, config.n_times), outputs, summary)
    keep = len(prob.data.time)
    return Signals(outputs["bit_speed"][:, :keep], outputs["torque_on_bit"][:, :keep],
                   outputs["string_torque"][:, :keep])  # fmt: skip


def simulate(prob: Problem, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bit speed [rad/s] and the torque [N m] of candidates ``X`` as the record's channels
    report them (the sensors': :func:`sensed`): what the cost compares."""
    out = signals(prob, X)
    return out.speed_reading, out.torque_reading


def string_torque(prob: Problem, P: np.ndarray, phi0: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The torque in the string just above the bit, ``c*(Omega - w) + k*phi`` [N m], from the
    bit speed on the record's grid: the twist ``phi = phi0 + integral (Omega - w) dt`` by the
    trapezoidal rule (exact in stick, where ``w = 0`` and the drive is linear between
    samples)."""
    c, k = P[:, PARAMETER_INDEX["c"], None], P[:, PARAMETER_INDEX["k"], None]
    slip = prob.data.top_speed[None, :] - w
    phi = np.empty_like(w)
    phi[:, 0] = phi0
    steps = 0.5 * (slip[:, 1:] + slip[:, :-1]) * prob.data.dt
    phi[:, 1:] = phi0[:, None] + np.cumsum(steps, axis=1)
    return c * slip + k * phi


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


def rest(w: np.ndarray, dt: float) -> np.ndarray:
    """How deep the bit rests, ``clip(1 - w_s / W_REST, 0, 1)`` of the bit speed ``w`` low-passed
    at :data:`STICK_CUTOFF` (``w_s``): 1 stuck, 0 above :data:`W_REST`, between them a dip
    that nearly stops (dimensionless)."""
    return np.clip(1.0 - low_pass(w, dt, stick_cutoff(dt)) / W_REST, 0.0, 1.0)


def stick_cutoff(dt: float) -> float:
    """The cut-off [Hz] at which the stuck spells are seen in a record sampled every ``dt``
    seconds: :data:`STICK_CUTOFF`, or 0.8 of the Nyquist frequency where that is lower (a
    record sampled below 125 Hz)."""
    return min(STICK_CUTOFF, 0.4 / dt)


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
        cycle = np.where(np.isfinite(cycles[:, seen]), cycles[:, seen] - prob.cycle[seen],
                         miss) / np.std(prob.torque)  # fmt: skip
        resting = (rest(w, prob.data.dt)[:, prob.in_window] - prob.rest) / prob.rest_scale
        Ts = low_pass(T, prob.data.dt, stick_cutoff(prob.data.dt))[:, prob.in_window]
        hold = np.sqrt(prob.rest / prob.rest_mean) * (Ts - prob.held_torque) \
            / np.std(prob.torque)  # fmt: skip
    bad = ~(np.isfinite(w).all(axis=1) & np.isfinite(T).all(axis=1)
            & np.isfinite(speed).all(axis=1))  # fmt: skip
    for term in (speed, cycle, resting, hold):
        term[bad] = np.inf
    return speed, cycle, resting, hold


def cost_terms(prob: Problem, w: np.ndarray, T: np.ndarray,
               weights: Mapping[str, float] | None = None) -> Terms:  # fmt: skip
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


def accurate(prob: Problem, P: np.ndarray) -> np.ndarray:
    """Which parameter rows the run's steps integrate accurately (:data:`STIFF_LIMIT`); a
    chain's by its model's limits at each row (:func:`_chain_accurate`)."""
    if not prob.config.model.paper:
        return _chain_accurate(prob, P)
    J_b, c, c_b, k, gamma_b, T_sb, T_cb = (
        P[:, PARAMETER_INDEX[n]] for n in ("J_b", "c", "c_b", "k", "gamma_b", "T_sb1", "T_cb1")
    )
    dt, refine = prob.config.dt, prob.config.refine
    fastest = np.maximum((c + c_b) / J_b, np.sqrt(k / J_b))
    growth = np.maximum(gamma_b * (T_sb - T_cb) - c - c_b, 0.0) / J_b
    return (dt * fastest <= STIFF_LIMIT) & (dt / refine * growth <= STIFF_LIMIT)


def _chain_accurate(prob: Problem, P: np.ndarray) -> np.ndarray:
    """A chain's rows the steps integrate accurately: ``dt`` within :data:`STIFF_LIMIT` /
    :data:`RK4_REAL_LIMIT` of the model's RK4 stability step, and ``dt/refine`` times its
    near-zero growth rate within :data:`STIFF_LIMIT` (docs/spec.md sections 5 and 7)."""
    model, config = prob.config.model, prob.config
    out = np.zeros(len(P), bool)
    rows, points = [], []
    for r, row in enumerate(P):
        if not np.all(np.isfinite(row)):
            continue
        values = {name: (float(v), float(v)) for name, v in zip(model.names, row, strict=True)}
        try:
            growth = model.growth_rate_bound(values)
        except (ArithmeticError, ValueError):
            continue
        if config.dt / config.refine * growth <= STIFF_LIMIT:
            rows.append(r)
            points.append(values)
    if points:  # the stiffness of every candidate left, at once
        with np.errstate(all="ignore"):
            try:
                steps = model.stable_steps(points)
            except np.linalg.LinAlgError:  # one bad matrix: each on its own
                steps = np.array([_stable_step_or_zero(model, v) for v in points])
        out[rows] = config.dt <= STIFF_LIMIT / RK4_REAL_LIMIT * steps
    return out


def _stable_step_or_zero(model, values) -> float:
    """:meth:`~drillmc.models.chain.Chain.stable_step`, 0 where its eigenvalues fail."""
    try:
        return model.stable_step(values)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError):
        return 0.0


@dataclass(frozen=True)
class Fit:
    """A fitted candidate."""

    x: np.ndarray
    """Search coordinates."""
    values: dict[str, float]
    """The fitted parameters in their units."""
    cost: float
    terms: Terms
    generations: int
    evaluations: int
    population: int = 0
    """Candidates a generation of the search (0: none searched)."""
    searches: tuple[float, ...] = ()
    """Each independent search's best cost, before the polish (:func:`fit`'s ``restarts``)."""


def random_state(seed: int) -> np.random.RandomState:
    """The legacy generator the search and the sampler's moves draw from, for any seed from 0 to
    2**64 - 1 (:func:`drillmc.config.check_seed`): Mersenne Twister seeded with the seed itself
    when it fits 32 bits (the stream drillmc 0.6.0 gave those seeds, so their fits are
    reproduced), else with its two 32-bit words, low first (a key of two words: a stream of its
    own).

    Raises
    ------
    ConfigError
        Keyed ``--seed``: not a whole number from 0 to 2**64 - 1.
    """
    seed = check_seed("--seed", seed)
    return np.random.RandomState(seed if seed < 2**32 else [seed & 0xFFFFFFFF, seed >> 32])


def restart_state(seed: int, restart: int) -> np.random.RandomState:
    """The generator of search ``restart`` of a fit seeded ``seed``: :func:`random_state` for
    the first (0), so that a fit of one search is 0.9.0's; for the others Mersenne Twister
    seeded with the key ``[low word, high word, restart]``, a stream of its own."""
    if restart == 0:
        return random_state(seed)
    seed = check_seed("--seed", seed)
    return np.random.RandomState([seed & 0xFFFFFFFF, seed >> 32, restart])


def fit(
    prob: Problem,
    *,
    seed: int = 0,
    generations: int | None = None,
    population: int = POPULATION,
    progress: Callable[[int], None] | None = None,
    restarts: int = 1,
    strategy: str = STRATEGY,
) -> Fit:
    """The global fit: differential evolution over the search bounds, each generation's
    candidates one ensemble (``vectorized=True``, ``updating="deferred"``), ``restarts``
    independent searches (:func:`restart_state`: the first is the seed's own stream), then the
    best of them polished by L-BFGS-B from its best candidate, each gradient (central
    differences) one ensemble too (:func:`polish`).

    ``progress`` is called with the number of candidates of each ensemble, the search's
    generations and the polish's gradients: :func:`budget` in all at most; ``generations`` at
    most (``None``: :data:`GENERATIONS`); ``strategy`` scipy's (:data:`STRATEGY`).
    """
    generations = GENERATIONS if generations is None else generations
    from scipy.optimize import differential_evolution  # noqa: PLC0415

    evaluations, members = 0, []

    def population_cost(xt: np.ndarray) -> np.ndarray:  # (d, S) -> (S,)
        nonlocal evaluations
        values = cost(prob, xt.T)
        evaluations += xt.shape[1]
        members.append(xt.shape[1])
        if progress is not None:
            progress(xt.shape[1])
        return np.where(np.isfinite(values), values, 1e30)

    check_restarts(restarts)
    results = [differential_evolution(
        population_cost, prob.search_bounds, vectorized=True, updating="deferred",
        popsize=population, maxiter=generations, seed=restart_state(seed, r), tol=TOLERANCE,
        atol=0.0, mutation=(0.5, 1.0), recombination=RECOMBINATION, init=start_design(prob),
        polish=False, strategy=strategy,
    ) for r in range(restarts)]  # fmt: skip
    result = min(results, key=lambda r: r.fun)  # the first of equals
    x, polished = polish(prob, result.x, population_cost)
    best = _fit_at(prob, x if polished < result.fun else result.x, result.nit, evaluations)
    return replace(best, population=members[0], searches=tuple(float(r.fun) for r in results))


def check_restarts(restarts: int) -> int:
    """``restarts``, a whole number from 1 to :data:`MAX_RESTARTS`.

    Raises
    ------
    ConfigError
        Keyed ``--restarts``: anything else.
    """
    if isinstance(restarts, bool) or not isinstance(restarts, int) \
            or not 1 <= restarts <= MAX_RESTARTS:  # fmt: skip
        raise ConfigError("--restarts", f"{restarts!r} is not a whole number from 1 to "
                          f"{MAX_RESTARTS}")  # fmt: skip
    return restarts


def fitted_sensors(prob: Problem, result: Fit) -> dict[str, float]:
    """The sensor parameters ``result`` fitted, by name [their units] (none fitted: ``{}``)."""
    return {n: v for n, v in result.values.items() if n in prob.config.sensors.names}


def generation_size(prob: Problem, population: int = POPULATION) -> int:
    """The candidates of each of :func:`fit`'s generations, as scipy builds its population:
    ``population`` a parameter (at least 5), rounded up to a power of two for Sobol' points
    (:func:`start_design`: the paper model's 7 parameters make 128, not 105)."""
    size = max(5, population * max(1, len(prob.names)))
    return 1 << (size - 1).bit_length() if start_design(prob) == "sobol" else size


def budget(prob: Problem, *, generations: int | None = None,
           population: int = POPULATION, restarts: int = 1) -> int:  # fmt: skip
    """The most candidates :func:`fit` evaluates (and reports to its ``progress``): each of
    its ``restarts`` searches' first population and one a generation (:func:`generation_size`),
    and the polish's :data:`POLISH_EVALUATIONS` ensembles of ``2 d + 1``; fewer where a search
    stops early (:data:`TOLERANCE`) or the polish converges."""
    generations = GENERATIONS if generations is None else generations
    polish_size = 2 * len(prob.names) + 1
    return restarts * generation_size(prob, population) * (generations + 1) \
        + POLISH_EVALUATIONS * polish_size  # fmt: skip


def start_design(prob: Problem) -> str:
    """The search's first population: scrambled Halton points, ``population`` candidates a
    parameter exactly (the same budget rule for every model of a comparison); the paper's
    model keeps 0.6.0's Sobol' points, whose count scipy rounds up to a power of two (128 for
    its 7 parameters, 18 a parameter), so that its fits are reproduced bit for bit."""
    return "sobol" if prob.config.model.paper else "halton"


#: The polish's central-difference step in search coordinates (a relative 1e-5 for the scale
#: parameters), its iterations at most, and its evaluations (each an ensemble of ``2 d + 1``
#: candidates) at most, a hard bound, so that a fit's candidates are bounded (:func:`budget`):
#: L-BFGS-B's line search may take several a step (the rig's fits take 21 to 70).
POLISH_STEP = 1e-5
POLISH_ITERATIONS = 200
POLISH_EVALUATIONS = 400


class _Spent(Exception):
    """The polish has made its :data:`POLISH_EVALUATIONS`."""


def polish(
    prob: Problem, x0: np.ndarray, population_cost: Callable[[np.ndarray], np.ndarray]
) -> tuple[np.ndarray, float]:
    """Local refinement of ``x0`` by L-BFGS-B within the search bounds: the cost and its
    central-difference gradient come from one ensemble of ``2 d + 1`` candidates, of which it
    evaluates :data:`POLISH_EVALUATIONS` at most (then the best point it evaluated is its
    result).

    Returns
    -------
    (x, cost)
    """
    from scipy.optimize import minimize  # noqa: PLC0415

    lo, hi = np.array(prob.search_bounds).T
    d = len(x0)
    steps = POLISH_STEP * np.maximum(1.0, np.abs(x0))
    made, best = 0, (np.asarray(x0, float), math.inf)

    def value_and_gradient(x: np.ndarray) -> tuple[float, np.ndarray]:
        nonlocal made, best
        if made >= POLISH_EVALUATIONS:
            raise _Spent
        made += 1
        points = np.tile(x, (2 * d + 1, 1))
        points[1 : d + 1] += np.diag(steps)
        points[d + 1 :] -= np.diag(steps)
        points = np.clip(points, lo, hi)
        values = population_cost(points.T)
        if values[0] < best[1]:
            best = (points[0].copy(), float(values[0]))
        span = points[1 : d + 1].diagonal() - points[d + 1 :].diagonal()
        gradient = (values[1 : d + 1] - values[d + 1 :]) / np.where(span > 0, span, 1.0)
        return float(values[0]), np.where(np.isfinite(gradient) & (values[0] < 1e30),
                                          gradient, 0.0)  # fmt: skip

    try:
        result = minimize(value_and_gradient, x0, jac=True, method="L-BFGS-B",
                          bounds=list(zip(lo, hi, strict=True)),
                          options={"maxiter": POLISH_ITERATIONS})  # fmt: skip
    except _Spent:
        return best
    return result.x, float(result.fun)


def _fit_at(prob: Problem, x: np.ndarray, generations: int, evaluations: int) -> Fit:
    w, T = simulate(prob, x[None])
    terms = cost_terms(prob, w, T)
    values = {n: float(_from_search(n, x[j])) for j, n in enumerate(prob.names)}
    return Fit(x=np.asarray(x, float), values=values, cost=float(terms.total[0]), terms=terms,
               generations=int(generations), evaluations=int(evaluations))  # fmt: skip


def coulomb(prob: Problem, *, seed: int = 0, progress: Callable[[int], None] | None = None,
            generations: int | None = None, population: int = POPULATION) -> Fit:
    """The best constant-friction model, the law's own (Coulomb only: ``T_sb1 = T_cb1``, so no
    decay; a law without a static torque at its :attr:`~drillmc.laws.base.Law.constant`
    values), by the same cost and search over :func:`coulomb_names`: the yardstick a decaying
    friction law has to beat (``generations``, ``population``: :func:`fit`'s; ``None``: half
    of :data:`GENERATIONS`; the docs' figures take fewer)."""
    generations = GENERATIONS // 2 if generations is None else generations
    flat = _coulomb_problem(prob)
    if not flat.names:  # nothing of the fit is left to vary (``--fit a_2``): the member as it is
        if progress is not None:
            progress(1)
        return _fit_at(flat, np.empty(0), 0, 1)
    return fit(flat, seed=seed, generations=generations, population=population,
               progress=progress)


def coulomb_budget(prob: Problem, *, generations: int | None = None,
                   population: int = POPULATION) -> int:  # fmt: skip
    """The most candidates :func:`coulomb` evaluates (:func:`budget` of its search; ``None``:
    half of :data:`GENERATIONS`), 1 where it has nothing to vary."""
    generations = GENERATIONS // 2 if generations is None else generations
    flat = _coulomb_problem(prob)
    return budget(flat, generations=generations, population=population) if flat.names else 1


def _coulomb_problem(prob: Problem) -> Problem:
    """:func:`coulomb`'s problem: the law's constant-friction member over
    :func:`coulomb_names`, within the fit's bounds (the defaults for a name it does not fit)."""
    model = prob.config.model
    names = coulomb_names(prob)
    limits = dict(zip(prob.names, prob.bounds, strict=True))
    defaults = BOUNDS if model.paper else default_bounds(model, prob.config)
    return replace(prob, names=names, bounds=tuple(limits[n] if n in limits else defaults[n]
                                                       for n in names),
                   coulomb_only=True)  # fmt: skip


def coulomb_names(prob: Problem) -> tuple[str, ...]:
    """The parameters :func:`coulomb` fits: the fit's, less the static torque (``T_sb1``
    follows ``T_cb1``, which is fitted), the law's :attr:`~drillmc.laws.base.Law.constant` ones
    and those :attr:`~drillmc.laws.base.Law.idle` there."""
    law, index = prob.config.model.law, prob.config.model.index
    dropped = ("T_sb1", *law.idle, *(name for name, _ in law.constant))
    names = tuple(n for n in prob.names if n not in dropped)
    return names + (("T_cb1",) if "T_sb1" in index and "T_cb1" not in names else ())


def fitted_config(prob: Problem, result: Fit) -> Config:
    """The configuration of the fitted model: every parameter a plain number, the initial
    twist the fit's, driven by the record (``drillmc run`` accepts its TOML)."""
    P = parameter_rows(prob, result.x[None])[0]
    model = prob.config.model
    sensors = fitted_sensors(prob, result)
    if not model.paper:  # the chain's whole state at the break-away
        raw = prob.config.to_dict()
        raw["parameters"] = {n: float(P[j]) for j, n in enumerate(model.names)}
        if sensors:
            raw["sensors"] |= sensors
        state = chain_state(prob, P[None])[0]
        raw.setdefault("drive", {})["initial_state"] = [float(v) for v in state]
        return config_from_dict(raw, drive_values=prob.config.drive_values)
    values = {n: float(P[PARAMETER_INDEX[n]]) for n in PARAMETER_NAMES}
    parameters = {n: values[n] for n in PARAMETER_NAMES}
    raw = prob.config.to_dict()
    raw["parameters"] = parameters
    if sensors:
        raw["sensors"] |= sensors
    raw.setdefault("drive", {})["initial_twist"] = float(initial_twist(prob, P[None])[0])
    return config_from_dict(raw, drive_values=prob.config.drive_values)


# --------------------------------------------------------------------------------------------
# The posterior


@dataclass(frozen=True)
class Noise:
    """The likelihood's noise model. The cost's residuals (:func:`residuals`), weighted as in
    the cost, are independent and Gaussian with one variance, the best fit's cost ``J_best``;
    their number is the count of independent ones, ``n``: the low-passed bit speed's taken
    every :data:`LIKELIHOOD_SPACING` (the filter's Nyquist interval) and the cycle's bins. So
    ``log L = -n J / (2 J_best)``, whose mode is the fit."""

    variance: float
    """``J_best``, dimensionless (the residuals are in units of the measured signals' standard
    deviations)."""
    n: int
    """Independent residuals."""
    speed: float
    """The best fit's root-mean-square residual of the low-passed bit speed [rad/s]: the noise
    the predictive envelope adds to each draw (:func:`predictive`)."""


def residual_count(prob: Problem) -> int:
    """The likelihood's number of independent residuals over ``prob``'s window, :class:`Noise`'s
    ``n``: the low-passed bit speed's every :data:`LIKELIHOOD_SPACING` and the cycle's bins the
    record visits."""
    every = max(1, round(LIKELIHOOD_SPACING / prob.data.dt))
    return len(range(0, int(prob.in_window.sum()), every)) + int(np.isfinite(prob.cycle).sum())


def noise(prob: Problem, best: Fit) -> Noise:
    """The :class:`Noise` at ``best``."""
    return Noise(best.cost, residual_count(prob),
                 float(np.sqrt(best.terms.speed[0]) * np.std(prob.speed)))  # fmt: skip


def log_probability(prob: Problem, X: np.ndarray, sigma: Noise) -> np.ndarray:
    """The log posterior (up to a constant) of candidates ``X`` (search coordinates): the
    likelihood of :class:`Noise` under a prior uniform in the search coordinates within the
    bounds (log-uniform for the scale parameters), ``T_sb1 >= T_cb1``, and the steps accurate
    (:func:`accurate`); ``-inf`` outside."""
    X = np.atleast_2d(X)
    lo, hi = np.array(prob.search_bounds).T
    inside = np.all((X >= lo) & (X <= hi), axis=1)
    out = np.full(len(X), -np.inf)
    if inside.any():
        J = cost(prob, X[inside])  # inf where T_sb1 < T_cb1 or inaccurate
        out[inside] = np.where(np.isfinite(J), -0.5 * sigma.n * J / sigma.variance, -np.inf)
    return out


@dataclass(frozen=True)
class Posterior:
    """Draws from the posterior (burn-in dropped, thinned)."""

    samples: np.ndarray
    """``(draws, len(names))`` in the parameters' units."""
    log_probability: np.ndarray
    """``(draws,)``."""
    acceptance: float
    """The walkers' mean acceptance fraction."""
    noise: Noise
    walkers: int
    steps: int
    thin: int


def sample_posterior(
    prob: Problem,
    best: Fit,
    *,
    seed: int = 0,
    steps: int = STEPS,
    thin: int = THIN,
    progress: bool = False,
) -> Posterior:
    """The posterior by ``emcee``'s affine-invariant ensemble sampler, its walkers started in
    a small ball about ``best``; each move's walker set is one ensemble (``vectorize=True``).
    The first third of the ``steps`` are burn-in; every ``thin``-th step after it is kept.
    ``progress`` shows emcee's own progress bar (tqdm)."""
    burn_in = steps // 3
    moves = random_state(seed)
    import emcee  # noqa: PLC0415

    sigma = noise(prob, best)
    ndim = len(prob.names)
    walkers = max(WALKERS, 2 * ndim + 2)
    rng = np.random.default_rng(seed)
    lo, hi = np.array(prob.search_bounds).T
    spread = 1e-3 * (hi - lo)
    start_x = np.clip(best.x + spread * rng.standard_normal((walkers, ndim)), lo, hi)
    start_x[0] = best.x
    for _ in range(20):  # a ball about the fit, every walker where the posterior is positive
        lost = ~np.isfinite(log_probability(prob, start_x, sigma))
        if not lost.any():
            break
        spread = 0.5 * spread
        start_x[lost] = np.clip(best.x + spread * rng.standard_normal((lost.sum(), ndim)), lo,
                                hi)  # fmt: skip
    sampler = emcee.EnsembleSampler(walkers, ndim, lambda X: log_probability(prob, X, sigma),
                                    vectorize=True)  # fmt: skip
    sampler.random_state = moves.get_state()  # reproducible moves
    sampler.run_mcmc(start_x, steps, progress=progress)
    chain = sampler.get_chain(discard=burn_in, thin=thin, flat=True)
    logp = sampler.get_log_prob(discard=burn_in, thin=thin, flat=True)
    values = np.column_stack([_from_search(n, chain[:, j]) for j, n in enumerate(prob.names)])
    return Posterior(samples=values, log_probability=logp,
                     acceptance=float(np.mean(sampler.acceptance_fraction)), noise=sigma,
                     walkers=walkers, steps=steps, thin=thin)  # fmt: skip


def predictive(prob: Problem, post: Posterior, *, seed: int = 0) -> np.ndarray:
    """The posterior predictive envelope of the low-passed bit speed over the window:
    :data:`PREDICTIVE_LEVELS` quantiles over :data:`PREDICTIVE_DRAWS` posterior draws, each
    with the likelihood's noise added, ``(2, window samples)`` [rad/s]."""
    rng = np.random.default_rng(check_seed("--seed", seed))
    pick = rng.choice(len(post.samples), size=min(PREDICTIVE_DRAWS, len(post.samples)),
                      replace=False)  # fmt: skip
    X = np.column_stack([_to_search(n, post.samples[pick, j]) for j, n in enumerate(prob.names)])
    w, _ = simulate(prob, X)
    wf = low_pass(w, prob.data.dt)[:, prob.in_window]
    wf = wf + post.noise.speed * rng.standard_normal(wf.shape)
    return np.quantile(wf, PREDICTIVE_LEVELS, axis=0)


def quality(prob: Problem, best: Fit) -> dict[str, float]:
    """The rig's figures of merit, measured and fitted by one rule
    (:func:`drillmc.measurement.statistics` over the window)."""
    w, _ = simulate(prob, best.x[None])
    wf = low_pass(w[0], prob.data.dt)[prob.in_window]
    fitted = statistics(wf, prob.data.dt, filtered=True)
    measured = statistics(prob.speed, prob.data.dt, filtered=True)
    out = {}
    for name in ("stuck_fraction", "stick_slip_period", "peak_speed"):
        out[f"measured_{name}"] = float(getattr(measured, name))
        out[f"fitted_{name}"] = float(getattr(fitted, name))
    return out


# --------------------------------------------------------------------------------------------
# The fit file

#: A fit file's bytes beyond its datasets (attributes, HDF5's own) [bytes]: a generous bound.
FIT_OVERHEAD = 1 << 20


def check_fit_output(path: str | Path, *, force: bool) -> None:
    """Refuse, before any work, a ``FIT.h5`` that could not be written, by the checks ``drillmc
    run`` makes of its output (:func:`drillmc.store.lifecycle.check_writable`): an existing
    path without ``force``, anything but a regular file or a symbolic link even with it (a
    directory, a FIFO), a directory that is missing or not writable (a read-only mount); and
    the same of its ``.partial``.

    Raises
    ------
    StoreError
        One line: which path and why.
    """
    from .store.lifecycle import check_writable  # noqa: PLC0415

    path = Path(path)
    check_writable(path, force=force)
    check_writable(path.with_name(path.name + ".partial"), force=True)


def check_fit_space(
    path: str | Path,
    prob: Problem,
    *,
    posterior_steps: int | None = None,
    validation: Problem | None = None,
) -> None:
    """Refuse, before any fitting, a fit whose file would not fit the free space
    (:func:`drillmc.store.lifecycle.check_space`): eleven float64 signals over the window, the
    posterior's draws (``posterior_steps``: with ``--posterior``), a ``validation``'s signals
    and :data:`FIT_OVERHEAD`.

    Raises
    ------
    StoreError
        The disk has less free space than that.
    """
    from .store.lifecycle import check_space as check_free  # noqa: PLC0415

    needed = 11 * 8 * int(prob.in_window.sum()) + FIT_OVERHEAD
    if validation is not None:  # its nine signals over its window
        needed += 9 * 8 * int(validation.in_window.sum())
    if posterior_steps is not None:
        walkers = max(WALKERS, 2 * len(prob.names) + 2)
        draws = walkers * len(range(posterior_steps // 3, posterior_steps, THIN))
        needed += draws * (len(prob.names) + 2) * 8
    check_free(Path(path), needed)


def measured_torque(prob: Problem) -> str:
    """What the rig's torque is read as, in the model's terms (a fit file's words): the
    sensors' reading, through their instrument."""
    sensors = prob.config.sensors
    if sensors.torque.signal == "friction_torque":
        quantity = "the torque on the bit, T_fb = T_s - c_b*w - J_b*dw/dt"
    else:
        formula = "c*(Omega - w) + k*phi" if prob.config.model.paper else \
            "c_N*(w_(N-1) - w_N) + k_N*phi_N"  # fmt: skip
        quantity = f"the shaft's just above the bit, {formula}"
    if sensors.instrument.parameters:
        quantity += f", through {sensors.instrument.title} ({sensors.instrument.equation})"
    return quantity


def window_variables(prob: Problem, out: Signals, prefix: str = "") -> dict:
    """A fit file's ``/data`` and ``/fit`` datasets (:class:`drillmc.sidecar.Variable`) over
    ``prob``'s window: the record, and the best fit's signals ``out`` (:func:`signals`, one
    row); under ``PREFIX/data``, ``PREFIX/fit`` with a ``prefix`` (``"validate/"``)."""
    from .sidecar import Variable  # noqa: PLC0415

    keep = prob.in_window
    time = prob.data.time[keep]
    data, fit = f"{prefix}data", f"{prefix}fit"
    return {
        f"{data}/time": Variable((f"{data}/time",), time, "s", "time of the record"),
        f"{data}/bit_speed": Variable((f"{data}/time",), prob.data.bit_speed[keep], "rad/s",
                                      "measured bit speed"),
        f"{data}/torque_on_bit": Variable((f"{data}/time",), prob.data.torque_on_bit[keep],
                                          "N m", "measured torque"),
        f"{data}/top_speed": Variable((f"{data}/time",), prob.data.top_speed[keep], "rad/s",
                                      "measured top-drive speed"),
        f"{fit}/time": Variable((f"{fit}/time",), time, "s", "time of the record"),
        f"{fit}/bit_speed": Variable((f"{fit}/time",), out.speed_reading[0, keep], "rad/s",
                                     "fitted bit speed as the speed channel reports it"),
        f"{fit}/torque_on_bit": Variable((f"{fit}/time",), out.torque_reading[0, keep], "N m",
                                         "fitted torque as the torque channel reports it: "
                                         f"{measured_torque(prob)}"),
        f"{fit}/friction_torque": Variable((f"{fit}/time",), out.friction_torque[0, keep],
                                           "N m", "fitted friction torque at the bit T_fb"),
        f"{fit}/string_torque": Variable((f"{fit}/time",), out.string_torque[0, keep],
                                         "N m", "fitted torque in the shaft just above the bit"),
    }  # fmt: skip


def write_fit(
    path: str | Path,
    prob: Problem,
    best: Fit,
    baseline: Fit,
    data_path: str | Path,
    *,
    posterior: Posterior | None = None,
    envelope: np.ndarray | None = None,
    seed: int = 0,
    replace: bool = True,
    validation: Validation | None = None,
) -> Path:
    """Write ``FIT.h5`` whole, crash-safely (:func:`drillmc.sidecar.write_sidecar`).

    Layout (SI units; ``/data`` and ``/fit`` on the record's time grid over the window)::

        /data/time, /data/bit_speed, /data/torque_on_bit, /data/top_speed   the measurement
        /fit/time, /fit/bit_speed, /fit/torque_on_bit                        the best fit
        /best/<name>                       each fitted parameter's best value (a scalar)
        /posterior/draw                    (with --posterior) the draws' index
        /posterior/<name>, /posterior/log_probability
        /predictive/bit_speed_low, _high   the 99 % posterior predictive envelope of the
                                           low-passed bit speed (on /fit/time)

    ``replace`` false refuses an existing ``path`` (checked again under the writer's lock).
    ``validation`` (a :class:`drillmc.validation.Validation`) adds ``/validate/data/*``,
    ``/validate/fit/*`` and its ``validate_*`` attributes.

    Root attributes: ``config`` (the fitted configuration as TOML, as run files hold it),
    ``cost`` and its terms, ``cost_coulomb`` (the best constant-friction model's), the window,
    the run's start, the figures of merit (:func:`quality`), the noise model, ``source`` (the
    record's file name), ``source_path`` and ``source_digest`` (its SHA-256).
    """
    from .sidecar import Variable, write_sidecar  # noqa: PLC0415

    specs = {p.name: p for p in (*prob.config.model.parameters, *prob.config.sensors.parameters)}
    PARAMETER_UNITS = {n: p.units for n, p in specs.items()}  # noqa: N806
    PARAMETER_LONG_NAMES = {n: p.long_name for n, p in specs.items()}  # noqa: N806
    measured = measured_torque(prob)
    variables = window_variables(prob, signals(prob, best.x[None]))
    if validation is not None:  # /validate/data, /validate/fit: laid out as /data and /fit
        variables |= validation.variables()
    for name, value in best.values.items():
        long_name = f"best fit of {PARAMETER_LONG_NAMES[name]}"
        variables[f"best/{name}"] = Variable((), np.float64(value), PARAMETER_UNITS[name],
                                             long_name)  # fmt: skip
    attrs: dict = {
        "title": "drillmc calibration against a measured record",
        "config": fitted_config(prob, best).to_toml(),
        "fitted": ",".join(prob.names),
        "cost": best.cost,
        "cost_speed": float(best.terms.speed[0]),
        "cost_cycle": float(best.terms.cycle[0]),
        "cost_coulomb": baseline.cost,
        "coulomb_values": ",".join(f"{n}={v:.6g}" for n, v in baseline.values.items()),
        "cost_weights": describe_weights(),
        "cost_rest": float(best.terms.rest[0]),
        "cost_hold": float(best.terms.hold[0]),
        "filter": "4th-order Butterworth low-pass at 10 Hz, forward and backward",
        "measured_torque": measured,
        "sensors": prob.config.sensors.describe(
            fitted_sensors(prob, best)),
        "window": np.array(prob.window),
        "start": float(prob.data.time[0]),
        "generations": best.generations,
        "evaluations": best.evaluations,
        "population": best.population,
        "restarts": len(best.searches) or 1,
        "search_costs": np.array(best.searches or (best.cost,), float),
        "start_design": start_design(prob),
        "seed": seed,
        "source_path": prob.data.path or str(Path(data_path).resolve()),
        "residuals_n": residual_count(prob),
        **quality(prob, best),
    }
    if validation is not None:
        attrs |= validation.attrs()
    if posterior is not None:
        n = len(posterior.samples)
        variables["posterior/draw"] = Variable(("posterior/draw",), np.arange(n), "1",
                                               "posterior draw")  # fmt: skip
        for j, name in enumerate(prob.names):
            variables[f"posterior/{name}"] = Variable(
                ("posterior/draw",), posterior.samples[:, j], PARAMETER_UNITS[name],
                f"posterior draw of {PARAMETER_LONG_NAMES[name]}")  # fmt: skip
        variables["posterior/log_probability"] = Variable(
            ("posterior/draw",), posterior.log_probability, "1", "log posterior (unnormalised)")
        attrs |= {"noise_variance": posterior.noise.variance, "noise_n": posterior.noise.n,
                  "noise_speed": posterior.noise.speed,
                  "noise_model": "the cost's residuals, weighted as in the cost, independent "
                  "Gaussian of variance noise_variance (the best fit's cost): log L = "
                  "-noise_n * J / (2 noise_variance); noise_n independent residuals, the "
                  f"low-passed bit speed's every {LIKELIHOOD_SPACING} s and the cycle's bins",
                  "walkers": posterior.walkers, "steps": posterior.steps,
                  "burn_in": posterior.steps // 3, "thin": posterior.thin,
                  "acceptance": posterior.acceptance}  # fmt: skip
    if envelope is not None:
        for level, row in zip(("low", "high"), envelope, strict=True):
            variables[f"predictive/bit_speed_{level}"] = Variable(
                ("fit/time",), row, "rad/s",
                f"posterior predictive {PREDICTIVE_LEVELS[level == 'high']} quantile of the "
                "low-passed bit speed")  # fmt: skip
    # the digest of the bytes the fit was made from (read once), not of the file as it is now
    digest = prob.data.digest or sha256(data_path)
    return write_sidecar(path, "fit", data_path, digest, variables, attrs,
                         replace=replace)  # fmt: skip

"""A calibration's problem: the record's window, the model and its fitted parameters, their
search bounds and coordinates, and the candidates' signals as the record's channels report them
(one ensemble through the kernel), with which candidates the steps integrate accurately.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from ..config import Config, config_from_dict
from ..errors import ConfigError
from ..kernel import advance, blocks, start
from ..measurement import STUCK_BELOW, Measurement, check_filter, low_pass, statistics
from ..merit import hysteresis
from ..schema import PARAMETER_INDEX, SUMMARY_NAMES
from ..sensors import Sensors
from ..sensors import is_log_scale as sensor_log_scale
from ..tops import PRESCRIBED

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


#: The largest ``h * rate`` a candidate may need of RK4: ``h = dt`` against its fastest rate in
#: slip, ``max((c + c_b)/J_b, sqrt(k/J_b))``, and ``h = dt/refine`` against the near-zero growth
#: rate (docs/spec.md section 5; a configuration is refused past it, a candidate costs ``inf``).
STIFF_LIMIT = 0.5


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
        return low_pass(self.data.torque_on_bit, self.data.dt, stick_cutoff(self.data.dt))[
            self.in_window
        ]

    @property
    def search_bounds(self) -> list[tuple[float, float]]:
        """The bounds in search coordinates (the log of a scale parameter)."""
        return [
            _to_search(n, np.array(b)).tolist()
            for n, b in zip(self.names, self.bounds, strict=True)
        ]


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
    key: str = "window",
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
        The setting that gave the window, naming it in the errors (``validate_window``: a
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
            raise ConfigError(
                "names", f"{name!r} cannot be fitted; choose among {', '.join(allowed)}"
            )
    if len(set(names)) != len(names) or not names:
        raise ConfigError("names", "name each parameter once, at least one")
    limits = _search_limits(model, base, sensors, names, bounds)
    t0, t1 = window
    try:
        inside = record.window(t0, t1)  # checks the window against the record
    except ConfigError as exc:
        raise ConfigError(key, exc.message, refers=exc.refers) from None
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
    return Problem(
        data=data,
        window=(float(t0), float(t1)),
        config=config,
        names=names,
        bounds=tuple(limits[n] for n in names),
        in_window=in_window,
        speed=speed,
        torque=torque,
        cycle=hysteresis(speed[None], torque[None], edges, data.dt)[0],
        edges=edges,
    )


def _search_limits(
    model,
    base: Config | None,
    sensors: Sensors,
    names: tuple[str, ...],
    bounds: dict[str, tuple[float, float]] | None,
) -> dict[str, tuple[float, float]]:
    """The search bounds by parameter: the model's defaults (:func:`default_bounds`, the
    paper's :data:`BOUNDS`), the sensors', then ``bounds``; each fitted one checked."""
    chain = model is not None and not model.paper
    limits = (
        (default_bounds(model, base) if chain else dict(BOUNDS))
        | {n: sensors.bounds(n) for n in sensors.names}
        | dict(bounds or {})
    )
    for name, (lo, hi) in limits.items():
        if (chain or name in sensors.names) and name not in names:
            continue  # a chain's, a sensor's other parameters keep their values
        log = _log_scale(name)
        least = "0 < lo" if log else "0 <= lo"
        if not ((0.0 < lo if log else 0.0 <= lo) and lo < hi and math.isfinite(hi)):
            raise ConfigError("bounds", f"{name}: [{lo}, {hi}] is not {least} < hi")
    return limits


def _channel(signal: str, columns: dict[str, str] | None) -> str:
    """A record's channel as a message names it: the signal, and the file's name for it where
    ``columns`` gave one."""
    name = (columns or {}).get(signal)
    return f"{signal} ({name!r})" if name and name != signal else signal


def _check_informative(
    inside: Measurement,
    window: tuple[float, float],
    columns: dict[str, str] | None = None,
    key: str = "window",
) -> None:
    """Refuse a window over which a channel the cost compares, the bit speed or the torque,
    is constant: it carries no information, and the cost divides each term by the measured
    channel's spread over the window (zero: the cost is NaN or huge whatever the candidate).
    A window of fewer than two samples is left to the whole-cycle rule (:func:`_check_cycle`)."""
    t0, t1 = window
    if len(inside.time) < 2:
        return
    for signal, unit, term in (("bit_speed", "rad/s", "speed"), ("torque_on_bit", "N m", "cycle")):
        values = getattr(inside, signal)
        if np.ptp(values) == 0.0:
            raise ConfigError(
                key,
                f"the record's {_channel(signal, columns)} is "
                f"{values[0]:.6g} {unit} throughout [{t0:g}, {t1:g}] s: a "
                "constant channel carries no information, and the cost divides "
                f"its {term} term by the channel's spread (zero here); fit a "
                "window where it varies",
            )


def _check_drive(
    data: Measurement,
    t1: float,
    base: Config | None,
    names: Sequence[str],
    columns: dict[str, str] | None = None,
    key: str = "window",
) -> None:
    """Refuse a run whose drive cannot tell the fitted parameters apart: a top speed that is 0
    throughout the run (nothing drives the string), or a ``field`` law whose weight on bit is 0
    throughout the run (the record's ``wob``, or a ``WOB1`` of 0 not fitted where the record
    has none), whose torque ``WOB a_0 (...)`` is then 0 whatever the law's parameters. A
    constant, non-zero top speed is the paper's own drive and is not refused."""
    span = f"the run [{data.time[0]:g}, {t1:g}] s (from the break-away before the window)"
    if not np.any(data.top_speed):
        raise ConfigError(
            key,
            f"the record's {_channel('top_speed', columns)} is 0 throughout "
            f"{span}: nothing drives the string, so the model's bit only lets go "
            "of its starting twist whatever its parameters; fit a window where "
            "the top drive turns",
        )
    if base is None or base.model.law.layer != ("WOB",):
        return
    law = f"the {base.model.law.name} law's torque is WOB a_0 (...), 0 whatever its parameters"
    if data.wob is not None:
        if not np.any(data.wob):
            raise ConfigError(
                key,
                f"the record's {_channel('wob', columns)} is 0 N throughout "
                f"{span}: {law}, so the cost is the frictionless bit's; fit a "
                "record (or a window) whose weight on bit is measured",
            )
    elif "WOB1" not in names and base.parameters["WOB1"].centre() == 0.0:
        raise ConfigError(
            "base",
            f"parameters.WOB1 is 0 N and the record has no wob "
            f"channel: {law}, so the cost is the frictionless bit's; give WOB1 "
            "a value, fit it ({names}), or name the record's wob ({columns} "
            "wob=NAME)",
            refers=("names", "columns"),
        )


def _check_cycle(speed: np.ndarray, dt: float, t0: float, t1: float, key: str = "window") -> None:
    """Refuse a window whose measured (low-passed) bit speed holds no whole stick-slip cycle:
    fewer than :data:`WINDOW_STICKS` starts of a stuck spell."""
    starts = statistics(speed, dt, filtered=True).n_stick
    if starts < WINDOW_STICKS:
        what = "a fit" if key == "window" else "a validation"
        raise ConfigError(
            key,
            f"[{t0:g}, {t1:g}] s holds {starts} start(s) of a stuck "
            f"spell of the measured bit (10 Hz low-passed, below {STUCK_BELOW} "
            f"rad/s); {what} needs a whole stick-slip cycle, {WINDOW_STICKS} "
            "starts: widen the window",
        )


def _start_time(record: Measurement, t0: float, t1: float, key: str = "window") -> float:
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
        raise ConfigError(
            key,
            f"the bit never breaks away from a stuck spell "
            f"(below {STUCK_BELOW} rad/s) before {t1} s: no state to start "
            "from",
        )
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
        from ..config import load_config  # noqa: PLC0415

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
        "drive": {
            "top_speed": str(drive_file),
            "sha256": digest,
            "start": float(data.time[0]),
            "columns": dict(columns or {}),
            "speed_unit": speed_unit,
            "wob": wob,
        },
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
    return (
        name in LOG_SCALE or (kind in STRING_BOUNDS and number.isdigit()) or sensor_log_scale(name)
    )


def _to_search(name: str, value: np.ndarray) -> np.ndarray:
    return np.log(value) if _log_scale(name) else value


def _from_search(name: str, x: np.ndarray) -> np.ndarray:
    return np.exp(x) if _log_scale(name) else x


def _second_layer(model) -> dict[str, str]:
    """The law's lower-layer parameters by their upper-layer one (``T_cb2`` by ``T_cb1``...):
    one rock layer collapses each onto the other."""
    from ..models.chain import LAYERS  # noqa: PLC0415

    return {LAYERS[q][0].name: LAYERS[q][1].name for q in model.law.layer}


def fittable(model, *, wob: bool = False) -> tuple[str, ...]:
    """The parameters a calibration of ``model`` may fit: the paper's :data:`FITTABLE`; a
    chain's every parameter but the lower layer's (one rock layer), the transition's times,
    the Karnopp band and a prescribed top's speed (the record's); with a measured weight on bit
    (``wob``: the record's drives a ``field`` law) not ``WOB1`` either."""
    if model.paper:
        return FITTABLE
    skip = {
        *_second_layer(model).values(),
        "t1",
        "t2",
        "D_v",
        *(p.name for p in model.top.parameters),
    }
    if wob:
        skip |= set(_second_layer(model))
    return tuple(n for n in model.names if n not in skip)


def default_fit(model) -> tuple[str, ...]:
    """What a fit fits by default (:func:`problem`'s ``names``), what the record identifies:
    the paper's :data:`DEFAULT_FIT`; for a chain the string's ``J``, ``k`` and ``c`` of its
    last two inertias, ``c_b``, the law's parameters and, for a law with a static and a
    Coulomb torque (``karnopp_exp``, ``stribeck``, ``coulomb``), ``T_sb1`` and ``T_cb1``. A
    law scaled by the weight on bit (``field``) fits its ``a_0 .. a_3`` but not ``WOB1``: the
    torque is ``WOB a_0 (...)``, so ``a_0`` and ``WOB1`` are one scale (and a measured WOB is
    the record's)."""
    if model.paper:
        return DEFAULT_FIT
    string = model.string_names
    last = tuple(nm for kind in ("J", "k", "c") for nm in string[kind][-2:])
    upper = tuple(n for n in ("T_sb1", "T_cb1") if n in _second_layer(model))
    return (*last, "c_b", *(p.name for p in model.law.parameters), *upper)


def default_names(base: Config | None) -> tuple[str, ...]:
    """What a fit fits by default (:func:`problem`'s ``names``) of the model ``base``
    (``None``: the paper's): :func:`default_fit` of its model, and every parameter of its
    sensors' instrument (``tau_torque``, ``tau_speed`` of a ``lag``)."""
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
            value = (
                abs(float(base.parameters[spec.name].centre()))
                if base is not None and spec.name in base.parameters
                else 0.0
            )
            low = max(spec.low, 0.0) if math.isfinite(spec.low) else 0.0
            out[spec.name] = (max(value / 10.0, low), value * 10.0) if value > 0.0 else (low, 10.0)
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
    return replace(
        out,
        speed_reading=sensors.report("speed", out.bit_speed, dt, values),
        torque_reading=sensors.report("torque", torque, dt, values),
    )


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
    return Signals(
        outputs["bit_speed"][:, :keep],
        outputs["torque_on_bit"][:, :keep],
        outputs["string_torque"][:, :keep],
    )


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

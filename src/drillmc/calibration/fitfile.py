"""The fit file ``FIT.h5``: its checks before any work (output, free space), what it holds (the
record's and the fit's signals, the figures of merit, the posterior, a validation), written
partial-then-renamed through :mod:`drillmc.sidecar`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from ..files import sha256
from ..measurement import low_pass, statistics
from .definition import Problem, Signals, signals, simulate
from .objective import describe_weights
from .posterior import (
    LIKELIHOOD_SPACING,
    PREDICTIVE_LEVELS,
    THIN,
    WALKERS,
    Posterior,
    residual_count,
)
from .search import Fit, fitted_config, fitted_sensors, start_design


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
    from ..store.lifecycle import check_writable  # noqa: PLC0415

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
    from ..store.lifecycle import check_space as check_free  # noqa: PLC0415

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
        formula = (
            "c*(Omega - w) + k*phi"
            if prob.config.model.paper
            else "c_N*(w_(N-1) - w_N) + k_N*phi_N"
        )
        quantity = f"the shaft's just above the bit, {formula}"
    if sensors.instrument.parameters:
        quantity += f", through {sensors.instrument.title} ({sensors.instrument.equation})"
    return quantity


def window_variables(prob: Problem, out: Signals, prefix: str = "") -> dict:
    """A fit file's ``/data`` and ``/fit`` datasets (:class:`drillmc.sidecar.Variable`) over
    ``prob``'s window: the record, and the best fit's signals ``out`` (:func:`signals`, one
    row); under ``PREFIX/data``, ``PREFIX/fit`` with a ``prefix`` (``"validate/"``)."""
    from ..sidecar import Variable  # noqa: PLC0415

    keep = prob.in_window
    time = prob.data.time[keep]
    data, fit = f"{prefix}data", f"{prefix}fit"
    return {
        f"{data}/time": Variable((f"{data}/time",), time, "s", "time of the record"),
        f"{data}/bit_speed": Variable(
            (f"{data}/time",), prob.data.bit_speed[keep], "rad/s", "measured bit speed"
        ),
        f"{data}/torque_on_bit": Variable(
            (f"{data}/time",), prob.data.torque_on_bit[keep], "N m", "measured torque"
        ),
        f"{data}/top_speed": Variable(
            (f"{data}/time",), prob.data.top_speed[keep], "rad/s", "measured top-drive speed"
        ),
        f"{fit}/time": Variable((f"{fit}/time",), time, "s", "time of the record"),
        f"{fit}/bit_speed": Variable(
            (f"{fit}/time",),
            out.speed_reading[0, keep],
            "rad/s",
            "fitted bit speed as the speed channel reports it",
        ),
        f"{fit}/torque_on_bit": Variable(
            (f"{fit}/time",),
            out.torque_reading[0, keep],
            "N m",
            f"fitted torque as the torque channel reports it: {measured_torque(prob)}",
        ),
        f"{fit}/friction_torque": Variable(
            (f"{fit}/time",),
            out.friction_torque[0, keep],
            "N m",
            "fitted friction torque at the bit T_fb",
        ),
        f"{fit}/string_torque": Variable(
            (f"{fit}/time",),
            out.string_torque[0, keep],
            "N m",
            "fitted torque in the shaft just above the bit",
        ),
    }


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
    from ..sidecar import write_sidecar  # noqa: PLC0415

    variables = window_variables(prob, signals(prob, best.x[None]))
    if validation is not None:  # /validate/data, /validate/fit: laid out as /data and /fit
        variables |= validation.variables()
    variables |= _best_variables(prob, best)
    attrs = _fit_attrs(prob, best, baseline, data_path, seed)
    if validation is not None:
        attrs |= validation.attrs()
    if posterior is not None:
        more, noise = _posterior_entries(prob, posterior)
        variables |= more
        attrs |= noise
    if envelope is not None:
        variables |= _envelope_variables(envelope)
    # the digest of the bytes the fit was made from (read once), not of the file as it is now
    digest = prob.data.digest or sha256(data_path)
    return write_sidecar(path, "fit", data_path, digest, variables, attrs, replace=replace)


def _units_and_names(prob: Problem) -> tuple[dict[str, str], dict[str, str]]:
    """Every fitted parameter's units and long name (the model's and the sensors')."""
    specs = {p.name: p for p in (*prob.config.model.parameters, *prob.config.sensors.parameters)}
    return {n: p.units for n, p in specs.items()}, {n: p.long_name for n, p in specs.items()}


def _best_variables(prob: Problem, best: Fit) -> dict:
    """``/best/<name>``: each fitted parameter's best value, a scalar in its units."""
    from ..sidecar import Variable  # noqa: PLC0415

    units, long_names = _units_and_names(prob)
    return {
        f"best/{name}": Variable(
            (), np.float64(value), units[name], f"best fit of {long_names[name]}"
        )
        for name, value in best.values.items()
    }


def _fit_attrs(prob: Problem, best: Fit, baseline: Fit, data_path: str | Path, seed: int) -> dict:
    """The fit file's root attributes of the fit itself (:func:`write_fit`)."""
    return {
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
        "measured_torque": measured_torque(prob),
        "sensors": prob.config.sensors.describe(fitted_sensors(prob, best)),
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


def _posterior_entries(prob: Problem, posterior: Posterior) -> tuple[dict, dict]:
    """``/posterior/*`` and the noise model's and the sampler's root attributes."""
    from ..sidecar import Variable  # noqa: PLC0415

    units, long_names = _units_and_names(prob)
    n = len(posterior.samples)
    variables = {
        "posterior/draw": Variable(("posterior/draw",), np.arange(n), "1", "posterior draw")
    }
    for j, name in enumerate(prob.names):
        variables[f"posterior/{name}"] = Variable(
            ("posterior/draw",),
            posterior.samples[:, j],
            units[name],
            f"posterior draw of {long_names[name]}",
        )
    variables["posterior/log_probability"] = Variable(
        ("posterior/draw",), posterior.log_probability, "1", "log posterior (unnormalised)"
    )
    attrs = {
        "noise_variance": posterior.noise.variance,
        "noise_n": posterior.noise.n,
        "noise_speed": posterior.noise.speed,
        "noise_model": "the cost's residuals, weighted as in the cost, independent "
        "Gaussian of variance noise_variance (the best fit's cost): log L = "
        "-noise_n * J / (2 noise_variance); noise_n independent residuals, the "
        f"low-passed bit speed's every {LIKELIHOOD_SPACING} s and the cycle's bins",
        "walkers": posterior.walkers,
        "steps": posterior.steps,
        "burn_in": posterior.steps // 3,
        "thin": posterior.thin,
        "acceptance": posterior.acceptance,
    }
    return variables, attrs


def _envelope_variables(envelope: np.ndarray) -> dict:
    """``/predictive/bit_speed_low``, ``_high``: the posterior predictive envelope."""
    from ..sidecar import Variable  # noqa: PLC0415

    return {
        f"predictive/bit_speed_{level}": Variable(
            ("fit/time",),
            row,
            "rad/s",
            f"posterior predictive {PREDICTIVE_LEVELS[level == 'high']} quantile of the "
            "low-passed bit speed",
        )
        for level, row in zip(("low", "high"), envelope, strict=True)
    }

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

from . import definition, fitfile, objective, posterior, search  # noqa: F401
from .definition import (  # noqa: F401
    BOUNDS,
    CYCLE_BINS,
    DEFAULT_FIT,
    FITTABLE,
    LOG_SCALE,
    RK4_REAL_LIMIT,
    STICK_CUTOFF,
    STIFF_LIMIT,
    STRING_BOUNDS,
    W_REST,
    WINDOW_STICKS,
    Problem,
    Signals,
    _from_search,
    _log_scale,
    _run_config,
    _start_time,
    _to_search,
    accurate,
    chain_state,
    default_bounds,
    default_fit,
    default_names,
    fittable,
    initial_twist,
    parameter_rows,
    prescribed_top,
    problem,
    rest,
    sensed,
    sensor_values,
    signals,
    simulate,
    stick_cutoff,
    string_torque,
)
from .fitfile import (  # noqa: F401
    FIT_OVERHEAD,
    Validation,
    check_fit_output,
    check_fit_space,
    measured_torque,
    quality,
    window_variables,
    write_fit,
)
from .objective import (  # noqa: F401
    WEIGHTS,
    WEIGHTS_090,
    Terms,
    cost,
    cost_terms,
    describe_weights,
    read_weights,
    residuals,
)
from .posterior import (  # noqa: F401
    LIKELIHOOD_SPACING,
    PREDICTIVE_DRAWS,
    PREDICTIVE_LEVELS,
    STEPS,
    THIN,
    WALKERS,
    Noise,
    Posterior,
    log_probability,
    noise,
    predictive,
    residual_count,
    sample_posterior,
)
from .search import (  # noqa: F401
    GENERATIONS,
    MAX_RESTARTS,
    POLISH_EVALUATIONS,
    POLISH_ITERATIONS,
    POLISH_STEP,
    POPULATION,
    RECOMBINATION,
    STRATEGY,
    TOLERANCE,
    Fit,
    _fit_at,
    budget,
    check_restarts,
    coulomb,
    coulomb_budget,
    coulomb_names,
    fit,
    fitted_config,
    fitted_sensors,
    generation_size,
    polish,
    random_state,
    restart_state,
    start_design,
)

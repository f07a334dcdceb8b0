"""What both integrators keep of a run and of each sample, apart from the integration itself:
the run's :class:`Numerics`, the sample's record at ``t = 0`` (:func:`start_record`), the
summaries' running extremes and sums on the output grid (:func:`accumulate`), the summaries at
the end (:func:`finish_lane`) and the blanking of a failed sample (:func:`blank_failed`).

The paper model's driver (:mod:`drillmc.kernel.driver`, samples as SIMD lanes) and the chain
driver (:mod:`drillmc.kernel.chain`, one state vector a sample) integrate differently; what they
record does not differ, and lives here once. A summary (:data:`drillmc.schema.SUMMARIES`) is
accumulated by :func:`accumulate` and computed by :func:`finish_lane` from the record rows of
:mod:`drillmc.kernel.layout`; the chain's own (the motor torque's swing) by the chain driver.
The record is a group's ``(rows, lanes)`` array: the paper driver's group of lanes, the chain's
one sample as one lane.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from ._jit import kernel_function
from .layout import (
    DIRECTION,
    FAILED,
    FIRST_STICK_AFTER,
    MAX_ABS_SPEED,
    MAX_SPEED_AFTER,
    MAX_SPEED_BEFORE,
    MAX_TORQUE,
    MAX_TORQUE_AFTER,
    MIN_SPEED_AFTER,
    MIN_SPEED_BEFORE,
    N_STICK,
    N_STICK_AFTER,
    PEAK_SPEED,
    S_INT_T2,
    S_INT_W2,
    S_MAX_TORQUE,
    S_MAX_TORQUE_AFTER,
    S_N_STICK,
    S_NONFINITE,
    S_PEAK_SPEED,
    S_SEVERITY_AFTER,
    S_SEVERITY_BEFORE,
    S_STICK_SLIP_AFTER,
    S_STICK_SLIP_BEFORE,
    S_STICK_SLIP_PERIOD,
    S_STUCK_FRACTION,
    S_STUCK_FRACTION_AFTER,
    S_T_BREAKAWAY,
    STICK_BEFORE,
    STUCK,
    STUCK_TIME,
    STUCK_TIME_AFTER,
    SUM_T2,
    SUM_W2,
    T_BREAKAWAY,
    T_STICK,
)
from .profile import SHAPE_CODES, STEP_AT_CODES

#: Mode changes allowed inside one nominal step before a sample is declared stalled.
MAX_EVENTS_PER_STEP = 64
#: Window lengths [s] for the stick-slip severity: [t1 - 5, t1) and [t_end - 10, t_end].
SEVERITY_WINDOW_BEFORE = 5.0
SEVERITY_WINDOW_AFTER = 10.0


class Numerics(NamedTuple):
    """How a run is integrated and what its outputs hold, for either driver (a numba named
    tuple), built once by :func:`numerics`; the paper model's driver reads the fields up to
    ``drive_mean``, the chain driver every one."""

    shape: int
    """``transition.shape``, a code of :data:`drillmc.kernel.profile.SHAPE_CODES`."""
    step_at: int
    """``transition.step_at``, a code of :data:`drillmc.kernel.profile.STEP_AT_CODES`."""
    dt: float
    """The nominal integration step [s]."""
    steps_per_output: int
    """Nominal steps per output interval: ``output_dt = steps_per_output * dt``."""
    output_dt: float
    """Spacing of the output grid [s]."""
    n_times: int
    """The run's number of output times, ``0`` and ``t_end`` included."""
    t_end: float
    """The last output time, ``(n_times - 1) * output_dt`` [s]."""
    refine: int
    """The step is cut in ``refine`` parts while ``|w| < refine_speed`` ..."""
    refine_speed: float
    """... [rad/s]."""
    vector: bool
    """Take the vectorised fast path, the paper driver's and the chain's (``False``: every step
    through the exact path)."""
    limit: float
    """The largest magnitude the trajectories' dtype holds; a sample beyond it is flagged."""
    measured: bool
    """The reference speed is the measured table (``[drive] top_speed``), not
    ``parameters.Omega`` (a "driven" top is another thing: one with an inertia and a motor)."""
    drive_mean: float
    """The table's mean speed over ``[0, t_end]`` [rad/s], the severity's scale (0 if not
    ``measured``)."""
    n: int = 1
    """A chain's inertias below the top, the bit last (``N``)."""
    n_y: int = 2
    """Rows of a chain's state vector: ``2N`` and the top's own."""
    sticks: bool = True
    """The law has a static torque (stick phases, events)."""
    referenced: bool = True
    """The top follows a reference speed (the severity's scale); else the top's mean speed."""
    top_inertia: bool = False
    """The top is an inertia: its speed is the first of ``speeds``."""
    all_speeds: bool = False
    """Store every inertia's speed."""
    group: int = 64  # kernel.chain.CHAIN_LANES (a test holds them equal)
    """A chain's samples a group of SIMD lanes, the last group's at most (``CHAIN_LANES``, or
    fewer to share them out among the threads: :func:`drillmc.kernel.chain_run.group_size`)."""
    single: bool = False
    """The trajectories are float32, not float64: a driver writes its float32 tuple of outputs
    (:func:`output_tuples`)."""


def numerics(config, dtype: np.dtype | str, *, vector: bool = True) -> Numerics:
    """The :class:`Numerics` of ``config`` (a :class:`drillmc.config.Config`) for trajectories
    of ``dtype``: its transition, step, grid and refinement, its measured drive's mean, its
    model's string and top."""
    return numerics_for(
        config.model,
        dt=config.dt,
        output_dt=config.output_dt,
        t_end=config.t_end,
        shape=config.shape,
        step_at=config.step_at,
        refine=config.refine,
        refine_speed=config.refine_speed,
        drive_mean=config.drive.mean(config.t_end) if config.drive is not None else None,
        all_speeds=config.speeds == "all",
        dtype=dtype,
        vector=vector,
    )


def numerics_for(
    model,
    *,
    dt: float,
    output_dt: float,
    t_end: float,
    shape: str = "step",
    step_at: str = "midpoint",
    refine: int = 16,
    refine_speed: float = 4.0,
    drive_mean: float | None = None,
    all_speeds: bool = False,
    dtype: np.dtype | str = "float64",
    vector: bool = True,
) -> Numerics:
    """The :class:`Numerics` of ``model`` (a :class:`drillmc.models.chain.Chain`) under these
    settings, as :func:`numerics` takes them from a configuration (``dt``, ``output_dt``,
    ``t_end`` [s]; ``refine_speed`` [rad/s]; ``drive_mean``: a measured reference speed's mean
    over the run [rad/s], :meth:`drillmc.config.Drive.mean`, ``None`` for the constant
    ``Omega``)."""
    n_times = round(t_end / output_dt) + 1
    output_dt = float(output_dt)
    return Numerics(
        shape=SHAPE_CODES[shape],
        step_at=STEP_AT_CODES[step_at],
        dt=float(dt),
        steps_per_output=int(round(output_dt / dt)),
        output_dt=output_dt,
        n_times=int(n_times),
        t_end=(n_times - 1) * output_dt,
        refine=int(refine),
        refine_speed=float(refine_speed),
        vector=bool(vector),
        limit=float(np.finfo(dtype).max),
        single=np.dtype(dtype) == np.float32,
        measured=drive_mean is not None,
        drive_mean=float(drive_mean) if drive_mean is not None else 0.0,
        n=model.n,
        n_y=model.n_state,
        sticks=model.law.sticks,
        referenced=model.top.referenced,
        top_inertia=model.top.inertia,
        all_speeds=bool(all_speeds),
    )


def output_tuples(run: Numerics, arrays: tuple[np.ndarray, ...]) -> tuple[tuple, tuple]:
    """``out`` and ``out32`` of a driver's entry for its outputs ``arrays`` (samples first, of
    ``run``'s dtype: float32 if ``run.single``, else float64): the arrays in the tuple of their
    dtype, the other tuple placeholders with no columns. The entry is compiled for the tuples'
    types, the same for both dtypes: a run stored as float32 and a calibration's or an
    in-process integration's float64 share one compile, and each stores into its own."""
    dtype, other = (np.float32, np.float64) if run.single else (np.float64, np.float32)
    if any(a.dtype != dtype for a in arrays):
        raise ValueError(f"the run's outputs are {np.dtype(dtype)}, not "
                         f"{sorted({str(a.dtype) for a in arrays})}")  # fmt: skip
    blank = tuple(np.empty((a.shape[0],) + (0,) * (a.ndim - 1), other) for a in arrays)
    return (blank, tuple(arrays)) if run.single else (tuple(arrays), blank)


def start_record(rec: np.ndarray, bit_speed: np.ndarray, sticks: bool = True) -> None:
    """The record at ``t = 0`` into ``rec`` (its rows on axis 1: ``(groups, rows, lanes)`` or
    ``(samples, rows)``), from each sample's bit speed (``bit_speed``, shaped as ``rec[:, 0]``)
    [rad/s]: a bit at zero speed starts stuck under a law that sticks (and breaks away at once
    if the string pulls harder than static friction holds); one turning, or under a law that
    does not stick, starts in slip, its first break-away at ``t = 0``. The extremes start
    empty, the counts and sums at 0."""
    slipping = (bit_speed != 0.0) | (not sticks)
    rec[:, DIRECTION] = np.where(bit_speed < 0.0, -1.0, 1.0)
    rec[:, STUCK] = np.where(slipping, 0.0, 1.0)
    rec[:, T_BREAKAWAY] = np.where(slipping, 0.0, np.nan)
    rec[:, [PEAK_SPEED, MAX_SPEED_BEFORE, MAX_SPEED_AFTER]] = -np.inf
    rec[:, [MIN_SPEED_BEFORE, MIN_SPEED_AFTER]] = np.inf


@kernel_function
def accumulate(st, w, T, t1, t2, t_k, weight, t2_first, t_end):
    """Every lane's outputs at the output time ``t_k``, its bit speed ``w`` [rad/s] and torque
    on bit ``T`` [N m] (one entry a lane), into the running extremes and trapezoidal sums of
    its record ``st`` (``weight`` 1/2 at the ends of the grid, else 1): the severity windows
    ``[t1 - 5 s, t1)`` and ``[t_end - 10 s, t_end]`` and the torque from ``t2`` on, each lane
    its own ``t1``, ``t2`` (``t2_first`` the group's earliest ``t2``: no window opens before).
    Each window's loop runs only where some lane is in it, so that the loops vectorise; each
    quantity is accumulated by one of the functions below, which :func:`accumulate_one` calls
    for a sample alone."""
    nl = st.shape[1]
    for j in range(nl):
        _everywhere(st, j, w[j], T[j], weight)
    n_early = 0
    for j in range(nl):
        n_early += (t1[j] - SEVERITY_WINDOW_BEFORE <= t_k) & (t_k < t1[j])
    if n_early > 0:  # the window before t1 (each lane its own)
        for j in range(nl):
            _before(st, j, w[j], (t1[j] - SEVERITY_WINDOW_BEFORE <= t_k) & (t_k < t1[j]))
    if t_k >= t2_first:  # the window from t2 (each lane its own)
        for j in range(nl):
            _from_t2(st, j, abs(T[j]), t_k >= t2[j])
    if t_k >= t_end - SEVERITY_WINDOW_AFTER:  # the window before t_end (every lane's)
        for j in range(nl):
            _late(st, j, w[j])


@kernel_function
def accumulate_one(st, w_k, T_k, t1, t2, t_k, weight, t_end):
    """:func:`accumulate` for one sample, the first lane of ``st``: its bit speed ``w_k`` and
    torque on bit ``T_k`` at ``t_k``, its ``t1``, ``t2``."""
    _everywhere(st, 0, w_k, T_k, weight)
    if t1 - SEVERITY_WINDOW_BEFORE <= t_k < t1:
        _before(st, 0, w_k, True)
    if t_k >= t2:
        _from_t2(st, 0, abs(T_k), True)
    if t_k >= t_end - SEVERITY_WINDOW_AFTER:
        _late(st, 0, w_k)


@kernel_function
def _everywhere(st, j, w_k, T_k, weight):
    """Every output time's: the peak speed, the sums of ``w^2`` and ``T^2``, the largest
    ``|w|`` and ``|T|``."""
    st[PEAK_SPEED, j] = max(st[PEAK_SPEED, j], w_k)
    st[SUM_W2, j] += weight * (w_k * w_k)
    st[SUM_T2, j] += weight * (T_k * T_k)
    st[MAX_ABS_SPEED, j] = max(st[MAX_ABS_SPEED, j], abs(w_k))
    st[MAX_TORQUE, j] = max(st[MAX_TORQUE, j], abs(T_k))


@kernel_function
def _before(st, j, w_k, early):
    """The speed's extremes in ``[t1 - 5 s, t1)`` (``early``: ``t_k`` is in it)."""
    hi, lo = st[MAX_SPEED_BEFORE, j], st[MIN_SPEED_BEFORE, j]
    st[MAX_SPEED_BEFORE, j] = max(hi, w_k) if early else hi
    st[MIN_SPEED_BEFORE, j] = min(lo, w_k) if early else lo


@kernel_function
def _from_t2(st, j, T_abs, after):
    """The largest ``|T|`` from ``t2`` on (``after``: ``t_k >= t2``)."""
    largest = st[MAX_TORQUE_AFTER, j]
    st[MAX_TORQUE_AFTER, j] = max(largest, T_abs) if after else largest


@kernel_function
def _late(st, j, w_k):
    """The speed's extremes in ``[t_end - 10 s, t_end]``."""
    st[MAX_SPEED_AFTER, j] = max(st[MAX_SPEED_AFTER, j], w_k)
    st[MIN_SPEED_AFTER, j] = min(st[MIN_SPEED_AFTER, j], w_k)


@kernel_function
def finish_lane(st, j, t_end, output_dt, limit, t2, scale, out):
    """Lane ``j``'s summaries (docs/spec.md section 6) from its record ``st[:, j]`` into the row
    ``out``, the integrals on the grid of spacing ``output_dt`` [s], the severity over
    ``scale`` (twice the top's speed) [rad/s]; ``False`` for a sample that failed (its row NaN
    but the flag ``nonfinite``)."""
    if st[FAILED, j] != 0.0 or not max(st[MAX_ABS_SPEED, j], st[MAX_TORQUE, j]) <= limit:
        # The state left the finite range, or an output the stored dtype's (or the
        # switching stalled): never stored as data.
        for c in range(out.shape[0]):
            out[c] = math.nan
        out[S_NONFINITE] = 1.0
        return False
    stuck_time = st[STUCK_TIME, j]
    stuck_after = st[STUCK_TIME_AFTER, j]
    if st[STUCK, j] != 0.0:
        stuck_time += t_end - st[T_STICK, j]
        stuck_after += max(t_end - max(st[T_STICK, j], t2), 0.0)
    # stick phases begun in [t2, t_end]: the first at FIRST_STICK_AFTER, the last at T_STICK
    n_after = st[N_STICK_AFTER, j]
    out[S_NONFINITE] = 0.0
    out[S_STICK_SLIP_BEFORE] = st[STICK_BEFORE, j]
    out[S_STICK_SLIP_AFTER] = 1.0 if n_after > 0.0 else 0.0
    out[S_N_STICK] = st[N_STICK, j]
    out[S_STUCK_FRACTION] = stuck_time / t_end
    out[S_PEAK_SPEED] = st[PEAK_SPEED, j]
    out[S_SEVERITY_BEFORE] = _severity(st[MAX_SPEED_BEFORE, j], st[MIN_SPEED_BEFORE, j], scale)
    out[S_SEVERITY_AFTER] = _severity(st[MAX_SPEED_AFTER, j], st[MIN_SPEED_AFTER, j], scale)
    out[S_INT_W2] = output_dt * st[SUM_W2, j]
    out[S_INT_T2] = output_dt * st[SUM_T2, j]
    # never broken away: the first break-away lies beyond the run (stuck_fraction is 1)
    out[S_T_BREAKAWAY] = t_end if math.isnan(st[T_BREAKAWAY, j]) else st[T_BREAKAWAY, j]
    span = st[T_STICK, j] - st[FIRST_STICK_AFTER, j]  # from the first start to the last
    out[S_STICK_SLIP_PERIOD] = span / (n_after - 1.0) if n_after >= 2.0 else 0.0
    out[S_STUCK_FRACTION_AFTER] = stuck_after / (t_end - t2) if t_end > t2 else 0.0
    out[S_MAX_TORQUE_AFTER] = st[MAX_TORQUE_AFTER, j]
    out[S_MAX_TORQUE] = st[MAX_TORQUE, j]
    return True


@kernel_function
def _severity(w_max, w_min, scale):
    """``(max w - min w) / (2 |Omega|)`` (a measured drive: its mean over the run); 0 for a
    window with no output time or ``Omega = 0``."""
    if w_max < w_min or scale <= 0.0:
        return 0.0
    return (w_max - w_min) / scale


def blank_failed(summary: np.ndarray, outputs: Mapping[str, np.ndarray], width: int) -> None:
    """A sample whose summary flags it non-finite (:func:`finish_lane`) is NaN in the first
    ``width`` output times of every output, the run's last window (a run redoes its block in one
    window to blank it throughout)."""
    failed = np.flatnonzero(summary[:, S_NONFINITE] == 1.0)
    if failed.size:
        for array in outputs.values():
            array[failed, ..., :width] = np.nan

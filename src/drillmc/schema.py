"""Every name drillmc stores, once: the model's parameters, the per-sample summaries, the
trajectories and the post-processing's variables, in order, with units, long names and dtypes.

Numba-free and import-free (the standard library only), at the bottom of the package: the
kernel derives its parameter rows and summary columns from it (checked when the kernel is
imported), and the store, the analyses, the figures and ``drillmc info`` read it. Adding a
summary is one entry in :data:`SUMMARIES` (its name, units and, in its long name, how it
accumulates), its column named once in :mod:`drillmc.kernel.layout`, and its computation in
:mod:`drillmc.kernel.bookkeeping`, the one place for both kernels.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Field:
    """One named quantity: its UDUNITS units, long name and stored dtype; a trajectory's
    dimensions between ``sample`` and ``time`` (``("inertia",)`` for one per inertia)."""

    name: str
    units: str
    long_name: str
    dtype: str = "float64"
    dims: tuple[str, ...] = ()


#: The model's parameters, in the order of the parameter matrix's columns (docs/spec.md section 4).
PARAMETERS: tuple[Field, ...] = (
    Field("J_b", "kg m2", "bottom-hole assembly inertia"),
    Field("c", "N m s/rad", "drill-pipe torsional damping"),
    Field("c_b", "N m s/rad", "drilling-mud viscous damping at the bit"),
    Field("k", "N m/rad", "drill-pipe torsional stiffness"),
    Field("D_v", "rad/s", "Karnopp zero-velocity band"),
    Field("gamma_b", "s/rad", "decay rate of the slip torque with bit speed"),
    Field("Omega", "rad/s", "top-drive speed"),
    Field("T_cb1", "N m", "Coulomb friction torque, upper layer"),
    Field("T_cb2", "N m", "Coulomb friction torque, lower layer"),
    Field("T_sb1", "N m", "static friction torque, upper layer"),
    Field("T_sb2", "N m", "static friction torque, lower layer"),
    Field("t1", "s", "start of the rock transition"),
    Field("t2", "s", "end of the rock transition"),
)

#: Per-sample summaries (docs/spec.md section 6), in the order of the kernel's summary columns.
SUMMARIES: tuple[Field, ...] = (
    Field("nonfinite", "1", "1 if the state left the finite range (sample excluded)", "int8"),
    Field("stick_slip_before", "1", "1 if a stick phase begins in (t_breakaway, t1)", "int8"),
    Field("stick_slip_after", "1", "1 if a stick phase begins in [t2, t_end]", "int8"),
    Field("n_stick", "1", "number of stick phases after the first break-away", "int32"),
    Field("stuck_fraction", "1", "fraction of [0, t_end] spent stuck"),
    Field("peak_speed", "rad/s", "largest bit speed on the output grid"),
    Field(
        "severity_before",
        "1",
        "stick-slip severity (max w - min w)/(2 Omega) over "
        "[t1 - 5 s, t1); 0 if the run ends before that window",
    ),
    Field(
        "severity_after",
        "1",
        "stick-slip severity (max w - min w)/(2 Omega) over [t_end - 10 s, t_end]",
    ),
    Field("int_w2", "rad2/s", "integral of w^2 over [0, t_end], trapezoidal"),
    Field("int_T2", "N2 m2 s", "integral of T_fb^2 over [0, t_end], trapezoidal"),
    Field("t_breakaway", "s", "first break-away; t_end if the bit never breaks away"),
    Field(
        "stick_slip_period",
        "s",
        "mean time between the starts of consecutive stick phases "
        "that begin in [t2, t_end]; 0 if fewer than two begin there",
    ),
    Field("stuck_fraction_after", "1", "fraction of [t2, t_end] spent stuck; 0 if t2 >= t_end"),
    Field(
        "max_torque_after",
        "N m",
        "largest |torque on bit| on the output grid in [t2, t_end]; "
        "0 if no output time lies there",
    ),
    Field("max_torque", "N m", "largest |torque on bit| on the output grid"),
)

#: The stored trajectories, ``(sample, time)``; their dtype is ``output.dtype``.
TRAJECTORIES: tuple[Field, ...] = (
    Field("bit_speed", "rad/s", "bit speed"),
    Field("torque_on_bit", "N m", "torque on bit"),
)


@dataclass(frozen=True)
class Dataset:
    """A dataset of an analysis file, declared: its dimensions by name, units and long name
    (:class:`drillmc.sidecar.Variable` holds its data as written)."""

    name: str
    dims: tuple[str, ...]
    units: str
    long_name: str


#: The post-processing's variables (``OUT.post.h5``), coordinates first.
POST: tuple[Dataset, ...] = (
    Dataset("time", ("time",), "s", "time"),
    Dataset("level", ("level",), "percent", "envelope level"),
    Dataset("window", ("window",), "1", "stick-slip window: before t1, after t2"),
    Dataset("n", ("n",), "1", "number of samples in the mean"),
    Dataset("dist_level", ("dist_level",), "percent", "level of the per-sample distributions"),
    Dataset("bit_speed_quantiles", ("level", "time"), "rad/s", "bit speed quantile over samples"),
    Dataset("bit_speed_mean", ("time",), "rad/s", "bit speed, mean over samples"),
    Dataset("bit_speed_std", ("time",), "rad/s", "bit speed, standard deviation over samples"),
    Dataset(
        "torque_on_bit_quantiles", ("level", "time"), "N m", "torque on bit quantile over samples"
    ),
    Dataset("torque_on_bit_mean", ("time",), "N m", "torque on bit, mean over samples"),
    Dataset(
        "torque_on_bit_std", ("time",), "N m", "torque on bit, standard deviation over samples"
    ),
    Dataset("stuck_probability", ("time",), "1", "fraction of samples stuck (bit speed 0)"),
    Dataset(
        "convergence_bit_speed", ("n",), "rad s-1/2", "mean-square convergence of the bit speed"
    ),
    Dataset(
        "convergence_torque_on_bit", ("n",), "N m s1/2", "mean-square convergence of torque on bit"
    ),
    Dataset("stick_slip_count", ("window",), "1", "samples in stick-slip"),
    Dataset("stick_slip_fraction", ("window",), "1", "fraction of samples in stick-slip"),
    Dataset("stick_slip_low", ("window",), "1", "95 % Wilson interval of the fraction, lower end"),
    Dataset(
        "stick_slip_high", ("window",), "1", "95 % Wilson interval of the fraction, upper end"
    ),
    Dataset("peak_speed", ("dist_level",), "rad/s", "peak bit speed, quantile over samples"),
    Dataset("severity_before", ("dist_level",), "1", "severity over [t1 - 5 s, t1), quantile"),
    Dataset(
        "severity_after", ("dist_level",), "1", "severity over [t_end - 10 s, t_end], quantile"
    ),
)

#: Stands for a sweep's grid axes in :data:`SWEEP`: one dimension per ``--grid`` key, in order,
#: named by :func:`drillmc.design.dim_name` (``Omega``, ``T_sb1_mean``), its values its scale.
GRID = "*grid*"


def _fraction(window: str, what: str) -> tuple[Dataset, ...]:
    name = f"stick_slip_{window}_fraction"
    return (
        Dataset(name, (GRID,), "1", f"fraction of the cell's samples with a stick phase {what}"),
        Dataset(f"{name}_low", (GRID,), "1", "95 % Wilson interval of the fraction, lower end"),
        Dataset(f"{name}_high", (GRID,), "1", "95 % Wilson interval of the fraction, upper end"),
    )


#: A sweep's variables (``MAP.sweep.h5``), the ``quantile`` coordinate first; per cell, over
#: the cell's samples not flagged non-finite.
SWEEP: tuple[Dataset, ...] = (
    Dataset("quantile", ("quantile",), "1", "quantile level of the per-cell distributions"),
    Dataset("n_valid", (GRID,), "1", "samples of the cell not flagged non-finite"),
    *_fraction("before", "beginning in (t_breakaway, t1)"),
    *_fraction("after", "beginning in [t2, t_end]"),
    Dataset("stuck_fraction_mean", (GRID,), "1", "fraction of [0, t_end] spent stuck, mean"),
    Dataset(
        "stuck_fraction_after_mean", (GRID,), "1", "fraction of [t2, t_end] spent stuck, mean"
    ),
    Dataset(
        "severity_before_quantiles",
        (GRID, "quantile"),
        "1",
        "severity over [t1 - 5 s, t1), quantile over the cell's samples",
    ),
    Dataset(
        "severity_after_quantiles",
        (GRID, "quantile"),
        "1",
        "severity over [t_end - 10 s, t_end], quantile over the cell's samples",
    ),
    Dataset(
        "peak_speed_quantiles",
        (GRID, "quantile"),
        "rad/s",
        "peak bit speed, quantile over the cell's samples",
    ),
)

#: A sweep over ``top.kind``'s further variables: each cell against the cell of the grid's first
#: kind at the same other settings, sample by sample (the same rock: common random numbers).
SWEEP_KINDS: tuple[Dataset, ...] = (
    Dataset(
        "stick_slip_after_difference",
        (GRID,),
        "1",
        "fraction with a stick phase in [t2, t_end] less the first kind's at the same settings",
    ),
    Dataset(
        "stick_slip_after_difference_p",
        (GRID,),
        "1",
        "exact McNemar p-value of that difference over the samples valid in both cells",
    ),
    Dataset(
        "severity_after_median_difference",
        (GRID,),
        "1",
        "median severity over [t_end - 10 s, t_end] less the first kind's at the same settings",
    ),
)

#: A sensitivity study's variables (``S.sensitivity.h5``): Sobol indices of every scalar summary
#: (``summary``) with respect to every random parameter (``parameter``), bootstrap intervals.
SENSITIVITY: tuple[Dataset, ...] = (
    Dataset("summary", ("summary",), "1", "per-sample summary the indices are of"),
    Dataset("parameter", ("parameter",), "1", "random parameter the indices are with respect to"),
    Dataset("S1", ("summary", "parameter"), "1", "first-order Sobol index"),
    Dataset("S1_low", ("summary", "parameter"), "1", "95 % bootstrap interval of S1, lower end"),
    Dataset("S1_high", ("summary", "parameter"), "1", "95 % bootstrap interval of S1, upper end"),
    Dataset("ST", ("summary", "parameter"), "1", "total Sobol index"),
    Dataset("ST_low", ("summary", "parameter"), "1", "95 % bootstrap interval of ST, lower end"),
    Dataset("ST_high", ("summary", "parameter"), "1", "95 % bootstrap interval of ST, upper end"),
)

PARAMETER_NAMES: tuple[str, ...] = tuple(f.name for f in PARAMETERS)
SUMMARY_NAMES: tuple[str, ...] = tuple(f.name for f in SUMMARIES)
TRAJECTORY_NAMES: tuple[str, ...] = tuple(f.name for f in TRAJECTORIES)
PARAMETER_UNITS: dict[str, str] = {f.name: f.units for f in PARAMETERS}
PARAMETER_LONG_NAMES: dict[str, str] = {f.name: f.long_name for f in PARAMETERS}
#: Column of each parameter in the parameter matrix, of each summary in the summary matrix.
PARAMETER_INDEX: dict[str, int] = {name: j for j, name in enumerate(PARAMETER_NAMES)}
SUMMARY_INDEX: dict[str, int] = {name: j for j, name in enumerate(SUMMARY_NAMES)}
SUMMARY_BY_NAME: dict[str, Field] = {f.name: f for f in SUMMARIES}
TRAJECTORY_BY_NAME: dict[str, Field] = {f.name: f for f in TRAJECTORIES}


def units(name: str) -> str:
    """The units of any stored name (a parameter, summary, trajectory or post variable)."""
    for table in (PARAMETERS, SUMMARIES, TRAJECTORIES, POST, SWEEP, SENSITIVITY):
        for item in table:
            if item.name == name:
                return item.units
    raise KeyError(name)

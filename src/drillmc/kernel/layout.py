"""Where each quantity lives in the kernel's arrays: the rows of a group's parameter, state and
scratch arrays, and the columns of the summary matrix.

A group of :data:`LANES` samples holds each quantity as one row with a lane per column
(structure of arrays), so that loops over lanes vectorise. The parameter rows and the summary
columns are :data:`drillmc.schema.PARAMETER_INDEX` and :data:`drillmc.schema.SUMMARY_INDEX`, named
here once; importing this module checks that the kernel covers every parameter and every summary
of the schema (:class:`ImportError` otherwise). Module-level integers are compile-time constants
to numba, so a named row costs nothing.

The kernel's cache is keyed on these values too (:mod:`drillmc.kernel._cache`): a change here or
in :mod:`drillmc.schema` recompiles the kernel.
"""

from __future__ import annotations

from ..schema import PARAMETER_INDEX, PARAMETER_NAMES, SUMMARY_INDEX, SUMMARY_NAMES

#: Samples advanced together as SIMD lanes.
LANES = 64


def _index(table: dict[str, int], name: str, what: str) -> int:
    """``table[name]``, or an :class:`ImportError` naming what the schema lacks."""
    try:
        return table[name]
    except KeyError:
        raise ImportError(f"drillmc.kernel uses the {what} {name!r}, which drillmc.schema does "
                          f"not define (it defines {', '.join(table)})") from None  # fmt: skip


#: The parameter row of each schema parameter the kernel names, and the summary column of each
#: summary: filled by :func:`_parameter` and :func:`_summary` as each is named below, once, and
#: checked against the schema at the end of the module.
PARAMETER_ROWS: dict[str, int] = {}
SUMMARY_COLUMNS: dict[str, int] = {}


def _parameter(name: str) -> int:
    PARAMETER_ROWS[name] = row = _index(PARAMETER_INDEX, name, "parameter")
    return row


def _summary(name: str) -> int:
    SUMMARY_COLUMNS[name] = column = _index(SUMMARY_INDEX, name, "summary")
    return column


# Rows of a group's parameter array: first the parameter matrix's columns (the schema's order),
# each named after its parameter ...
J_B = _parameter("J_b")
C = _parameter("c")
C_B = _parameter("c_b")
K = _parameter("k")
D_V = _parameter("D_v")
GAMMA_B = _parameter("gamma_b")
OMEGA = _parameter("Omega")
T_CB1 = _parameter("T_cb1")
T_CB2 = _parameter("T_cb2")
T_SB1 = _parameter("T_sb1")
T_SB2 = _parameter("T_sb2")
T1 = _parameter("t1")
T2 = _parameter("t2")
#: The parameter matrix's width.
N_PARAMETERS = len(PARAMETER_NAMES)
# ... then what the kernel derives from them once: 1/J_b, the step's jump instant t_s, the
# profile's first and last breakpoints and the ramps' slopes [N m/s].
_DERIVED = range(N_PARAMETERS, N_PARAMETERS + 6)
INV_J_B, T_JUMP, FIRST_BREAK, LAST_BREAK, SLOPE_CB, SLOPE_SB = _DERIVED
N_PARAMETER_ROWS = N_PARAMETERS + len(_DERIVED)

# Columns of the summary matrix (docs/spec.md section 6), each named after its summary.
S_NONFINITE = _summary("nonfinite")
S_STICK_SLIP_BEFORE = _summary("stick_slip_before")
S_STICK_SLIP_AFTER = _summary("stick_slip_after")
S_N_STICK = _summary("n_stick")
S_STUCK_FRACTION = _summary("stuck_fraction")
S_PEAK_SPEED = _summary("peak_speed")
S_SEVERITY_BEFORE = _summary("severity_before")
S_SEVERITY_AFTER = _summary("severity_after")
S_INT_W2 = _summary("int_w2")
S_INT_T2 = _summary("int_T2")
S_T_BREAKAWAY = _summary("t_breakaway")
S_STICK_SLIP_PERIOD = _summary("stick_slip_period")
S_STUCK_FRACTION_AFTER = _summary("stuck_fraction_after")
S_MAX_TORQUE_AFTER = _summary("max_torque_after")
S_MAX_TORQUE = _summary("max_torque")
#: The summary matrix's width.
N_SUMMARIES = len(SUMMARY_NAMES)

# Rows of a group's state array. The mode: twist phi [rad], bit speed w [rad/s], slip direction
# s; STUCK is 1 in a stick phase that began at T_STICK with twist TWIST_AT_STICK and cannot end
# before T_RELEASE; FAILED is 1 once the sample left the finite range or stalled ...
TWIST, BIT_SPEED, DIRECTION, STUCK, T_STICK, TWIST_AT_STICK, T_RELEASE, FAILED = range(8)
# ... the event record: first break-away [s], stick phases, whether one began before t1, the
# stick phases that began at or after t2 and the first such start [s] (the last is T_STICK),
# the time spent stuck in finished stick phases [s], and the part of it at or after t2 [s] ...
T_BREAKAWAY, N_STICK, STICK_BEFORE, N_STICK_AFTER, FIRST_STICK_AFTER = range(8, 13)
STUCK_TIME, STUCK_TIME_AFTER = range(13, 15)
# ... and what the output grid accumulates: the peak bit speed, the bit speed's extremes in the
# severity windows before t1 and before t_end, the trapezoidal sums of w^2 and T_fb^2, the
# largest |w| and |T_fb| of all outputs (together the largest magnitude of any output), and
# the largest |T_fb| of the outputs at or after t2.
PEAK_SPEED, MAX_SPEED_BEFORE, MIN_SPEED_BEFORE, MAX_SPEED_AFTER, MIN_SPEED_AFTER = range(15, 20)
SUM_W2, SUM_T2, MAX_ABS_SPEED, MAX_TORQUE, MAX_TORQUE_AFTER = range(20, 25)
N_STATE = 25

# Rows of the fast path's scratch array: the profile on the step (T_cb, dT_cb/dt, T_sb,
# dT_sb/dt, the top speed Omega and dOmega/dt, and the top speed at the step's midpoint and
# end), the accelerations of RK4's four stages, and the slip torque's decay at the last output
# time.
STEP_T_CB, STEP_DT_CB, STEP_T_SB, STEP_DT_SB, STEP_OMEGA, STEP_DOMEGA = range(6)
STEP_OMEGA_MID, STEP_OMEGA_END = range(6, 8)
ACCEL1, ACCEL2, ACCEL3, ACCEL4, OUTPUT_DECAY = range(8, 13)
N_WORK = 13


# Rows of a chain sample's record beyond the paper model's (whose TWIST, BIT_SPEED,
# TWIST_AT_STICK and T_RELEASE rows a chain leaves unused; :mod:`drillmc.kernel.chain`): the
# motor torque's extremes and the top speed's sum and count over the last severity window, the
# drive's piece, the top's mode (:class:`drillmc.tops.base.Modes`; 0 for a top without), and
# the count of nominal steps the exact path took (:mod:`drillmc.kernel.chain_lanes`).
MAX_MOTOR_AFTER, MIN_MOTOR_AFTER, SUM_TOP_AFTER, N_TOP_AFTER, DRIVE_PIECE, TOP_MODE = range(
    N_STATE, N_STATE + 6
)
EXACT_STEPS = N_STATE + 6
N_RECORD = N_STATE + 7


def _check_covers(what: str, kernel: dict[str, int], index: dict[str, int]) -> None:
    """Refuse to import a kernel that leaves a schema name out, or puts one in the wrong place."""
    missing = [name for name in index if name not in kernel]
    misplaced = [name for name, i in kernel.items() if index.get(name) != i]
    if missing or misplaced:
        problems = [f"no kernel index for the {what} {name!r}" for name in missing]
        problems += [f"the {what} {name!r} at the wrong index" for name in misplaced]
        raise ImportError(
            f"drillmc.kernel does not cover drillmc.schema: {'; '.join(problems)} "
            "(name each in drillmc/kernel/layout.py and compute it in the kernel)"
        )


_check_covers("parameter", PARAMETER_ROWS, PARAMETER_INDEX)
_check_covers("summary", SUMMARY_COLUMNS, SUMMARY_INDEX)

"""``z_torque``: a top drive whose PI speed controller corrects its speed error by the measured
torque, as Z-Torque does (Dwars, SPE 173037; NORCE's Simulator4nDOF, ``TopdriveController.cs``;
docs/spec.md section 10):

    J_0 dw_0/dt = T_m - c_r w_0 - S_1,   T_m = clip(k_p e + k_i I, -T_max, T_max),   dI/dt = e
    e = Omega - LP(w_0) - g LP(HP(tau)) / zeta,   tau = LP(T_m) - J_0 dw_0/dt

``tau`` is the string's torque as the top drive estimates it (its motor torque less what
accelerates its inertia); a torsional wave arriving from below raises it, and the controller
gives way by ``g / zeta`` of it: a top that yields to the wave as the pipe's characteristic
impedance ``zeta`` [N m s/rad] (``[top] tune`` sets it from the string) would absorb it. Each
filter is a first-order state, ``lp`` (default 0.8 ms) the low-passes' time constant and
``hp`` (default 3.2 s) the high-pass's, Simulator4nDOF's 5 ms and 20 s periods; the high-pass
keeps the steady torque out of the speed error. The state, from rest and zero: ``w_0``, ``I``
[rad], ``LP(w_0)`` [rad/s], ``LP(T_m)`` [N m], the high-pass's own low-pass of ``tau`` and
``LP(HP(tau))`` [N m]. The low-pass is fast: the step check refuses a step it cannot follow and
names the largest allowed.

A torque limit ``L = T_max`` (``[top] limit``, default ``inf``: none) clips the command,
``T_m = clip(u, -L, L)`` with the demand ``u = k_p e + k_i I``; the filter ``LP(T_m)`` (and so
``tau``) takes the clipped torque. As ``pi``'s (:mod:`drillmc.tops.pi`), the controller then has
three modes (:data:`drillmc.tops.clip.MODES`), a discrete state of the sample whose switches the
chain kernel locates inside the step, as the event-driven reference (``kernels/chain.py``) does:

- free (mode ``0``): ``T_m = u``, ``dI/dt = e``, while ``|u| < L``;
- clipped at ``sigma L`` (mode ``sigma``, ``sigma = +-1``): ``T_m = sigma L`` and the integral
  held, ``dI/dt = 0`` (anti-windup), while ``sigma u > L``;
- held at ``sigma L`` (mode ``2 sigma``): where neither is consistent at the limit, ``T_m =
  sigma L`` and the integral moves just so that ``u`` stays ``sigma L``, ``k_i dI/dt = -k_p
  de/dt`` (the Filippov solution, the limit of any smoothed clip).

Free and clipped motions agree at the limit but for the integral (``T_m = sigma L`` in both), so
the rate of ``sigma u`` there is ``a = sigma k_p de/dt`` clipped and ``b = a + sigma k_i e``
free, with ``de/dt = dOmega/dt - dLP(w_0)/dt - g dLP(HP(tau))/dt / zeta`` from the filters'
rates under ``T_m = sigma L`` (the speed error is of filter states alone: ``a`` and ``b`` need
only the top's state, ``S_1`` and ``dOmega/dt``). The mode at the limit is held if ``a <= 0 <=
b``, else clipped (arriving free) or free (arriving clipped); a held mode ends where ``a`` rises
through 0 (clipped) or ``b`` falls through 0 (free), a clipped one where ``sigma u`` falls to
``L`` (less :data:`RELEASE`). Without a limit (``T_max`` infinite in every sample) none of this
is compiled: the plain top has no clip.
"""

from __future__ import annotations

from ..spec import ParameterSpec, columns, positive
from .base import Linear, Modes, Top, first_state, set_speed
from .clip import CLIPPED, FREE, HELD, HELPERS, decided, entered, left_held, side, switch_side
from .pi import INTEGRAL, PROPORTIONAL, SET_SPEED, engaged
from .pi import PARAMETERS as PI_PARAMETERS
from .torque import DAMPING, INERTIA

GAIN = ParameterSpec("g", "1", "share of the torque fed back into the speed error", 0.25, 0.0)
IMPEDANCE = positive(
    "zeta", "N m s/rad", "characteristic impedance of the pipe below the top", 296.5
)
HIGH_PASS = positive("tau_hp", "s", "time constant of the torque's high-pass", 3.2, key="hp")
LOW_PASS = positive("tau_lp", "s", "time constant of the low-passes", 8e-4, key="lp")
#: ``pi``'s torque limit ``T_max`` [N m] (``[top] limit``, default ``inf``: none), the same spec.
LIMIT = next(spec for spec in PI_PARAMETERS if spec.name == "T_max")
PARAMETERS = (
    INERTIA,
    DAMPING,
    SET_SPEED,
    PROPORTIONAL,
    INTEGRAL,
    GAIN,
    IMPEDANCE,
    HIGH_PASS,
    LOW_PASS,
    LIMIT,
)
ZTorqueColumns = columns("ZTorqueColumns", PARAMETERS, __name__)
#: :data:`ZTorqueColumns`' fields under another class, for a run where some sample's torque
#: limit is finite: the kernel compiles the controller's modes for it.
LimitedZTorqueColumns = columns("LimitedZTorqueColumns", PARAMETERS, __name__)
#: The state's rows: the top's speed, the integral, then the filters' outputs.
W_0, INTEGRAL_ROW, LP_SPEED, LP_TORQUE, HP_LOW, LP_HP = range(6)
#: A clipped mode ends where ``sigma u`` falls to ``L (1 - RELEASE)``, not ``L``: the clip is
#: entered where ``u`` reaches ``L`` to the event's tolerance, on either side of it, and RK4's
#: step at the default ``dt`` (2.5 ``lp``) does not resolve the filters' transient after the
#: switch, so that a clip entered at ``a = 94 N m/s`` can end the step 0.4 N m below ``L`` where
#: the exact motion stays 0.02 N m above (the benchmark under ``limit = 12000`` at 12.08 s): at a
#: zero residual the mode would switch back at once, and back again, without the step moving on.
#: ``1e-12 L`` is above the tolerance and far below the accuracy goal.
RELEASE = 1e-12


def _motor(top, p, x, ref: float) -> float:
    """``T_m = k_p e + k_i I`` [N m], ``e`` the corrected speed error."""
    e = ref - x[LP_SPEED] - p[top.g] * x[LP_HP] / p[top.zeta]
    return p[top.k_p] * e + p[top.k_i] * x[INTEGRAL_ROW]


def rates(top: ZTorqueColumns, p, x, ref: float, S_1: float) -> tuple[float, ...]:
    # The plain top, compiled where every limit is infinite (no clip); a finite limit compiles
    # the modes (mode_rates) instead, whose free mode is this.
    T_m = _motor(top, p, x, ref)
    dw_0 = (T_m - p[top.c_r] * x[W_0] - S_1) / p[top.J_0]
    tau = x[LP_TORQUE] - p[top.J_0] * dw_0  # the string's torque, estimated at the top
    lp, hp = p[top.tau_lp], p[top.tau_hp]
    return (  # in the order of the state's rows
        dw_0,
        ref - x[LP_SPEED] - p[top.g] * x[LP_HP] / p[top.zeta],
        (x[W_0] - x[LP_SPEED]) / lp,
        (T_m - x[LP_TORQUE]) / lp,
        (tau - x[HP_LOW]) / hp,
        (tau - x[HP_LOW] - x[LP_HP]) / lp,  # HP(tau) = tau - its low-pass
    )


def motor_torque(top: ZTorqueColumns, p, x, ref: float, S_1: float) -> float:
    return _motor(top, p, x, ref)


def _limited(
    top, p, x, ref: float, dref: float, S_1: float, sigma: float
) -> tuple[float, float, float, float, float, float]:
    """The rates of the top's speed and its filters under ``T_m = sigma L`` (``L = T_max``),
    ``dw_0`` [rad/s^2], ``dLP(w_0)`` [rad/s^2], ``dLP(T_m)``, ``dHP_low``, ``dLP(HP(tau))`` [N
    m/s], then the speed error's rate ``de/dt`` [rad/s^2] there (``dref`` the reference's)."""
    T_m = sigma * p[top.T_max]
    dw_0 = (T_m - p[top.c_r] * x[W_0] - S_1) / p[top.J_0]
    tau = x[LP_TORQUE] - p[top.J_0] * dw_0
    lp, hp = p[top.tau_lp], p[top.tau_hp]
    d_speed = (x[W_0] - x[LP_SPEED]) / lp
    d_hp = (tau - x[HP_LOW] - x[LP_HP]) / lp
    de = dref - d_speed - p[top.g] * d_hp / p[top.zeta]
    return dw_0, d_speed, (T_m - x[LP_TORQUE]) / lp, (tau - x[HP_LOW]) / hp, d_hp, de


def _at_limit(top, p, x, ref: float, dref: float, S_1: float, sigma: float) -> tuple[float, float]:
    """The rates ``(a, b)`` of ``sigma u`` at the limit, clipped and free [N m/s]."""
    de = _limited(top, p, x, ref, dref, S_1, sigma)[5]
    a = sigma * p[top.k_p] * de
    e = ref - x[LP_SPEED] - p[top.g] * x[LP_HP] / p[top.zeta]
    return a, a + sigma * p[top.k_i] * e


def mode_start(top, p, x, ref: float, dref: float, S_1: float) -> float:
    u = _motor(top, p, x, ref)
    limit = p[top.T_max]
    if abs(u) > limit:
        return side(u) * CLIPPED
    if abs(u) == limit:
        return _decide(top, p, x, ref, dref, S_1, FREE, side(u))
    return FREE


def mode_rates(top, p, x, ref: float, dref: float, S_1: float, mode: float) -> tuple[float, ...]:
    if mode == FREE:  # the plain controller's arithmetic, bit for bit
        return rates(top, p, x, ref, S_1)
    dw_0, d_speed, d_torque, d_low, d_hp, de = _limited(top, p, x, ref, dref, S_1, side(mode))
    dI = 0.0
    if abs(mode) == HELD and p[top.k_i] != 0.0:  # held: u stays at the limit
        dI = -p[top.k_p] * de / p[top.k_i]
    # clipped: the integral held; held without an integral gain: nothing to move (held only
    # where a = b = 0)
    return dw_0, dI, d_speed, d_torque, d_low, d_hp


def mode_motor_torque(top, p, x, ref: float, S_1: float, mode: float) -> float:
    if mode == FREE:
        return _motor(top, p, x, ref)
    return side(mode) * p[top.T_max]


def mode_residual(
    top, p, x, ref: float, dref: float, S_1: float, mode: float, which: int
) -> float:
    if mode == FREE:  # the demand reaches +L (which 0) or -L (which 1)
        u = _motor(top, p, x, ref)
        return (u if which == 0 else -u) - p[top.T_max]
    sigma = side(mode)
    if abs(mode) == CLIPPED:  # the demand falls back inside the limit (less the margin)
        if which == 0:
            return p[top.T_max] * (1.0 - RELEASE) - sigma * _motor(top, p, x, ref)
        return -1.0
    a, b = _at_limit(top, p, x, ref, dref, S_1, sigma)
    return a if which == 0 else -b  # held: the clipped motion stays out, the free stays in


def mode_switch(top, p, x, ref: float, dref: float, S_1: float, mode: float, which: int) -> float:
    if abs(mode) == HELD:
        return left_held(mode, which)
    sigma = switch_side(mode, which)
    a, b = _at_limit(top, p, x, ref, dref, S_1, sigma)
    return entered(a, b, mode, sigma)


def mode_settle(top, p, x, ref: float, dref: float, S_1: float, mode: float) -> float:
    if abs(mode) != HELD:
        return mode
    return _decide(top, p, x, ref, dref, S_1, mode, side(mode))


def _decide(top, p, x, ref: float, dref: float, S_1: float, mode: float, sigma: float) -> float:
    """The mode at the limit ``sigma u = L`` (:func:`drillmc.tops.clip.decided`)."""
    a, b = _at_limit(top, p, x, ref, dref, S_1, sigma)
    return decided(a, b, mode, sigma)


TOP = Top(
    kind="z_torque",
    title="top drive under a PI speed controller corrected by the measured torque (Z-Torque)",
    equation="J_0 dw_0/dt = T_m - c_r w_0 - S_1, T_m = k_p e + k_i int e dt, "
    "e = Omega - LP(w_0) - g LP(HP(LP(T_m) - J_0 dw_0/dt)) / zeta",
    parameters=PARAMETERS,
    states=("top_speed", "integral", "lp_speed", "lp_torque", "hp_low", "lp_hp"),
    inertia=True,
    referenced=True,
    columns=ZTorqueColumns,
    speed=first_state,
    rates=rates,
    motor_torque=motor_torque,
    reference=set_speed,
    helpers=(_motor,),
    modes=Modes(
        columns=LimitedZTorqueColumns,
        engaged=engaged,  # pi's: some sample's T_max is finite
        start=mode_start,
        rates=mode_rates,
        motor_torque=mode_motor_torque,
        residual=mode_residual,
        switch=mode_switch,
        settle=mode_settle,
        helpers=(_limited, _at_limit, _decide, *HELPERS),
    ),
    # what the step check and the modes take of it: the PI as on w_0 (its low-pass is fast),
    # and each filter's own rate
    linear=Linear(
        INERTIA.name,
        DAMPING.name,
        gain=PROPORTIONAL.name,
        integral=INTEGRAL.name,
        lags=(
            (LP_SPEED, LOW_PASS.name),
            (LP_TORQUE, LOW_PASS.name),
            (HP_LOW, HIGH_PASS.name),
            (LP_HP, LOW_PASS.name),
        ),
    ),
)

"""What a top boundary is to drillmc (docs/spec.md section 7): a prescribed speed, or an inertia
driven by a motor torque, and the state it adds to the string's.

A top is one module of :mod:`drillmc.tops` that builds one :class:`Top`. Its equations are plain
Python functions of floats and the state vector, which the chain kernel compiles into itself when,
and only when, a run uses the top (:mod:`drillmc.kernel.chain`); nothing here imports numba.

The functions' common arguments: ``top``, a ``columns`` tuple (the parameter matrix's column of
each of the top's parameters); ``p``, the sample's parameter row; ``x``, the top's own state, a
tuple of floats, one for each of :attr:`Top.states`, in their order (as many as the top declares,
up to :data:`MAX_STATES`: a driven top's speed ``w_0`` [rad/s], a controller's integral [rad], a
filter's output; ``()`` for a prescribed speed); ``ref``, the reference speed now [rad/s] (the
prescribed or set speed: ``parameters.Omega`` or a measured record); ``S_1``, the torque the
string's top spring and damper transmit [N m]. The rates of the state are returned as a tuple
like ``x``: the kernel is generic over the number of states (a tuple, not a view of the state's
rows, so that it stays in registers: :mod:`drillmc.kernel.physics`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..spec import Declared, ParameterSpec

#: The most state rows a top may declare (:func:`drillmc.kernel.physics.top_state` reads them
#: into a tuple of that length at most).
MAX_STATES = 8


def first_state(top: Any, p, x, ref: float) -> float:
    """A top with an inertia's speed: its first state row, ``w_0`` [rad/s] (a ``speed``)."""
    return x[0]


def set_speed(top: Any, p) -> float:
    """A set or prescribed speed, the parameter ``Omega`` [rad/s] (a ``reference``)."""
    return p[top.Omega]


@dataclass(frozen=True)
class Top(Declared):
    """A top boundary.

    Attributes
    ----------
    kind
        ``[top] kind = "<kind>"``.
    title, equation
        What it is, for the documentation.
    parameters
        Its parameters, each set by its :attr:`~drillmc.spec.ParameterSpec.setting` in
        ``[top]``.
    states
        The names of the state rows it adds, any number (``()`` for a prescribed speed; the
        top's speed ``w_0`` first for a top with an inertia, then, e.g., a controller's
        integral): ``x`` and ``dx`` of its functions, in this order.
    inertia
        The top is an inertia of the chain (free in :func:`drillmc.models.modes.natural_modes`),
        not a clamp.
    referenced
        It follows a reference speed (``parameters.Omega`` or a measured record); a top driven
        by a constant torque has none.
    columns
        The class of the top's columns tuple, derived from ``parameters`` by
        :func:`drillmc.spec.columns` (one field per parameter, in their order).
    speed
        ``speed(top, p, x, ref) -> w_0`` [rad/s].
    rates
        ``rates(top, p, x, ref, S_1) -> dx/dt``, one rate for each state, a tuple.
    motor_torque
        ``motor_torque(top, p, x, ref, S_1) -> T_m`` [N m]: the torque driving the top (a
        prescribed speed's: the torque the string takes from it, ``S_1``).
    reference
        ``reference(top, p) -> Omega`` [rad/s]: the constant reference speed (``0`` if none).
    modes
        The top's discrete modes (:class:`Modes`), ``None`` if it has none.
    linear
        A driven top's linear part (:class:`Linear`), what the string's step-size check and
        modes take of it; ``None`` for a top without an inertia.
    helpers
        The module's own functions that its functions call, compiled with them.
    below
        Pairs ``(a, b)`` of its parameters with ``a < b`` in every sample (``J_c < J_0``:
        a compensation below the inertia), refused by the configuration otherwise.
    """

    kind: str
    title: str
    equation: str
    parameters: tuple[ParameterSpec, ...]
    states: tuple[str, ...]
    inertia: bool
    referenced: bool
    columns: type
    speed: Callable[..., float]
    rates: Callable[..., tuple[float, ...]]
    motor_torque: Callable[..., float]
    reference: Callable[..., float]
    modes: Modes | None = None
    linear: Linear | None = None
    helpers: tuple[Callable[..., Any], ...] = ()
    below: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if len(self.states) > MAX_STATES:
            raise ValueError(
                f"top {self.kind!r}: {len(self.states)} state rows; at most {MAX_STATES} (the "
                f"kernel reads a top's state as a tuple of up to that many)"
            )
        if self.inertia != (self.linear is not None):
            raise ValueError(
                f"top {self.kind!r}: a top with an inertia declares its linear "
                f"part (linear), one without none"
            )
        if self.linear is not None and self.linear.integral is not None and len(self.states) < 2:
            raise ValueError(
                f"top {self.kind!r}: an integral gain needs the integral's state "
                f"row (the second of states)"
            )
        self.check_columns(*((self.modes.columns,) if self.modes is not None else ()))
        if self.modes is not None and not self.states:
            raise ValueError(
                f"top {self.kind!r}: a top with modes needs a state row (the chain "
                f"kernel carries the mode beside the top's state)"
            )

    def kernel_columns(self, index: Mapping[str, int], P: np.ndarray | None = None) -> Any:
        """The columns tuple the chain kernel is compiled for: :attr:`Modes.columns` if the top
        has modes and some row of the parameter matrix ``P`` engages them
        (:attr:`Modes.engaged`), else :attr:`columns` (and the kernel has no mode to track)."""
        top = self.column_tuple(index)
        if self.modes is not None and P is not None and self.modes.engaged(top, P):
            return self.modes.columns(*top)
        return top

    def __repr__(self) -> str:
        return f"Top({self.kind!r})"


@dataclass(frozen=True)
class Linear:
    """A driven top's linear part, by its parameters' names: the inertia ``J_0`` (less an
    inertia compensation ``J_c``) and a local damping ``c_r`` of its speed ``w_0``, a
    controller's gains,

        (J_0 - J_c) dw_0/dt = -(c_r + k_p) w_0 + k_i x_1 - S_1 + ...,   dx_1/dt = -w_0 + ...

    ``k_p`` (``gain``) a further damping of ``w_0`` and ``k_i`` (``integral``) a spring to
    ground through the top's second state row (a PI controller's integral), and the states that
    relax at their own rate, ``tau dx_i/dt = -x_i + ...`` (``lags``: a filter's output). The
    string's linear part (:meth:`drillmc.models.chain.Chain.linear_rates`, its pencil and the
    terms a step-size error names) is built from these alone.

    Attributes
    ----------
    inertia, damping
        The parameters ``J_0`` [kg m2] and ``c_r`` [N m s/rad].
    gain
        A proportional gain [N m s/rad] (``None``: none).
    integral
        An integral gain [N m/rad] (``None``: none; else the top has a second state row).
    compensation
        An inertia the controller compensates [kg m2] (``None``: none): the top moves as an
        inertia ``J_0 - J_c``.
    lags
        ``(row, tau)`` for each state that relaxes at ``1/tau``: its row among the top's states
        and its time constant's parameter [s].
    """

    inertia: str
    damping: str
    gain: str | None = None
    integral: str | None = None
    compensation: str | None = None
    lags: tuple[tuple[int, str], ...] = ()

    def mass(self, values: Mapping[str, float]) -> float:
        """The inertia the top moves as, ``J_0 - J_c`` [kg m2], at the parameter values."""
        J_0 = values[self.inertia]
        return J_0 - values[self.compensation] if self.compensation is not None else J_0


@dataclass(frozen=True)
class Modes:
    """A top's discrete modes: the state the kernel carries as one number per sample (``0`` the
    top's plain equations; what the others mean is the top's), and the switches between them.

    In each mode at most two switches can fire, each where its residual, negative while the
    mode holds, reaches zero; the kernel locates the first inside the step on the step's own
    RK4 solution and restarts there in the new mode. The functions take the arguments of the
    top's own (module docstring) and ``dref``, the reference speed's rate [rad/s^2], and
    ``mode``; ``which`` is 0 or 1.

    Attributes
    ----------
    columns
        The columns tuple of the top with its modes: :func:`drillmc.spec.columns` of the top's
        parameters under another class name, for which the kernel compiles the
        mode's state and events (the plain ``columns`` compile none of it).
    engaged
        ``engaged(top, P) -> bool``, plain Python: some row of the parameter matrix ``P``
        needs the modes (e.g. a finite torque limit); else the plain top is compiled.
    start
        ``start(top, p, x, ref, dref, S_1) -> mode`` at ``t = 0``.
    rates
        ``rates(top, p, x, ref, dref, S_1, mode) -> dx/dt``: the state's rates in ``mode``.
    motor_torque
        ``motor_torque(top, p, x, ref, S_1, mode) -> T_m`` [N m].
    residual
        ``residual(top, p, x, ref, dref, S_1, mode, which) -> g``: ``g <= 0`` while the
        mode holds; the switch fires where ``g`` reaches 0.
    switch
        ``switch(top, p, x, ref, dref, S_1, mode, which) -> mode``: the mode entered at
        that switch.
    settle
        ``settle(top, p, x, ref, dref, S_1, mode) -> mode``: the mode at the start of an
        interval (where ``dref`` may have changed, at a knot of a measured reference speed).
    helpers
        The module's own functions that these call, compiled with them.
    string_rate
        The functions but ``motor_torque`` take, in the place of ``S_1``, the tuple ``(S_1,
        dS, c_1)``: ``dS = k_1 (w_0 - w_1) - c_1 dw_1/dt`` [N m/s], the rate of ``S_1`` but for
        ``c_1 dw_0/dt``, which the top's own mode gives (a soft speed's limited command holds
        ``S_1``, so its rate at the limit needs the string's); ``c_1`` [N m s/rad] the first
        spring's damping. ``False``: ``S_1`` alone.
    """

    columns: type
    engaged: Callable[[Any, np.ndarray], bool]
    start: Callable[..., float]
    rates: Callable[..., tuple[float, ...]]
    motor_torque: Callable[..., float]
    residual: Callable[..., float]
    switch: Callable[..., float]
    settle: Callable[..., float]
    helpers: tuple[Callable[..., Any], ...] = ()
    string_rate: bool = False

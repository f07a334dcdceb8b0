"""What a top boundary is to drillmc (MODEL.md section 7): a prescribed speed, or an inertia
driven by a motor torque, and the state it adds to the string's.

A top is one module of :mod:`drillmc.tops` that builds one :class:`Top`. Its equations are plain
Python functions of floats and the state vector, which the chain kernel compiles into itself when,
and only when, a run uses the top (:mod:`drillmc.kernel.chain`); nothing here imports numba.

The functions' common arguments, all floats but the first two: ``top``, a ``columns`` tuple (the
parameter matrix's column of each of the top's parameters); ``p``, the sample's parameter row;
``x0``, ``x1``, the top's own state (:attr:`Top.states`, at most two: a driven top's speed
``w_0`` [rad/s] and a controller's integral [rad]; an unused slot is 0); ``ref``, the reference
speed now [rad/s] (the prescribed or set speed: ``parameters.Omega`` or a measured record);
``S_1``, the torque the string's top spring and damper transmit [N m].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..spec import Declared, ParameterSpec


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
        The names of the state rows it adds (``()`` for a prescribed speed; the top's speed
        ``w_0`` and a controller's integral for a driven top).
    inertia
        The top is an inertia of the chain (free in :func:`drillmc.models.modes.natural_modes`),
        not a clamp.
    referenced
        It follows a reference speed (``parameters.Omega`` or a measured record); a top driven
        by a constant torque has none.
    columns
        A :class:`typing.NamedTuple` of ``int`` fields, one per parameter.
    speed
        ``speed(top, p, x0, x1, ref) -> w_0`` [rad/s].
    rates
        ``rates(top, p, x0, x1, ref, S_1) -> (dx0/dt, dx1/dt)``.
    motor_torque
        ``motor_torque(top, p, x0, x1, ref, S_1) -> T_m`` [N m]: the torque driving the top (a
        prescribed speed's: the torque the string takes from it, ``S_1``).
    reference
        ``reference(top, p) -> Omega`` [rad/s]: the constant reference speed (``0`` if none).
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
    rates: Callable[..., tuple[float, float]]
    motor_torque: Callable[..., float]
    reference: Callable[..., float]

    def __repr__(self) -> str:
        return f"Top({self.kind!r})"


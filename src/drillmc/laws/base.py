"""What a bit-rock law is to drillmc (docs/spec.md section 8): its parameters, its slip torque, and
whether it has a static torque that holds the bit stuck.

A law is one module of :mod:`drillmc.laws` that builds one :class:`Law`. Its slip torque is a
plain Python function of floats (``math`` only), which the chain kernel compiles into itself
when, and only when, a run uses the law (:mod:`drillmc.kernel.physics`); nothing here imports
numba.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from ..spec import Declared, ParameterSpec


@dataclass(frozen=True)
class Law(Declared):
    """A bit-rock law.

    Attributes
    ----------
    name
        ``[bit] law = "<name>"``.
    title
        One line: what the law is.
    equation
        The slip torque as a formula, for the documentation.
    parameters
        The law's own parameters (the rock transition's torques are not among them).
    layer
        The quantities the rock transition moves from the upper layer's value to the lower
        layer's (docs/spec.md section 3): ``("T_cb", "T_sb")`` (parameters ``T_cb1`` ...
        ``T_sb2``), or ``("WOB",)`` for a law scaled by the weight on bit (``WOB1``, ``WOB2``).
    sticks
        The law has a static torque ``T_sb`` that holds the bit stuck (Karnopp's switch); a
        smooth law without one (``False``) has no stick phase and no events.
    columns
        The class of the law's columns tuple, derived from ``parameters`` by
        :func:`drillmc.spec.columns` (one field per parameter, in their order: the columns of
        the parameter matrix the kernel reads them from). Its class name is the law's own
        (``KarnoppExpColumns``): numba tells the laws apart by it.
    slip_torque
        ``slip_torque(law, p, x, A, B) -> float``: the torque on bit [N m] along the slip
        direction ``s`` at ``x = s * w`` [rad/s], ``law`` a ``columns`` tuple, ``p`` the
        sample's parameter row, ``A``, ``B`` the layer quantities now (``T_cb``, ``T_sb``; a
        one-quantity law gets its quantity twice). It must be smooth through ``x = 0`` (RK4's
        stages overshoot zero before the zero-speed instant is located), and for a law that does
        not stick, odd in ``x``.
    steepest_fall
        ``steepest_fall(values, A, B) -> float``: the largest ``-d(slip_torque)/dx`` over
        ``x >= 0`` [N m s/rad] at the parameter values ``values`` (by name) and layer values
        ``A``, ``B``: the negative damping the bit sees, for the step-size check.
    zero_slope
        ``zero_slope(values, A, B) -> float``, a law that does not stick: its slope
        ``d(slip_torque)/dx`` at ``x = 0`` [N m s/rad] at the parameter values ``values`` (by
        name) and the layer quantities ``A``, ``B`` (each its larger layer's value): a damping
        on the bit in the string's linear part (the step-size check, the modes' pencil).
        ``None``: a law that sticks, whose stick phase holds the bit near zero speed.
    zero_slope_term
        ``(parameter, formula)``: the parameter a step-size error names for that slope, and the
        slope as a formula (``("a_0", "WOB a_0 (a_1 + a_2)")``).
    constant
        The law's constant-friction member, the yardstick a calibrated law must beat
        (:func:`drillmc.calibration.coulomb`): ``(name, value)`` of the law's own parameters
        that take the speed out of its slip torque (the field law's ``a_2 = 0``: ``WOB a_0
        tanh(a_1 w)``, a regularised Coulomb torque). A law with a static torque is made
        constant by ``T_sb = T_cb`` instead, and needs none.
    idle
        The law's parameters that have no effect in that member (``gamma_b`` once ``T_sb =
        T_cb``): the yardstick does not fit them.
    """

    name: str
    title: str
    equation: str
    parameters: tuple[ParameterSpec, ...]
    layer: tuple[str, ...]
    sticks: bool
    columns: type
    slip_torque: Callable[..., float]
    steepest_fall: Callable[[Mapping[str, float], float, float], float]
    zero_slope: Callable[[Mapping[str, float], float, float], float] | None = None
    zero_slope_term: tuple[str, str] = ()
    constant: tuple[tuple[str, float], ...] = ()
    idle: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.check_columns()
        if (self.zero_slope is None) != self.sticks:
            raise ValueError(
                f"law {self.name!r}: a law that does not stick declares its slope "
                f"at zero speed (zero_slope), one that sticks none"
            )
        if self.zero_slope is not None and len(self.zero_slope_term) != 2:
            raise ValueError(f"law {self.name!r}: zero_slope_term is (parameter, formula)")

    def slope_bound(self, values: Mapping[str, float], A: float, B: float) -> float:
        """The damping the law adds to the bit in the string's linear part [N m s/rad]:
        :attr:`zero_slope` at ``values``, ``A``, ``B``, or 0 for a law that sticks."""
        if self.zero_slope is None:
            return 0.0
        return self.zero_slope(values, A, B)

    def __repr__(self) -> str:
        return f"Law({self.name!r})"

"""The laws' and the tops' equations, compiled into the chain kernel (MODEL.md sections 7, 8).

A bit-rock law (:mod:`drillmc.laws`) and a top boundary (:mod:`drillmc.tops`) are plain Python
modules: their functions of floats import no numba. Here each registered function is made
callable from compiled code (``register_jitable``), and the generic :func:`law_torque`,
:func:`top_speed`, :func:`top_rates`, :func:`top_motor_torque` and :func:`top_reference` pick the
law's or the top's own function from the type of its ``columns`` tuple when numba types the call:
a run compiles the law and the top it uses, and nothing of the others, and the kernel names no
law or top (a new one is a module and a line in its registry, no edit here).
"""

from __future__ import annotations

from numba.extending import overload, register_jitable

from ..laws import LAWS
from ..tops import TOPS

_OPTIONS = {"error_model": "numpy"}

for _law in LAWS.values():
    register_jitable(**_OPTIONS)(_law.slip_torque)
for _top in TOPS.values():
    for _fn in (_top.speed, _top.rates, _top.motor_torque, _top.reference):
        register_jitable(**_OPTIONS)(_fn)

_LAW_OF = {law.columns: law for law in LAWS.values()}
_TOP_OF = {top.columns: top for top in TOPS.values()}
# numba's parallel loops rebuild a named tuple argument by its class's name: two of one name
# (two modules' ``Columns``) would be confused there, so each law's and top's is its own.
_NAMES = [cls.__name__ for cls in (*_LAW_OF, *_TOP_OF)]
if len(set(_NAMES)) != len(_NAMES):
    raise ImportError(f"the laws' and tops' columns tuples must have distinct class names: "
                      f"{sorted(_NAMES)}")  # fmt: skip


def _owner(registry: dict, columns_type, what: str):
    cls = getattr(columns_type, "instance_class", None)
    if cls not in registry:
        raise TypeError(f"{columns_type} is not the columns tuple of a registered {what}")
    return registry[cls]


def law_torque(law, p, x, A, B):
    """The law's slip torque at ``x = s * w`` [N m] (:attr:`drillmc.laws.base.Law.slip_torque`)."""
    raise NotImplementedError("compiled code only")


@overload(law_torque, jit_options=_OPTIONS)
def _law_torque(law, p, x, A, B):
    fn = _owner(_LAW_OF, law, "law").slip_torque
    return lambda law, p, x, A, B: fn(law, p, x, A, B)


def top_speed(top, p, x0, x1, ref):
    """The top's speed [rad/s] (:attr:`drillmc.tops.base.Top.speed`)."""
    raise NotImplementedError("compiled code only")


@overload(top_speed, jit_options=_OPTIONS)
def _top_speed(top, p, x0, x1, ref):
    fn = _owner(_TOP_OF, top, "top").speed
    return lambda top, p, x0, x1, ref: fn(top, p, x0, x1, ref)


def top_rates(top, p, x0, x1, ref, S_1):
    """The rates of the top's state (:attr:`drillmc.tops.base.Top.rates`)."""
    raise NotImplementedError("compiled code only")


@overload(top_rates, jit_options=_OPTIONS)
def _top_rates(top, p, x0, x1, ref, S_1):
    fn = _owner(_TOP_OF, top, "top").rates
    return lambda top, p, x0, x1, ref, S_1: fn(top, p, x0, x1, ref, S_1)


def top_motor_torque(top, p, x0, x1, ref, S_1):
    """The torque driving the top [N m] (:attr:`drillmc.tops.base.Top.motor_torque`)."""
    raise NotImplementedError("compiled code only")


@overload(top_motor_torque, jit_options=_OPTIONS)
def _top_motor_torque(top, p, x0, x1, ref, S_1):
    fn = _owner(_TOP_OF, top, "top").motor_torque
    return lambda top, p, x0, x1, ref, S_1: fn(top, p, x0, x1, ref, S_1)


def top_reference(top, p):
    """The top's constant reference speed [rad/s] (:attr:`drillmc.tops.base.Top.reference`)."""
    raise NotImplementedError("compiled code only")


@overload(top_reference, jit_options=_OPTIONS)
def _top_reference(top, p):
    fn = _owner(_TOP_OF, top, "top").reference
    return lambda top, p: fn(top, p)

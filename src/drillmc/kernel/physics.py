"""The laws' and the tops' equations, compiled into the chain kernel (docs/spec.md sections 7, 8).

A bit-rock law (:mod:`drillmc.laws`) and a top boundary (:mod:`drillmc.tops`) are plain Python
modules: their functions of floats import no numba. Here each registered function is made
callable from compiled code (``register_jitable``), and the generic :func:`law_torque`,
:func:`top_speed`, :func:`top_rates`, :func:`top_motor_torque` and :func:`top_reference` pick the
law's or the top's own function from the type of its ``columns`` tuple when numba types the call:
a run compiles the law and the top it uses, and nothing of the others, and the kernel names no
law or top (a new one is a module and a line in its registry, no edit here).

A top with modes (:class:`drillmc.tops.base.Modes`) is compiled with them for its modes' columns
type only: :func:`top_switches` is then a compile-time ``True``, :func:`top_rates` and
:func:`top_motor_torque` are the mode's, and :func:`top_mode_start`, :func:`top_mode_residual`,
:func:`top_mode_switch`, :func:`top_mode_settle` are the top's; for any other columns type
:func:`top_switches` is a constant ``False`` (the kernel's mode code folds away), the mode is
``None`` (:func:`top_mode_in`), the rates and the torque are the plain top's (``mode`` and
``dref`` unused) and the rest are constants (a mode of 0).
"""

from __future__ import annotations

import math
from types import FunctionType, ModuleType

from numba.core import cgutils, types
from numba.extending import intrinsic, overload, register_jitable

from ..laws import LAWS
from ..tops import TOPS
from ..tops.base import MAX_STATES
from ._jit import CALLEE_OPTIONS
from .fastexp import exp as _fast_exp

_OPTIONS = CALLEE_OPTIONS

# The math a law's slip torque is compiled with: Python's, but for ``exp``, which is
# drillmc.kernel.fastexp's (1 ulp, against libm's correctly rounded one value at a time), so
# that the chain's loops over lanes vectorise through the law (the paper model's law has always
# used it). A law module stays plain Python, ``math.exp`` and all.
_KERNEL_MATH = ModuleType("math")
_KERNEL_MATH.__dict__.update({k: v for k, v in vars(math).items() if not k.startswith("__")})
_KERNEL_MATH.exp = _fast_exp


def _with_kernel_math(fn: FunctionType) -> FunctionType:
    """``fn`` with the module global ``math`` read as :data:`_KERNEL_MATH`."""
    if fn.__globals__.get("math") is not math:
        return fn
    kernel = FunctionType(fn.__code__, {**fn.__globals__, "math": _KERNEL_MATH}, fn.__name__,
                          fn.__defaults__, fn.__closure__)  # fmt: skip
    kernel.__module__, kernel.__qualname__ = fn.__module__, fn.__qualname__
    return kernel


#: Each law's slip torque as the kernel compiles it, by the law's columns type.
_SLIP_TORQUE = {
    law.columns: register_jitable(**_OPTIONS)(_with_kernel_math(law.slip_torque))
    for law in LAWS.values()
}
_registered: set = set()  # one registration a function (tops share base.first_state, ...)
for _top in TOPS.values():
    for _fn in (_top.speed, _top.rates, _top.motor_torque, _top.reference, *_top.helpers):
        if _fn not in _registered:
            register_jitable(**_OPTIONS)(_fn)
            _registered.add(_fn)
    if _top.modes is not None:
        _m = _top.modes
        for _fn in (_m.start, _m.rates, _m.motor_torque, _m.residual, _m.switch, _m.settle,
                    *_m.helpers):  # fmt: skip
            if _fn not in _registered:  # the tops' modes share drillmc.tops.clip's
                register_jitable(**_OPTIONS)(_fn)
                _registered.add(_fn)

_LAW_OF = {law.columns: law for law in LAWS.values()}
_TOP_OF = {top.columns: top for top in TOPS.values()}
#: The tops with modes by their modes' columns type.
_MODES_OF = {top.modes.columns: top for top in TOPS.values() if top.modes is not None}
_TOP_OF.update(_MODES_OF)
# numba's parallel loops rebuild a named tuple argument by its class's name: two of one name
# (two modules' ``Columns``) would be confused there, so each law's and top's is its own.
_NAMES = [cls.__name__ for cls in (*_LAW_OF, *_TOP_OF)]
if len(set(_NAMES)) != len(_NAMES):
    raise ImportError(f"the laws' and tops' columns tuples must have distinct class names: "
                      f"{sorted(_NAMES)}")  # fmt: skip


def _modes(columns_type):
    """The top's :class:`~drillmc.tops.base.Modes` if ``columns_type`` is its modes' type."""
    top = _MODES_OF.get(getattr(columns_type, "instance_class", None))
    return None if top is None else top.modes


def _owner(registry: dict, columns_type, what: str):
    cls = getattr(columns_type, "instance_class", None)
    if cls not in registry:
        raise TypeError(f"{columns_type} is not the columns tuple of a registered {what}")
    return registry[cls]


def law_torque(law, p, x, A, B):
    """The law's slip torque at ``x = s * w`` [N m] (:attr:`drillmc.laws.base.Law.slip_torque`)."""
    raise NotImplementedError("compiled code only")


# Where the law's or the top's function takes the overload's own arguments, the overload returns
# it (``strict=False``: the arguments' names differ) rather than a lambda that forwards to it,
# which was one more function for numba to type and lower at every call site's kind.
@overload(law_torque, jit_options=_OPTIONS, strict=False)
def _law_torque(law, p, x, A, B):
    return _SLIP_TORQUE[_owner(_LAW_OF, law, "law").columns]


def top_speed(top, p, x, ref):
    """The top's speed [rad/s] (:attr:`drillmc.tops.base.Top.speed`)."""
    raise NotImplementedError("compiled code only")


@overload(top_speed, jit_options=_OPTIONS, strict=False)
def _top_speed(top, p, x, ref):
    return _owner(_TOP_OF, top, "top").speed


def top_rates(top, p, x, ref, dref, S_1, mode):
    """The rates of the top's state ``x`` in ``mode``, a tuple
    (:attr:`drillmc.tops.base.Top.rates`, or :attr:`drillmc.tops.base.Modes.rates`); ``dref``
    the reference speed's rate [rad/s^2]."""
    raise NotImplementedError("compiled code only")


@overload(top_rates, jit_options=_OPTIONS, strict=False)
def _top_rates(top, p, x, ref, dref, S_1, mode):
    modes = _modes(top)
    if modes is not None:
        return modes.rates
    fn = _owner(_TOP_OF, top, "top").rates
    return lambda top, p, x, ref, dref, S_1, mode: fn(top, p, x, ref, S_1)


# The top's state as a tuple of its rows' values, one reader per number of states: a tuple stays
# in registers, where a view of the rows (W[row, 2N : 2N + m]) cost the chain kernel 15 % of its
# rate (each view a reference count and a barrier to LLVM's alias analysis).
def _read0(W, row, i):
    return ()


def _read1(W, row, i):
    return (W[row, i],)


def _read2(W, row, i):
    return (W[row, i], W[row, i + 1])


def _read3(W, row, i):
    return (W[row, i], W[row, i + 1], W[row, i + 2])


def _read4(W, row, i):
    return (W[row, i], W[row, i + 1], W[row, i + 2], W[row, i + 3])


def _read5(W, row, i):
    return (W[row, i], W[row, i + 1], W[row, i + 2], W[row, i + 3], W[row, i + 4])


def _read6(W, row, i):
    return (W[row, i], W[row, i + 1], W[row, i + 2], W[row, i + 3], W[row, i + 4],
            W[row, i + 5])  # fmt: skip


def _read7(W, row, i):
    return (W[row, i], W[row, i + 1], W[row, i + 2], W[row, i + 3], W[row, i + 4],
            W[row, i + 5], W[row, i + 6])  # fmt: skip


def _read8(W, row, i):
    return (W[row, i], W[row, i + 1], W[row, i + 2], W[row, i + 3], W[row, i + 4],
            W[row, i + 5], W[row, i + 6], W[row, i + 7])  # fmt: skip


_READERS = (_read0, _read1, _read2, _read3, _read4, _read5, _read6, _read7, _read8)
assert len(_READERS) == MAX_STATES + 1
for _fn in _READERS:
    register_jitable(**_OPTIONS)(_fn)


def top_state(top, W, row, n):
    """The top's state at ``W[row]``: its rows after the chain's ``2N`` as a tuple, one value
    for each of :attr:`drillmc.tops.base.Top.states`."""
    raise NotImplementedError("compiled code only")


@overload(top_state, jit_options=_OPTIONS)
def _top_state(top, W, row, n):
    read = _READERS[len(_owner(_TOP_OF, top, "top").states)]
    return lambda top, W, row, n: read(W, row, 2 * n)


def top_store(top, W, row, n, dx):
    """Write the tuple ``dx`` (the top's rates, :func:`top_rates`) into the top's rows of
    ``W[row]``."""
    raise NotImplementedError("compiled code only")


@overload(top_store, jit_options=_OPTIONS)
def _top_store(top, W, row, n, dx):
    if not _owner(_TOP_OF, top, "top").states:
        return lambda top, W, row, n, dx: None

    def store(top, W, row, n, dx):
        for i in range(len(dx)):
            W[row, 2 * n + i] = dx[i]

    return store


# The same across lanes (:mod:`drillmc.kernel.chain_rates`): a lane array ``W[row, column, lane]``,
# the lane ``l`` read as one sample's row.
def _lane0(W, row, i, j):
    return ()


def _lane1(W, row, i, j):
    return (W[row, i, j],)


def _lane2(W, row, i, j):
    return (W[row, i, j], W[row, i + 1, j])


def _lane3(W, row, i, j):
    return (W[row, i, j], W[row, i + 1, j], W[row, i + 2, j])


def _lane4(W, row, i, j):
    return (W[row, i, j], W[row, i + 1, j], W[row, i + 2, j], W[row, i + 3, j])


def _lane5(W, row, i, j):
    return (W[row, i, j], W[row, i + 1, j], W[row, i + 2, j], W[row, i + 3, j],
            W[row, i + 4, j])  # fmt: skip


def _lane6(W, row, i, j):
    return (W[row, i, j], W[row, i + 1, j], W[row, i + 2, j], W[row, i + 3, j],
            W[row, i + 4, j], W[row, i + 5, j])  # fmt: skip


def _lane7(W, row, i, j):
    return (W[row, i, j], W[row, i + 1, j], W[row, i + 2, j], W[row, i + 3, j],
            W[row, i + 4, j], W[row, i + 5, j], W[row, i + 6, j])  # fmt: skip


def _lane8(W, row, i, j):
    return (W[row, i, j], W[row, i + 1, j], W[row, i + 2, j], W[row, i + 3, j],
            W[row, i + 4, j], W[row, i + 5, j], W[row, i + 6, j], W[row, i + 7, j])  # fmt: skip


_LANE_READERS = (_lane0, _lane1, _lane2, _lane3, _lane4, _lane5, _lane6, _lane7, _lane8)
assert len(_LANE_READERS) == MAX_STATES + 1
for _fn in _LANE_READERS:
    register_jitable(**_OPTIONS)(_fn)


def top_state_lane(top, W, row, n, j):
    """:func:`top_state` of lane ``l`` of the lane array ``W[row, column, lane]``."""
    raise NotImplementedError("compiled code only")


@overload(top_state_lane, jit_options=_OPTIONS)
def _top_state_lane(top, W, row, n, j):
    read = _LANE_READERS[len(_owner(_TOP_OF, top, "top").states)]
    return lambda top, W, row, n, j: read(W, row, 2 * n, j)


def top_store_lane(top, W, row, n, j, dx):
    """:func:`top_store` into lane ``l`` of the lane array ``W[row, column, lane]``."""
    raise NotImplementedError("compiled code only")


@overload(top_store_lane, jit_options=_OPTIONS)
def _top_store_lane(top, W, row, n, j, dx):
    if not _owner(_TOP_OF, top, "top").states:
        return lambda top, W, row, n, j, dx: None

    def store(top, W, row, n, j, dx):
        for i in range(len(dx)):
            W[row, 2 * n + i, j] = dx[i]

    return store


def top_mode_lane(top, W, row, j):
    """:func:`top_mode_in` of lane ``l`` of the lane array ``W[row, column, lane]``."""
    raise NotImplementedError("compiled code only")


@overload(top_mode_lane, jit_options=_OPTIONS)
def _top_mode_lane(top, W, row, j):
    if _modes(top) is not None:
        return lambda top, W, row, j: W[row, W.shape[1] - 1, j]
    return lambda top, W, row, j: None


def top_motor_torque(top, p, x, ref, S_1, mode):
    """The torque driving the top in ``mode`` [N m] (:attr:`drillmc.tops.base.Top.motor_torque`,
    or :attr:`drillmc.tops.base.Modes.motor_torque`)."""
    raise NotImplementedError("compiled code only")


@overload(top_motor_torque, jit_options=_OPTIONS, strict=False)
def _top_motor_torque(top, p, x, ref, S_1, mode):
    modes = _modes(top)
    if modes is not None:
        return modes.motor_torque
    fn = _owner(_TOP_OF, top, "top").motor_torque
    return lambda top, p, x, ref, S_1, mode: fn(top, p, x, ref, S_1)


def top_switches(top):
    """The top has modes to track (a compile-time constant of the columns type)."""
    raise NotImplementedError("compiled code only")


@overload(top_switches, jit_options=_OPTIONS)
def _top_switches(top):
    if _modes(top) is not None:
        return lambda top: True
    return lambda top: False


def top_string(top, S_1, dS, c_1):
    """What a top's mode functions take of the string: ``S_1`` [N m], or for a top whose
    :class:`~drillmc.tops.base.Modes` declare ``string_rate``, ``(S_1, dS, c_1)``."""
    raise NotImplementedError("compiled code only")


@overload(top_string, jit_options=_OPTIONS)
def _top_string(top, S_1, dS, c_1):
    modes = _modes(top)
    if modes is not None and modes.string_rate:
        return lambda top, S_1, dS, c_1: (S_1, dS, c_1)
    return lambda top, S_1, dS, c_1: S_1


def top_string_rate(top):
    """The top's mode functions take the string's torque rate (a compile-time constant)."""
    raise NotImplementedError("compiled code only")


@overload(top_string_rate, jit_options=_OPTIONS)
def _top_string_rate(top):
    modes = _modes(top)
    if modes is not None and modes.string_rate:
        return lambda top: True
    return lambda top: False


def top_mode_in(top, W, row):
    """The top's mode at the state ``W[row]`` (its last column) for a top with modes; ``None``,
    read from nowhere, for any other, so that its stages carry no mode at all (an unused
    argument through every stage cost the plain top ~4 % of its rate)."""
    raise NotImplementedError("compiled code only")


@overload(top_mode_in, jit_options=_OPTIONS)
def _top_mode_in(top, W, row):
    if _modes(top) is not None:
        return lambda top, W, row: W[row, W.shape[1] - 1]
    return lambda top, W, row: None


def top_mode_start(top, p, x, ref, dref, S_1):
    """The top's mode at ``t = 0`` (:attr:`drillmc.tops.base.Modes.start`; ``0`` without)."""
    raise NotImplementedError("compiled code only")


@overload(top_mode_start, jit_options=_OPTIONS, strict=False)
def _top_mode_start(top, p, x, ref, dref, S_1):
    modes = _modes(top)
    if modes is None:
        return lambda top, p, x, ref, dref, S_1: 0.0
    return modes.start


def top_mode_residual(top, p, x, ref, dref, S_1, mode, which):
    """The residual of the mode's switch ``which`` (:attr:`drillmc.tops.base.Modes.residual`;
    ``-1``, never, without modes)."""
    raise NotImplementedError("compiled code only")


@overload(top_mode_residual, jit_options=_OPTIONS, strict=False)
def _top_mode_residual(top, p, x, ref, dref, S_1, mode, which):
    modes = _modes(top)
    if modes is None:
        return lambda top, p, x, ref, dref, S_1, mode, which: -1.0
    return modes.residual


def top_mode_switch(top, p, x, ref, dref, S_1, mode, which):
    """The mode entered at the switch ``which`` (:attr:`drillmc.tops.base.Modes.switch`; ``0``
    without modes)."""
    raise NotImplementedError("compiled code only")


@overload(top_mode_switch, jit_options=_OPTIONS, strict=False)
def _top_mode_switch(top, p, x, ref, dref, S_1, mode, which):
    modes = _modes(top)
    if modes is None:
        return lambda top, p, x, ref, dref, S_1, mode, which: 0.0
    return modes.switch


def top_mode_settle(top, p, x, ref, dref, S_1, mode):
    """The mode at an interval's start (:attr:`drillmc.tops.base.Modes.settle`; ``0`` without
    modes)."""
    raise NotImplementedError("compiled code only")


@overload(top_mode_settle, jit_options=_OPTIONS, strict=False)
def _top_mode_settle(top, p, x, ref, dref, S_1, mode):
    modes = _modes(top)
    if modes is None:
        return lambda top, p, x, ref, dref, S_1, mode: 0.0
    return modes.settle


def top_reference(top, p):
    """The top's constant reference speed [rad/s] (:attr:`drillmc.tops.base.Top.reference`)."""
    raise NotImplementedError("compiled code only")


@overload(top_reference, jit_options=_OPTIONS, strict=False)
def _top_reference(top, p):
    return _owner(_TOP_OF, top, "top").reference


@intrinsic
def lane_row(typingctx, P, j):
    """Row ``j`` of the 2-D array ``P`` (a group's parameter rows), the 1-D array a law's or a
    top's function reads its parameters from, borrowed: it holds no reference to ``P``'s memory
    (``P`` outlives it), so that taking it inside a loop over lanes costs no reference count,
    which LLVM cannot vectorise past (``P[j]``, a view, increments one per lane and stage)."""
    if not (isinstance(P, types.Array) and P.ndim == 2 and isinstance(j, types.Integer)):
        return None
    # a C-contiguous matrix's row is contiguous: the type of ``P[j]``, so that the laws' and the
    # tops' functions compile once for the lanes and the exact path
    row_type = types.Array(P.dtype, 1, "C" if P.layout == "C" else "A")

    def codegen(context, builder, signature, args):
        matrix = context.make_array(signature.args[0])(context, builder, args[0])
        shape = cgutils.unpack_tuple(builder, matrix.shape)
        strides = cgutils.unpack_tuple(builder, matrix.strides)
        index = context.cast(builder, args[1], signature.args[1], types.intp)
        zero = context.get_constant(types.intp, 0)
        data = cgutils.get_item_pointer2(context, builder, matrix.data, shape, strides,
                                         signature.args[0].layout, [index, zero])  # fmt: skip
        row = context.make_array(row_type)(context, builder)
        context.populate_array(row, data=data, shape=cgutils.pack_array(builder, [shape[1]]),
                               strides=cgutils.pack_array(builder, [strides[1]]),
                               itemsize=matrix.itemsize, meminfo=None)  # fmt: skip
        return row._getvalue()

    return row_type(P, j), codegen

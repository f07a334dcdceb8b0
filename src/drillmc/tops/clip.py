"""The modes of a controller whose command is clipped at a torque limit ``L`` (``pi``,
``soft_speed``, ``z_torque``; docs/spec.md section 7): the decisions at the limit, which depend
on the top only through the rates ``(a, b)`` of ``sigma q`` there, ``q`` the command before the
limit and ``sigma = +-1`` the limit's side (``a`` along the clipped motion, ``b`` along the
free one; each top works them out from its own equations).

- free (mode ``FREE``) while ``|q| < L``; clipped at ``sigma L`` (mode ``sigma CLIPPED``, the
  integral held) while ``sigma q > L``; held at ``sigma L`` (mode ``sigma HELD``, the integral
  moving so that ``q`` stays at the limit) where neither is consistent there (``a <= 0 <= b``:
  the Filippov solution).

Plain numeric functions, compiled into the kernel with each top's modes (ordinary Python
besides: no numba here).
"""

from __future__ import annotations

#: The modes' codes: free, clipped at +-L (``+-CLIPPED``), held at +-L (``+-HELD``).
FREE, CLIPPED, HELD = 0.0, 1.0, 2.0
MODES = {"free": FREE, "clipped": CLIPPED, "held": HELD}


def side(mode: float) -> float:
    """The limit's side ``sigma`` of a clipped or held mode (or of a command's sign)."""
    return 1.0 if mode > 0.0 else -1.0


def decided(a: float, b: float, mode: float, sigma: float) -> float:
    """The mode at the limit ``sigma q = L`` that the rates there ask for; where both motions
    leave the limit, ``mode`` (the one it is in)."""
    if a < 0.0 and b < 0.0:
        return FREE
    if a > 0.0 and b > 0.0:
        return sigma * CLIPPED
    if a <= 0.0 <= b:
        return sigma * HELD
    return mode


def entered(a: float, b: float, mode: float, sigma: float) -> float:
    """The mode a free or clipped ``mode`` enters where its switch at ``sigma L`` fires: held
    if ``a <= 0 <= b``, else clipped (arriving free) or free (arriving clipped)."""
    if a <= 0.0 <= b:
        return sigma * HELD
    return sigma * CLIPPED if mode == FREE else FREE


def left_held(mode: float, which: int) -> float:
    """The mode a held ``mode`` leaves into at its switch ``which``: clipped where ``a`` rises
    through 0 (``which`` 0), free where ``b`` falls through 0 (1)."""
    return side(mode) * CLIPPED if which == 0 else FREE


def switch_side(mode: float, which: int) -> float:
    """The limit's side of the switch ``which`` of ``mode``: a free mode's ``+L`` (0) or ``-L``
    (1), a clipped one's own."""
    return side(mode) if mode != FREE else (1.0 if which == 0 else -1.0)


#: What a top's modes compile of this module (:attr:`drillmc.tops.base.Modes.helpers`).
HELPERS = (side, decided, entered, left_held, switch_side)

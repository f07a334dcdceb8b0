"""What the integration can follow: a step that RK4 keeps stable over the configured values
(near zero bit speed and, for a chain, its linear part), rates within floating point, and an
initial state that the kernel can integrate without overflow.

Each is checked over every parameter's range (:attr:`~drillmc.config.kinds.ParameterKind.bounds`),
so that a run is refused before it starts rather than writing NaN for its samples.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..models.chain import PAPER, Chain
from .kinds import Parameter, ParameterKind
from .values import _describe, _number


def growth_rate_bound(parameters: Mapping[str, ParameterKind]) -> float:
    """The largest near-zero-speed growth rate over the configured values [1/s].

    ``lambda = (gamma_b * (T_sb - T_cb) - c - c_b) / J_b`` (docs/spec.md section 5): the negative
    damping of the decaying slip torque at small ``|w|``, maximised over every parameter's range.

    Parameters
    ----------
    parameters
        Every model parameter by name, as its kind; when all four friction torques list their
        values sample by sample (a parameter table), the torque gap is taken row by row.
    """
    lo = {n: p.bounds[0] for n, p in parameters.items()}
    hi = {n: p.bounds[1] for n, p in parameters.items()}
    gap = max(hi["T_sb1"] - lo["T_cb1"], hi["T_sb2"] - lo["T_cb2"])
    listed = {n: parameters[n].sample_values for n in ("T_sb1", "T_cb1", "T_sb2", "T_cb2")}
    if all(values is not None for values in listed.values()):  # paired sample by sample
        gap = float(
            max(
                np.max(listed["T_sb1"] - listed["T_cb1"]),
                np.max(listed["T_sb2"] - listed["T_cb2"]),
            )
        )
    net = hi["gamma_b"] * gap - lo["c"] - lo["c_b"]
    return max(net, 0.0) / lo["J_b"]


def _check_step_size(
    parameters: dict[str, Parameter],
    dt: float,
    refine: int,
    refine_speed: float,
    model: Chain = PAPER,
    keys: Mapping[str, str] | None = None,
) -> None:
    """Refuse a step too large for RK4: near zero bit speed (the friction's negative damping),
    and for a chain beyond the stability limit of its linear part, naming its stiffest term
    by the user's keys (``keys``: where each parameter was given, by name; by default
    ``parameters.<name>``); a term beyond floating point is refused keyed by where it was
    given."""
    if model.paper:
        rate = growth_rate_bound(parameters)
    else:
        rate = model.growth_rate_bound({n: p.bounds for n, p in parameters.items()})
    h = dt / refine if refine_speed > 0 else dt
    if rate * h > 1.0:
        largest = (refine if refine_speed > 0 else 1) / rate
        raise ConfigError(
            "simulation.dt",
            f"{dt} s is too large for RK4 near zero bit speed: the growth rate there reaches "
            f"{rate:.4g} 1/s over the configured values, and the step used there "
            f"(dt/{refine if refine_speed > 0 else 1}) must keep rate * step <= 1; "
            f"the largest allowed dt is {largest:.4g} s",
        )
    # the linear part's stability, the paper's model's too (its damping over the bit's inertia:
    # c = 10 N m s/rad at dt = 0.01 s is past it, and every sample left the finite range)
    keys = {} if keys is None else keys
    bounds = {n: p.bounds for n, p in parameters.items()}
    _check_finite_rates(parameters, model, keys)
    stable = model.stable_step(bounds)
    if dt > stable:
        values = model.stiffest(bounds)
        named = _named_term(values, keys)
        rate, names, what = max(model.rate_terms(values))
        formula = model.law.zero_slope_term[1] if model.law.zero_slope_term else ""
        raise ConfigError(
            "simulation.dt",
            f"{dt} s is beyond RK4's stability limit for this string: its fastest linear "
            f"mode over the configured values needs dt <= {stable:.4g} s; the stiffest "
            f"term is the {what} {named(names[0])}{_over(names, named)}, about {rate:.4g} 1/s "
            f"({_stiff_hint(what, keys.get(names[0], f'parameters.{names[0]}'), formula)}, or "
            "lower simulation.dt)",
        )


def _named_term(values: Mapping[str, float], keys: Mapping[str, str]):
    """``name = value (the user's key)`` of a parameter, for a message."""

    def named(name: str) -> str:
        return f"{name} = {values[name]:.4g} ({keys.get(name, f'parameters.{name}')})"

    return named


def _over(names: tuple[str, ...], named) -> str:
    """`` over the inertia J_1 = ...`` of a term with inertias (a filter's has none)."""
    return f" over the inertia {', '.join(named(n) for n in names[1:])}" if names[1:] else ""


def _check_finite_rates(
    parameters: dict[str, Parameter], model: Chain, keys: Mapping[str, str] | None = None
) -> None:
    """Refuse a chain whose linear rates (a stiffness or damping over an inertia) are beyond
    floating point at the configured values' stiffest corner, keyed by where the term was
    given: no integration, step check or mode analysis can use them."""
    keys = {} if keys is None else keys
    values = model.stiffest({n: p.bounds for n, p in parameters.items()})
    named = _named_term(values, keys)
    for rate, names, what in model.rate_terms(values):
        if not math.isfinite(rate):
            raise ConfigError(
                keys.get(names[0], f"parameters.{names[0]}"),
                f"the {what} {named(names[0])}{_over(names, named)} gives a rate of "
                f"{rate} 1/s, beyond floating point; the string's values must "
                "keep each ratio within about 1e300",
            )


def _stiff_hint(what: str, key: str, formula: str = "") -> str:
    """What would make the stiffest term of a chain (:meth:`~drillmc.models.chain.Chain.
    rate_terms`) slower, in a step-size error's words (``formula``: the law's slope at zero
    speed, :attr:`~drillmc.laws.base.Law.zero_slope_term`)."""
    if what == "spring" and key.startswith("string.sections["):
        return f"cut {key} in fewer segments (its n)"
    if what == "spring":
        return f"soften {key} or raise the inertias it joins"
    if what == "gain":
        return f"lower {key}"
    if what == "law":
        return f"soften the law's slope at zero speed, {formula}"
    if what == "filter":
        return f"raise {key}, the filter's time constant"
    return f"lower {key} or raise the inertias it acts on"


def _initial_state(value: Any, model: Chain) -> tuple[float, ...]:
    """``drive.initial_state``: ``()``, or a chain's state vector, one number a row."""
    key = "drive.initial_state"
    if not isinstance(value, list | tuple):
        raise ConfigError(key, f"expected a list of numbers, got {_describe(value)}")
    if not value:
        return ()
    if model.paper:
        raise ConfigError(
            key,
            "is a chain's state; the paper's model starts from "
            "drive.initial_bit_speed and drive.initial_twist",
        )
    if len(value) != model.n_state:
        raise ConfigError(
            key,
            f"has {len(value)} numbers; the model's state has "
            f"{model.n_state} (twists, speeds, the top's rows)",
        )
    return tuple(_number(key, v) for v in value)


#: The largest magnitude of an initial state's entry whatever the model: squares of the state
#: (the field law's ``a_3 w^2``, the analysis's mean squares) stay finite below it.
MAX_STATE = 1e150


def state_limit(parameters: Mapping[str, ParameterKind], model: Chain, dt: float) -> float:
    """The largest magnitude of an initial state's entry that the kernel's RK4 can integrate
    without overflow [rad, rad/s]: with ``a`` the largest absolute row sum of the linear part
    (:meth:`~drillmc.models.chain.Chain.linear_rates`) at the stiffest configured corner, each
    stage of a step is at most ``a (1 + a dt)^3 |y|`` and each stage's state ``(1 + a dt)^4
    |y|`` (plus the bounded torques), so ``|y| <= 1e300 / (max(1, a) (1 + a dt)^4)`` keeps
    every intermediate below 1e300 of float64's 1.8e308; and at most :data:`MAX_STATE`."""
    values = model.stiffest({n: p.bounds for n, p in parameters.items()})
    with np.errstate(all="ignore"):
        a = float(np.abs(model.linear_rates(values)).sum(axis=1).max())
        limit = 1e300 / (max(1.0, a) * (1.0 + a * dt) ** 4)
    return min(MAX_STATE, limit) if math.isfinite(limit) else 0.0


def _check_initial_state(
    state: tuple[float, ...],
    bit_speed: float,
    twist: float,
    parameters: Mapping[str, ParameterKind],
    model: Chain,
    dt: float,
) -> None:
    """Refuse an initial state the kernel cannot integrate (:func:`state_limit`): a run of it
    would write NaN for every sample."""
    limit = state_limit(parameters, model, dt)
    given = [("drive.initial_state", i, v) for i, v in enumerate(state)] or [
        ("drive.initial_bit_speed", None, bit_speed),
        ("drive.initial_twist", None, twist),
    ]
    for key, i, value in given:
        if abs(value) > limit:
            which = f"entry {i} ({value!r})" if i is not None else repr(value)
            raise ConfigError(
                key,
                f"{which} is beyond what the kernel can integrate: each "
                f"entry must be at most {limit:.3g} in magnitude [rad, rad/s], "
                "where RK4's stages at this model's rates and the state's squares "
                "stay within float64",
            )

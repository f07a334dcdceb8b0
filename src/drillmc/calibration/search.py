"""The global fit: differential evolution over the search bounds, each generation one ensemble,
``restarts`` independent searches, the best polished by L-BFGS-B (its gradient one ensemble
too); the constant-friction yardstick; the fitted configuration.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..config import Config, check_seed, config_from_dict
from ..errors import ConfigError
from ..schema import PARAMETER_INDEX, PARAMETER_NAMES
from .definition import (
    BOUNDS,
    Problem,
    _from_search,
    chain_state,
    default_bounds,
    initial_twist,
    parameter_rows,
    simulate,
)
from .objective import Terms, cost, cost_terms

#: Differential evolution: candidates per parameter, generations at most (the rig's fit stops
#: by about 160), the spread of the population's costs, relative to their mean, at which it
#: stops earlier, and its crossover probability (0.9: the parameters are strongly correlated;
#: 0.7 stalled the synthetic recovery at 10 times its cost).
POPULATION = 15


GENERATIONS = 200


#: Most independent searches a fit may make (:func:`fit`'s ``restarts``).
MAX_RESTARTS = 16


TOLERANCE = 1e-4


RECOMBINATION = 0.9


#: scipy's mutation strategy: the best candidate plus a scaled difference of two others (the
#: rig's two-inertia model has two minima; ``benchmarks.rig_search`` compares strategies).
STRATEGY = "best1bin"


@dataclass(frozen=True)
class Fit:
    """A fitted candidate."""

    x: np.ndarray
    """Search coordinates."""
    values: dict[str, float]
    """The fitted parameters in their units."""
    cost: float
    terms: Terms
    generations: int
    evaluations: int
    population: int = 0
    """Candidates a generation of the search (0: none searched)."""
    searches: tuple[float, ...] = ()
    """Each independent search's best cost, before the polish (:func:`fit`'s ``restarts``)."""


def random_state(seed: int) -> np.random.RandomState:
    """The legacy generator the search and the sampler's moves draw from, for any seed from 0 to
    2**64 - 1 (:func:`drillmc.config.check_seed`): Mersenne Twister seeded with the seed itself
    when it fits 32 bits (the stream drillmc 0.6.0 gave those seeds, so their fits are
    reproduced), else with its two 32-bit words, low first (a key of two words: a stream of its
    own).

    Raises
    ------
    ConfigError
        Keyed ``seed``: not a whole number from 0 to 2**64 - 1.
    """
    seed = check_seed("seed", seed)
    return np.random.RandomState(seed if seed < 2**32 else [seed & 0xFFFFFFFF, seed >> 32])


def restart_state(seed: int, restart: int) -> np.random.RandomState:
    """The generator of search ``restart`` of a fit seeded ``seed``: :func:`random_state` for
    the first (0), so that a fit of one search is 0.9.0's; for the others Mersenne Twister
    seeded with the key ``[low word, high word, restart]``, a stream of its own."""
    if restart == 0:
        return random_state(seed)
    seed = check_seed("seed", seed)
    return np.random.RandomState([seed & 0xFFFFFFFF, seed >> 32, restart])


def fit(
    prob: Problem,
    *,
    seed: int = 0,
    generations: int | None = None,
    population: int = POPULATION,
    progress: Callable[[int], None] | None = None,
    restarts: int = 1,
    strategy: str = STRATEGY,
) -> Fit:
    """The global fit: differential evolution over the search bounds, each generation's
    candidates one ensemble (``vectorized=True``, ``updating="deferred"``), ``restarts``
    independent searches (:func:`restart_state`: the first is the seed's own stream), then the
    best of them polished by L-BFGS-B from its best candidate, each gradient (central
    differences) one ensemble too (:func:`polish`).

    ``progress`` is called with the number of candidates of each ensemble, the search's
    generations and the polish's gradients: :func:`budget` in all at most; ``generations`` at
    most (``None``: :data:`GENERATIONS`); ``strategy`` scipy's (:data:`STRATEGY`).
    """
    generations = GENERATIONS if generations is None else generations
    from scipy.optimize import differential_evolution  # noqa: PLC0415

    evaluations, members = 0, []

    def population_cost(xt: np.ndarray) -> np.ndarray:  # (d, S) -> (S,)
        nonlocal evaluations
        values = cost(prob, xt.T)
        evaluations += xt.shape[1]
        members.append(xt.shape[1])
        if progress is not None:
            progress(xt.shape[1])
        return np.where(np.isfinite(values), values, 1e30)

    check_restarts(restarts)
    results = [
        differential_evolution(
            population_cost,
            prob.search_bounds,
            vectorized=True,
            updating="deferred",
            popsize=population,
            maxiter=generations,
            seed=restart_state(seed, r),
            tol=TOLERANCE,
            atol=0.0,
            mutation=(0.5, 1.0),
            recombination=RECOMBINATION,
            init=start_design(prob),
            polish=False,
            strategy=strategy,
        )
        for r in range(restarts)
    ]
    result = min(results, key=lambda r: r.fun)  # the first of equals
    x, polished = polish(prob, result.x, population_cost)
    best = _fit_at(prob, x if polished < result.fun else result.x, result.nit, evaluations)
    return replace(best, population=members[0], searches=tuple(float(r.fun) for r in results))


def check_restarts(restarts: int) -> int:
    """``restarts``, a whole number from 1 to :data:`MAX_RESTARTS`.

    Raises
    ------
    ConfigError
        Keyed ``restarts``: anything else.
    """
    if (
        isinstance(restarts, bool)
        or not isinstance(restarts, int)
        or not 1 <= restarts <= MAX_RESTARTS
    ):
        raise ConfigError(
            "restarts", f"{restarts!r} is not a whole number from 1 to {MAX_RESTARTS}"
        )
    return restarts


def fitted_sensors(prob: Problem, result: Fit) -> dict[str, float]:
    """The sensor parameters ``result`` fitted, by name [their units] (none fitted: ``{}``)."""
    return {n: v for n, v in result.values.items() if n in prob.config.sensors.names}


def generation_size(prob: Problem, population: int = POPULATION) -> int:
    """The candidates of each of :func:`fit`'s generations, as scipy builds its population:
    ``population`` a parameter (at least 5), rounded up to a power of two for Sobol' points
    (:func:`start_design`: the paper model's 7 parameters make 128, not 105)."""
    size = max(5, population * max(1, len(prob.names)))
    return 1 << (size - 1).bit_length() if start_design(prob) == "sobol" else size


def budget(
    prob: Problem,
    *,
    generations: int | None = None,
    population: int = POPULATION,
    restarts: int = 1,
) -> int:
    """The most candidates :func:`fit` evaluates (and reports to its ``progress``): each of
    its ``restarts`` searches' first population and one a generation (:func:`generation_size`),
    and the polish's :data:`POLISH_EVALUATIONS` ensembles of ``2 d + 1``; fewer where a search
    stops early (:data:`TOLERANCE`) or the polish converges."""
    generations = GENERATIONS if generations is None else generations
    polish_size = 2 * len(prob.names) + 1
    return (
        restarts * generation_size(prob, population) * (generations + 1)
        + POLISH_EVALUATIONS * polish_size
    )


def start_design(prob: Problem) -> str:
    """The search's first population: scrambled Halton points, ``population`` candidates a
    parameter exactly (the same budget rule for every model of a comparison); the paper's
    model keeps 0.6.0's Sobol' points, whose count scipy rounds up to a power of two (128 for
    its 7 parameters, 18 a parameter), so that its fits are reproduced bit for bit."""
    return "sobol" if prob.config.model.paper else "halton"


#: The polish's central-difference step in search coordinates (a relative 1e-5 for the scale
#: parameters), its iterations at most, and its evaluations (each an ensemble of ``2 d + 1``
#: candidates) at most, a hard bound, so that a fit's candidates are bounded (:func:`budget`):
#: L-BFGS-B's line search may take several a step (the rig's fits take 21 to 70).
POLISH_STEP = 1e-5


POLISH_ITERATIONS = 200


POLISH_EVALUATIONS = 400


class _Spent(Exception):
    """The polish has made its :data:`POLISH_EVALUATIONS`."""


def polish(
    prob: Problem, x0: np.ndarray, population_cost: Callable[[np.ndarray], np.ndarray]
) -> tuple[np.ndarray, float]:
    """Local refinement of ``x0`` by L-BFGS-B within the search bounds: the cost and its
    central-difference gradient come from one ensemble of ``2 d + 1`` candidates, of which it
    evaluates :data:`POLISH_EVALUATIONS` at most (then the best point it evaluated is its
    result).

    Returns
    -------
    (x, cost)
    """
    from scipy.optimize import minimize  # noqa: PLC0415

    lo, hi = np.array(prob.search_bounds).T
    d = len(x0)
    steps = POLISH_STEP * np.maximum(1.0, np.abs(x0))
    made, best = 0, (np.asarray(x0, float), math.inf)

    def value_and_gradient(x: np.ndarray) -> tuple[float, np.ndarray]:
        nonlocal made, best
        if made >= POLISH_EVALUATIONS:
            raise _Spent
        made += 1
        points = np.tile(x, (2 * d + 1, 1))
        points[1 : d + 1] += np.diag(steps)
        points[d + 1 :] -= np.diag(steps)
        points = np.clip(points, lo, hi)
        values = population_cost(points.T)
        if values[0] < best[1]:
            best = (points[0].copy(), float(values[0]))
        span = points[1 : d + 1].diagonal() - points[d + 1 :].diagonal()
        gradient = (values[1 : d + 1] - values[d + 1 :]) / np.where(span > 0, span, 1.0)
        return float(values[0]), np.where(
            np.isfinite(gradient) & (values[0] < 1e30), gradient, 0.0
        )

    try:
        result = minimize(
            value_and_gradient,
            x0,
            jac=True,
            method="L-BFGS-B",
            bounds=list(zip(lo, hi, strict=True)),
            options={"maxiter": POLISH_ITERATIONS},
        )
    except _Spent:
        return best
    return result.x, float(result.fun)


def _fit_at(prob: Problem, x: np.ndarray, generations: int, evaluations: int) -> Fit:
    w, T = simulate(prob, x[None])
    terms = cost_terms(prob, w, T)
    values = {n: float(_from_search(n, x[j])) for j, n in enumerate(prob.names)}
    return Fit(
        x=np.asarray(x, float),
        values=values,
        cost=float(terms.total[0]),
        terms=terms,
        generations=int(generations),
        evaluations=int(evaluations),
    )


def coulomb(
    prob: Problem,
    *,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
    generations: int | None = None,
    population: int = POPULATION,
) -> Fit:
    """The best constant-friction model, the law's own (Coulomb only: ``T_sb1 = T_cb1``, so no
    decay; a law without a static torque at its :attr:`~drillmc.laws.base.Law.constant`
    values), by the same cost and search over :func:`coulomb_names`: the yardstick a decaying
    friction law has to beat (``generations``, ``population``: :func:`fit`'s; ``None``: half
    of :data:`GENERATIONS`; the docs' figures take fewer)."""
    generations = GENERATIONS // 2 if generations is None else generations
    flat = _coulomb_problem(prob)
    if not flat.names:  # nothing of the fit is left to vary (``--fit a_2``): the member as it is
        if progress is not None:
            progress(1)
        return _fit_at(flat, np.empty(0), 0, 1)
    return fit(flat, seed=seed, generations=generations, population=population, progress=progress)


def coulomb_budget(
    prob: Problem, *, generations: int | None = None, population: int = POPULATION
) -> int:
    """The most candidates :func:`coulomb` evaluates (:func:`budget` of its search; ``None``:
    half of :data:`GENERATIONS`), 1 where it has nothing to vary."""
    generations = GENERATIONS // 2 if generations is None else generations
    flat = _coulomb_problem(prob)
    return budget(flat, generations=generations, population=population) if flat.names else 1


def _coulomb_problem(prob: Problem) -> Problem:
    """:func:`coulomb`'s problem: the law's constant-friction member over
    :func:`coulomb_names`, within the fit's bounds (the defaults for a name it does not fit)."""
    model = prob.config.model
    names = coulomb_names(prob)
    limits = dict(zip(prob.names, prob.bounds, strict=True))
    defaults = BOUNDS if model.paper else default_bounds(model, prob.config)
    return replace(
        prob,
        names=names,
        bounds=tuple(limits[n] if n in limits else defaults[n] for n in names),
        coulomb_only=True,
    )


def coulomb_names(prob: Problem) -> tuple[str, ...]:
    """The parameters :func:`coulomb` fits: the fit's, less the static torque (``T_sb1``
    follows ``T_cb1``, which is fitted), the law's :attr:`~drillmc.laws.base.Law.constant` ones
    and those :attr:`~drillmc.laws.base.Law.idle` there."""
    law, index = prob.config.model.law, prob.config.model.index
    dropped = ("T_sb1", *law.idle, *(name for name, _ in law.constant))
    names = tuple(n for n in prob.names if n not in dropped)
    return names + (("T_cb1",) if "T_sb1" in index and "T_cb1" not in names else ())


def fitted_config(prob: Problem, result: Fit) -> Config:
    """The configuration of the fitted model: every parameter a plain number, the initial
    twist the fit's, driven by the record (``drillmc run`` accepts its TOML)."""
    P = parameter_rows(prob, result.x[None])[0]
    model = prob.config.model
    sensors = fitted_sensors(prob, result)
    if not model.paper:  # the chain's whole state at the break-away
        raw = prob.config.to_dict()
        raw["parameters"] = {n: float(P[j]) for j, n in enumerate(model.names)}
        if sensors:
            raw["sensors"] |= sensors
        state = chain_state(prob, P[None])[0]
        raw.setdefault("drive", {})["initial_state"] = [float(v) for v in state]
        return config_from_dict(raw, drive_values=prob.config.drive_values)
    values = {n: float(P[PARAMETER_INDEX[n]]) for n in PARAMETER_NAMES}
    parameters = {n: values[n] for n in PARAMETER_NAMES}
    raw = prob.config.to_dict()
    raw["parameters"] = parameters
    if sensors:
        raw["sensors"] |= sensors
    raw.setdefault("drive", {})["initial_twist"] = float(initial_twist(prob, P[None])[0])
    return config_from_dict(raw, drive_values=prob.config.drive_values)

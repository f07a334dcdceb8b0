"""The Bayesian posterior of a fit (``--posterior``): a Gaussian likelihood of the cost's
residuals at their independent spacing, sampled by emcee, each move one ensemble, and its
predictive envelope.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..config import check_seed
from ..measurement import low_pass
from .definition import Problem, _from_search, _to_search, simulate
from .objective import cost
from .search import Fit, random_state

#: The posterior's walkers (each move hands half of them to the kernel as one ensemble),
#: steps, of which the first third are burn-in, and thinning.
WALKERS = 64


STEPS = 1200


THIN = 10


#: Residual spacing of the likelihood: the 10 Hz filter's Nyquist interval, 1/(2 * 10 Hz).
LIKELIHOOD_SPACING = 0.05  # s


#: Posterior draws behind the predictive envelope, and its quantile levels.
PREDICTIVE_DRAWS = 200


PREDICTIVE_LEVELS = (0.005, 0.995)


@dataclass(frozen=True)
class Noise:
    """The likelihood's noise model. The cost's residuals (:func:`residuals`), weighted as in
    the cost, are independent and Gaussian with one variance, the best fit's cost ``J_best``;
    their number is the count of independent ones, ``n``: the low-passed bit speed's taken
    every :data:`LIKELIHOOD_SPACING` (the filter's Nyquist interval) and the cycle's bins. So
    ``log L = -n J / (2 J_best)``, whose mode is the fit."""

    variance: float
    """``J_best``, dimensionless (the residuals are in units of the measured signals' standard
    deviations)."""
    n: int
    """Independent residuals."""
    speed: float
    """The best fit's root-mean-square residual of the low-passed bit speed [rad/s]: the noise
    the predictive envelope adds to each draw (:func:`predictive`)."""


def residual_count(prob: Problem) -> int:
    """The likelihood's number of independent residuals over ``prob``'s window, :class:`Noise`'s
    ``n``: the low-passed bit speed's every :data:`LIKELIHOOD_SPACING` and the cycle's bins the
    record visits."""
    every = max(1, round(LIKELIHOOD_SPACING / prob.data.dt))
    return len(range(0, int(prob.in_window.sum()), every)) + int(np.isfinite(prob.cycle).sum())


def noise(prob: Problem, best: Fit) -> Noise:
    """The :class:`Noise` at ``best``."""
    return Noise(
        best.cost, residual_count(prob), float(np.sqrt(best.terms.speed[0]) * np.std(prob.speed))
    )


def log_probability(prob: Problem, X: np.ndarray, sigma: Noise) -> np.ndarray:
    """The log posterior (up to a constant) of candidates ``X`` (search coordinates): the
    likelihood of :class:`Noise` under a prior uniform in the search coordinates within the
    bounds (log-uniform for the scale parameters), ``T_sb1 >= T_cb1``, and the steps accurate
    (:func:`accurate`); ``-inf`` outside."""
    X = np.atleast_2d(X)
    lo, hi = np.array(prob.search_bounds).T
    inside = np.all((X >= lo) & (X <= hi), axis=1)
    out = np.full(len(X), -np.inf)
    if inside.any():
        J = cost(prob, X[inside])  # inf where T_sb1 < T_cb1 or inaccurate
        out[inside] = np.where(np.isfinite(J), -0.5 * sigma.n * J / sigma.variance, -np.inf)
    return out


@dataclass(frozen=True)
class Posterior:
    """Draws from the posterior (burn-in dropped, thinned)."""

    samples: np.ndarray
    """``(draws, len(names))`` in the parameters' units."""
    log_probability: np.ndarray
    """``(draws,)``."""
    acceptance: float
    """The walkers' mean acceptance fraction."""
    noise: Noise
    walkers: int
    steps: int
    thin: int


def sample_posterior(
    prob: Problem,
    best: Fit,
    *,
    seed: int = 0,
    steps: int = STEPS,
    thin: int = THIN,
    progress: Callable[[int], None] | None = None,
) -> Posterior:
    """The posterior by ``emcee``'s affine-invariant ensemble sampler, its walkers started in
    a small ball about ``best``; each move's walker set is one ensemble (``vectorize=True``).
    The first third of the ``steps`` are burn-in; every ``thin``-th step after it is kept.
    ``progress`` is called with 1 after each step, ``steps`` times in all (the command's bar;
    emcee draws none)."""
    burn_in = steps // 3
    moves = random_state(seed)
    import emcee  # noqa: PLC0415

    sigma = noise(prob, best)
    ndim = len(prob.names)
    walkers = max(WALKERS, 2 * ndim + 2)
    rng = np.random.default_rng(seed)
    lo, hi = np.array(prob.search_bounds).T
    spread = 1e-3 * (hi - lo)
    start_x = np.clip(best.x + spread * rng.standard_normal((walkers, ndim)), lo, hi)
    start_x[0] = best.x
    for _ in range(20):  # a ball about the fit, every walker where the posterior is positive
        lost = ~np.isfinite(log_probability(prob, start_x, sigma))
        if not lost.any():
            break
        spread = 0.5 * spread
        start_x[lost] = np.clip(best.x + spread * rng.standard_normal((lost.sum(), ndim)), lo, hi)
    sampler = emcee.EnsembleSampler(
        walkers, ndim, lambda X: log_probability(prob, X, sigma), vectorize=True
    )
    sampler.random_state = moves.get_state()  # reproducible moves
    for _ in sampler.sample(start_x, iterations=steps, progress=False):  # run_mcmc's loop
        if progress is not None:
            progress(1)
    chain = sampler.get_chain(discard=burn_in, thin=thin, flat=True)
    logp = sampler.get_log_prob(discard=burn_in, thin=thin, flat=True)
    values = np.column_stack([_from_search(n, chain[:, j]) for j, n in enumerate(prob.names)])
    return Posterior(
        samples=values,
        log_probability=logp,
        acceptance=float(np.mean(sampler.acceptance_fraction)),
        noise=sigma,
        walkers=walkers,
        steps=steps,
        thin=thin,
    )


def predictive(prob: Problem, post: Posterior, *, seed: int = 0) -> np.ndarray:
    """The posterior predictive envelope of the low-passed bit speed over the window:
    :data:`PREDICTIVE_LEVELS` quantiles over :data:`PREDICTIVE_DRAWS` posterior draws, each
    with the likelihood's noise added, ``(2, window samples)`` [rad/s]."""
    rng = np.random.default_rng(check_seed("seed", seed))
    pick = rng.choice(
        len(post.samples), size=min(PREDICTIVE_DRAWS, len(post.samples)), replace=False
    )
    X = np.column_stack([_to_search(n, post.samples[pick, j]) for j, n in enumerate(prob.names)])
    w, _ = simulate(prob, X)
    wf = low_pass(w, prob.data.dt)[:, prob.in_window]
    wf = wf + post.noise.speed * rng.standard_normal(wf.shape)
    return np.quantile(wf, PREDICTIVE_LEVELS, axis=0)

"""The parameter matrix: one row per Monte Carlo sample, one column per model parameter.

The whole matrix is built from the seed before any sample is integrated, so a result does not
depend on the block size, the thread count or the number of workers. Each parameter draws from
its own random stream (``SeedSequence(seed, spawn_key=(column,))``), so fixing one parameter
leaves the others' samples as they were, and the first ``n`` rows of a larger run equal a run of
``n`` samples.

With ``simulation.sampler = "sobol"`` the uniforms of the random parameters are instead the
columns of one scrambled Sobol sequence (:class:`scipy.stats.qmc.Sobol`, one dimension per random
parameter in :data:`~drillmc.config.PARAMETER_NAMES` order, scrambled from the seed): quasi-Monte
Carlo, whose means converge faster than ``1/sqrt(n)`` for smooth summaries. Its first ``n``
points are still a run of ``n`` samples; powers of two balance it best.

A column is its parameter's inverse CDF (:meth:`~drillmc.config.ParameterKind.ppf`) of the
stream's uniforms: the sampler never asks which kind a parameter is, so any object with the
methods of :class:`~drillmc.config.ParameterKind` can stand in a configuration's place.
"""

from __future__ import annotations

import numpy as np

from .config import PARAMETER_NAMES, Config


def parameter_matrix(config: Config) -> np.ndarray:
    """Sample every parameter of ``config``.

    Column ``j`` is ``config.parameters[PARAMETER_NAMES[j]].ppf(u)``, ``u`` the first
    ``config.n_samples`` uniforms on [0, 1) of the stream ``SeedSequence(config.seed,
    spawn_key=(j,))``; a fixed or tabulated parameter ignores (or only counts) its uniforms.

    Returns
    -------
    numpy.ndarray
        ``(config.n_samples, 13)`` float64, columns in :data:`~drillmc.config.PARAMETER_NAMES`
        order, in the parameters' own units.
    """
    n = config.n_samples
    matrix = np.empty((n, len(PARAMETER_NAMES)))
    sobol = _sobol(config) if config.sampler == "sobol" else {}
    for column, name in enumerate(PARAMETER_NAMES):
        u = sobol[name] if name in sobol else _stream(config.seed, column).random(n)
        matrix[:, column] = config.parameters[name].ppf(u)
    return matrix


def _sobol(config: Config) -> dict[str, np.ndarray]:
    """The scrambled Sobol uniforms of the random (not tabulated) parameters, by name."""
    import warnings  # noqa: PLC0415

    from scipy.stats import qmc  # noqa: PLC0415  (only for a quasi-Monte Carlo run)

    names = [n for n in PARAMETER_NAMES if config.parameters[n].is_random
             and config.parameters[n].sample_values is None]  # fmt: skip
    if not names:
        return {}
    # the scrambling's own stream, apart from the columns' (spawn key 13 is no column)
    rng = _stream(config.seed, len(PARAMETER_NAMES))
    try:
        engine = qmc.Sobol(d=len(names), scramble=True, rng=rng)
    except TypeError:  # scipy before 1.15 names it seed
        engine = qmc.Sobol(d=len(names), scramble=True, seed=rng)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "balance ... needs a power of 2": in the docs instead
        points = engine.random(config.n_samples)
    return {name: points[:, j] for j, name in enumerate(names)}


def _stream(seed: int, column: int) -> np.random.Generator:
    """The random stream of one column of the parameter matrix.

    Parameters
    ----------
    seed
        ``simulation.seed``, in [0, 2**128).
    column
        The parameter's column, its index in :data:`~drillmc.config.PARAMETER_NAMES`.
    """
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(column,))))

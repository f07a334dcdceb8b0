"""The parameter matrix: one row per Monte Carlo sample, one column per model parameter.

The whole matrix is built from the seed before any sample is integrated, so a result does not
depend on the block size, the thread count or the number of workers. Each parameter draws from
its own random stream (``SeedSequence(seed, spawn_key=(column,))``), so fixing one parameter
leaves the others' samples as they were, and the first ``n`` rows of a larger run equal a run of
``n`` samples.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr, ndtri

from .config import PARAMETER_NAMES, Config, Fixed, Tabulated, TruncNormal, Uniform


def parameter_matrix(config: Config) -> np.ndarray:
    """Sample every parameter of ``config``.

    Returns
    -------
    numpy.ndarray
        ``(config.n_samples, 13)`` float64, columns in :data:`~drillmc.config.PARAMETER_NAMES`
        order, in the parameters' own units.
    """
    n = config.n_samples
    matrix = np.empty((n, len(PARAMETER_NAMES)))
    for column, name in enumerate(PARAMETER_NAMES):
        p = config.parameters[name]
        if isinstance(p, Fixed):
            matrix[:, column] = p.value
        elif isinstance(p, Tabulated):
            matrix[:, column] = p.values
        else:
            u = _stream(config.seed, column).random(n)
            matrix[:, column] = _inverse_cdf(p, u)
    return matrix


def _stream(seed: int, column: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(column,))))


def _inverse_cdf(p: TruncNormal | Uniform, u: np.ndarray) -> np.ndarray:
    """Map uniforms on [0, 1) through the exact inverse CDF of ``p``."""
    if isinstance(p, Uniform):
        return p.lo + (p.hi - p.lo) * u
    a = (p.lo - p.mean) / p.std
    b = (p.hi - p.mean) / p.std
    # Work in the lower tail, where ndtr keeps its relative precision: flip a support that
    # lies above the mean.
    flip = a > 0
    if flip:
        a, b = -b, -a
    lo_cdf, hi_cdf = ndtr(a), ndtr(b)
    z = ndtri(lo_cdf + (hi_cdf - lo_cdf) * u)
    z = np.clip(z, a, b)
    if flip:
        z = -z
    return p.mean + p.std * z

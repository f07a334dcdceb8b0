"""The parameter matrix: one row per Monte Carlo sample, one column per model parameter.

The whole matrix is built from the seed before any sample is integrated, so a result does not
depend on the block size, the thread count or the number of workers. Each parameter draws from
its own random stream (``SeedSequence(seed, spawn_key=(column,))``), so fixing one parameter
leaves the others' samples as they were, and the first ``n`` rows of a larger run equal a run of
``n`` samples.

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
    for column, name in enumerate(PARAMETER_NAMES):
        u = _stream(config.seed, column).random(n)
        matrix[:, column] = config.parameters[name].ppf(u)
    return matrix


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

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

import zlib

import numpy as np

from .config import PARAMETER_NAMES, Config

#: The first word of a stream key keyed by name (a parameter beyond the paper's 13): no spawn
#: key of a paper parameter's column (0-12), nor of the Sobol scramblings (13, 14), has two
#: words, so no two streams meet.
NAMED = 0x5EED


def parameter_matrix(config: Config) -> np.ndarray:
    """The parameter matrix of ``config``: its samples, or a study's rows (:mod:`drillmc.design`).

    A sweep's cells are each :func:`samples` of the cell's configuration, stacked (common random
    numbers: the same seed in every cell); a sensitivity study's rows are :func:`saltelli_rows`.

    Returns
    -------
    numpy.ndarray
        ``(config.n_samples, n_parameters)`` float64, columns in the model's order
        (``config.model.names``; the paper's: :data:`~drillmc.config.PARAMETER_NAMES`), in the
        parameters' own units.
    """
    if config.study is None:
        return samples(config)
    return _STUDY_ROWS[config.study.kind](config)


def saltelli_uniforms(n: int, d: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``A`` and ``B``, ``(n, d)`` each: the two halves of ``n`` scrambled Sobol points in
    ``2 d`` dimensions (as :func:`scipy.stats.sobol_indices` draws them), scrambled from the
    seed's own stream (spawn key 14: no column's, nor the Sobol sampler's)."""
    engine = _sobol_engine(2 * d, _stream(seed, len(PARAMETER_NAMES) + 1))
    points = engine.random(n)
    return points[:, :d], points[:, d:]


def saltelli_stack(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The rows ``A``, ``B``, ``AB_1 .. AB_d`` (``AB_i``: ``A`` with column ``i`` of ``B``),
    ``(n (d + 2), d)``: the order :func:`drillmc.sensitivity.indices` reads them in."""
    blocks = [A, B]
    for i in range(A.shape[1]):
        AB = A.copy()
        AB[:, i] = B[:, i]
        blocks.append(AB)
    return np.concatenate(blocks)


def saltelli_rows(config: Config) -> np.ndarray:
    """A sensitivity study's rows: :func:`saltelli_stack` of :func:`saltelli_uniforms`, each
    random parameter's column through its inverse CDF, the fixed ones at their values."""
    study = config.study
    U = saltelli_stack(*saltelli_uniforms(study.base_samples, study.d, config.seed))
    matrix = np.empty((len(U), len(config.model.names)))
    for column, name in enumerate(config.model.names):
        u = U[:, study.names.index(name)] if name in study.names else np.zeros(len(U))
        matrix[:, column] = config.parameters[name].ppf(u)
    return matrix


def _grid_rows(config: Config) -> np.ndarray:
    """A sweep's rows: every cell's :func:`samples`, in the grid's order, in the columns of
    :attr:`~drillmc.config.Config.matrix_names` (NaN where a cell's kind of top has no such
    parameter). Pseudo-random columns depend on the seed, the parameter's name and the sample
    count alone, the same in every cell (and every kind of top: the same rock): drawn once."""
    names, per_cell = config.matrix_names, config.samples_per_cell
    if config.sampler == "random":
        drawn = dict(zip(config.cells[0].model.names, uniforms(config.cells[0]), strict=True))
        shared = {n: drawn.get(n) for n in names}
        shared |= {n: stream(config.seed, n).random(per_cell) for n in names if n not in drawn}
    matrix = np.full((config.n_samples, len(names)), np.nan)
    for c, cell in enumerate(config.cells):
        u = [shared[n] for n in cell.model.names] if config.sampler == "random" else None
        rows = slice(c * per_cell, (c + 1) * per_cell)
        matrix[rows, config.cell_columns(cell)] = samples(cell, u)
    return matrix


def uniforms(config: Config) -> list[np.ndarray]:
    """Each column's ``config.n_samples`` uniforms on [0, 1): the stream ``SeedSequence(
    config.seed, spawn_key=(j,))`` of column ``j``, or the random parameters' scrambled Sobol
    points with ``simulation.sampler = "sobol"``."""
    n = config.n_samples
    sobol = _sobol(config) if config.sampler == "sobol" else {}
    return [
        sobol[name] if name in sobol else stream(config.seed, name).random(n)
        for name in config.model.names
    ]


def samples(config: Config, u: list[np.ndarray] | None = None) -> np.ndarray:
    """Sample every parameter of ``config``.

    Column ``j`` is ``config.parameters[PARAMETER_NAMES[j]].ppf(u[j])``, ``u`` the columns'
    :func:`uniforms` (given, or drawn); a fixed or tabulated parameter ignores (or only counts)
    its uniforms.

    Returns
    -------
    numpy.ndarray
        ``(config.n_samples, 13)`` float64, columns in :data:`~drillmc.config.PARAMETER_NAMES`
        order, in the parameters' own units.
    """
    u = uniforms(config) if u is None else u
    matrix = np.empty((config.n_samples, len(config.model.names)))
    for column, name in enumerate(config.model.names):
        matrix[:, column] = config.parameters[name].ppf(u[column])
    return matrix


def _sobol(config: Config) -> dict[str, np.ndarray]:
    """The scrambled Sobol uniforms of the random (not tabulated) parameters, by name."""
    import warnings  # noqa: PLC0415

    names = [
        n
        for n in config.model.names
        if config.parameters[n].is_random and config.parameters[n].sample_values is None
    ]
    if not names:
        return {}
    # the scrambling's own stream, apart from the columns' (spawn key 13 is no column)
    engine = _sobol_engine(len(names), _stream(config.seed, len(PARAMETER_NAMES)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "balance ... needs a power of 2": in the docs instead
        points = engine.random(config.n_samples)
    return {name: points[:, j] for j, name in enumerate(names)}


def _sobol_engine(d: int, rng: np.random.Generator):
    from scipy.stats import qmc  # noqa: PLC0415  (only for quasi-Monte Carlo)

    try:
        return qmc.Sobol(d=d, scramble=True, rng=rng)
    except TypeError:  # scipy before 1.15 names it seed
        return qmc.Sobol(d=d, scramble=True, seed=rng)


def stream(seed: int, name: str) -> np.random.Generator:
    """The random stream of the parameter ``name``: the paper's 13 keep the stream of their
    column (``SeedSequence(seed, spawn_key=(column,))``, so a seed's paper samples are those of
    0.6.0 in every model), every other parameter one keyed by its name (``spawn_key=(NAMED,
    crc32(name))``), so adding a parameter to a model leaves every other column as it was."""
    if name in PARAMETER_NAMES:
        return _stream(seed, PARAMETER_NAMES.index(name))
    key = (NAMED, zlib.crc32(name.encode()))
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=key)))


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


#: The rows of each kind of study (:mod:`drillmc.design`), by ``study.kind``.
_STUDY_ROWS = {"sweep": _grid_rows, "sensitivity": saltelli_rows}

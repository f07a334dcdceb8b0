"""Running an ensemble: configuration -> parameter matrix -> blocks -> kernel -> store.

The parameter matrix is built whole from the seed first; it is then cut into blocks of
``config.chunk_samples`` samples (one row of HDF5 chunks each). A block is computed from its
slice of the matrix alone, so neither the thread count nor the block size changes a result, and
an interrupted run resumed later gives the same file bit for bit.

:func:`run` asks :func:`drillmc.store.open_run` what to do at the output (create, resume,
already complete, refuse) and gets a store back; an executor (:mod:`drillmc.executors`: local
threads, or Dask) computes the blocks the store lacks and the one drive loop stores them.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .config import Config
from .errors import ConfigError, DrillmcError, StoreError
from .executors import drive
from .executors.local import LocalExecutor
from .progress import Progress, given
from .resources import check_memory
from .sampling import parameter_matrix
from .store import Result, open_result, open_run
from .store.layout import check_same_run


def run(
    config: Config,
    path: str | Path | None = None,
    *,
    force: bool = False,
    resume: bool = False,
    progress: Progress | None = None,
    threads: int | None = None,
    scheduler: str | None = None,
) -> Result:
    """Run the ensemble ``config`` describes.

    Parameters
    ----------
    config
        A validated configuration (:func:`drillmc.load_config`).
    path
        An HDF5 file to write; ``None`` keeps the results in memory.
    force
        Overwrite an existing file (or an interrupted run of it).
    resume
        Continue an interrupted run of the same configuration into ``path`` (computing only the
        samples not yet written); a complete file is left as it is; no file starts the run.
    progress
        Told of the samples as they are computed (:mod:`drillmc.progress`): one piece of work
        of ``config.n_samples``, a resumed run's samples done before; the library draws no bar
        (``drillmc run``'s is :class:`drillmc.commands.common.Bar`). ``None`` (or ``False``):
        no reports.
    threads
        Numba threads for the kernel; by default numba's (``NUMBA_NUM_THREADS``, else all cores).
    scheduler
        Run the blocks on a Dask cluster: a scheduler's address, or ``local[:N]`` for a
        ``LocalCluster`` of N worker processes (:mod:`drillmc.executors.cluster`). The file is
        the same.

    Returns
    -------
    Result
        In memory, or the file opened for reading (close it, or use ``with``).

    Raises
    ------
    StoreError
        The output cannot be written, or ``resume`` finds a different run there.
    KeyboardInterrupt
        Interrupted: the block being written is finished, the file is left resumable.
    TypeError
        ``progress=True`` (drillmc 0.9's bar of its own; the library draws none).
    """
    progress = given(progress)
    if threads is not None:
        import numba  # noqa: PLC0415  (only to set the thread count)

        largest = numba.config.NUMBA_NUM_THREADS
        if not 1 <= threads <= largest:
            raise ConfigError(
                "threads",
                f"{threads} is not allowed; this machine runs 1 to {largest} "
                "kernel threads (NUMBA_NUM_THREADS)",
            )
        numba.set_num_threads(threads)
    check_memory(config, in_memory=path is None)  # before anything is allocated or started
    if scheduler is None:
        return _run(config, path, force, resume, progress, None)
    from .executors import cluster  # noqa: PLC0415  (Dask only when asked for)

    with cluster.connect(scheduler) as connection:  # before any file is made
        return _run(config, path, force, resume, progress, connection)


def run_and_analyse(
    config: Config, path: str | Path, write: Callable[[Result], Path], **options: object
) -> Path:
    """Run ``config`` into the file ``path`` (``options`` as :func:`run`'s), then write its
    analysis with ``write`` (a study's: :func:`drillmc.sweep.write`, ...); a complete run is
    not run again, its analysis is written again.

    Returns
    -------
    Path
        The analysis file.
    """
    if not options.get("force") and not options.get("resume"):
        _refuse_complete_study(config, Path(path))
    with run(config, path, **options) as result:
        return write(result)


def _refuse_complete_study(config: Config, path: Path) -> None:
    """A study's file already complete, of this very study, is refused pointing to
    ``resume`` (which writes its analysis again from it) rather than to ``force`` (which
    recomputes every sample); anything else at ``path`` is left to :func:`run`'s checks."""
    from .sidecar import sidecar_path  # noqa: PLC0415

    if not path.is_file():
        return
    try:
        with open_result(path) as result:
            if not result.complete:
                return
            check_same_run(result._file, config, path)  # noqa: SLF001
    except DrillmcError:
        return  # another run, or not one: run's own refusal says so
    kind = config.study.kind
    what = {"sensitivity": "sensitivity study"}.get(kind, kind)
    raise StoreError(
        f"{str(path)!r} is this {what}, complete; {{resume}} writes its analysis "
        f"{str(sidecar_path(path, kind))!r} again from it, without recomputing "
        "({force} recomputes every sample)",
        refers=("resume", "force"),
    )


def _run(config, path, force, resume, progress, connection) -> Result:
    opened = open_run(config, path, parameter_matrix, force=force, resume=resume)
    if opened.complete is not None:
        return opened.complete
    store = opened.store
    if connection is None:
        executor = LocalExecutor()
    else:
        from .executors.cluster import DaskExecutor  # noqa: PLC0415

        executor = DaskExecutor(*connection)
    try:
        drive(config, opened.parameters, store, executor, progress)
        store.finalize()
    finally:
        store.close()
    return store.result()

"""One place owns a run's lifecycle at an output path: create, resume, already complete, or
refuse, with every check made once, under the output's lock; and what ``drillmc info`` says of
what is at a path."""

from __future__ import annotations

import os
import shutil
import stat
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import Config
from ..errors import StoreError
from ..files import file_kind, mode_at
from ..lock import Lock, check_lock_name, holder, writer_name
from .base import Store, samples_in
from .hdf5 import HDF5Store
from .layout import CREATING, PARTIAL, check_same_run, estimated_bytes, partial_path
from .memory import MemoryStore
from .result import Result, open_result


@dataclass
class Opened:
    """What :func:`open_run` found to do: a store to fill from the parameter matrix
    ``parameters``, or the ``complete`` result already there (``--resume`` on a finished run)."""

    store: Store | None = None
    parameters: np.ndarray | None = None
    complete: Result | None = None


def open_run(
    config: Config,
    path: str | Path | None,
    sample: Callable[[Config], np.ndarray],
    *,
    force: bool = False,
    resume: bool = False,
) -> Opened:
    """Open the run of ``config`` into ``path`` (``None``: memory): the one place that decides
    between create, resume, already complete and refuse.

    Every check of what is at the output is made once, under the output's lock (taken first, so
    that a second run is told who writes, nothing else), and before the parameter matrix is
    sampled (``sample(config)``), however large.

    Raises
    ------
    StoreError
        The output cannot be written as asked (the message says why and what to do).
    """
    if path is None:
        return Opened(MemoryStore(config, P := sample(config)), P)
    path = Path(path)
    if resume and os.path.lexists(path):
        return Opened(complete=_already_complete(path, config))
    check_names(path, force=force)
    lock = Lock.acquire(path)
    try:
        if resume and os.path.lexists(path):  # finished by another run since we looked
            lock.release()
            return Opened(complete=_already_complete(path, config))
        partial = partial_path(path)
        if resume and os.path.lexists(partial):
            _check_resumable(partial)
            P = sample(config)
            return Opened(HDF5Store.resume(path, config, P, lock), P)
        preflight(path, config, force=force, locked=True)
        if force:
            partial.unlink(missing_ok=True)
        P = sample(config)
        return Opened(HDF5Store.create(path, config, P, lock), P)
    except BaseException:
        lock.release()
        raise


def _already_complete(path: Path, config: Config) -> Result:
    result = open_result(path)
    try:
        if not result.complete:
            raise StoreError(
                f"{str(path)!r} is not a complete drillmc run; use {{force}}", refers=("force",)
            )
        check_same_run(result._file, config, path)  # noqa: SLF001
    except BaseException:
        result.close()
        raise
    return result


def preflight(path: Path, config: Config, *, force: bool, locked: bool = False) -> None:
    """Every check a new run of ``config`` into ``path`` can fail, before any work is done.

    :func:`open_run` calls it under the output's lock (``locked``: the holder is us), where
    the answer cannot change under us.
    """
    check_names(path, force=force)
    partial = partial_path(path)
    writer = None if locked else holder(path)
    if writer is not None:
        raise StoreError(_being_written(path, writer))
    if os.path.lexists(partial) and not force:
        raise StoreError(
            f"an interrupted run of {str(path)!r} is in {str(partial)!r}; continue it with "
            "{resume}, or start over with {force}",
            refers=("resume", "force"),
        )
    check_space(
        path,
        estimated_bytes(config) - (partial.stat().st_size if force and partial.exists() else 0),
    )


def _being_written(path: Path, writer: dict) -> str:
    return (
        f"{str(path)!r} is being written by {writer_name(writer)}; wait for it to finish or "
        "stop it"
    )


def check_space(path: Path, needed: int) -> None:
    """Refuse a run whose file would not fit the free disk space."""
    parent = path.parent if str(path.parent) else Path(".")
    free = shutil.disk_usage(parent).free
    if needed > free:
        raise StoreError(
            f"the output needs about {needed / 1e9:.3g} GB and {str(parent)!r} has "
            f"{free / 1e9:.3g} GB free; free space, or run fewer samples, times or float32"
        )


def check_names(path: Path, *, force: bool) -> None:
    """Every name a run into ``path`` writes, looked at before any work (nothing is created):
    the output itself (:func:`check_writable`), its ``.partial`` and ``.creating`` (drillmc's
    own: replaced, never written through a link) and its lock
    (:func:`drillmc.lock.check_lock_name`), each refused in one line if the file system cannot
    hold its name or it is not a regular file."""
    check_writable(path, force=force)
    check_writable(partial_path(path), force=True)  # its own partial: replaced by --force
    check_writable(path.with_name(path.name + CREATING), force=True)
    check_lock_name(path)


def _check_resumable(partial: Path) -> None:
    """``--resume`` continues only a regular partial file of its own, never one through a link
    (it would write into the link's target)."""
    mode = mode_at(partial)
    if mode is not None and not stat.S_ISREG(mode):
        raise StoreError(
            f"cannot resume {str(partial)!r}: it is {file_kind(mode)}, not a regular file "
            "(drillmc never writes a run through one); remove it, or start over with {force}",
            refers=("force",),
        )


def check_writable(path: Path, *, force: bool) -> None:
    """Refuse an existing output without ``force`` (a dangling symbolic link included), anything
    but a regular file or a link even with it, a name the file system cannot hold, and a
    directory we cannot write into."""
    mode = mode_at(path)
    if mode is not None:
        if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
            raise StoreError(
                f"cannot write {str(path)!r}: it is {file_kind(mode)}, not a regular file; "
                "give another name ({force} replaces regular files only)",
                refers=("force",),
            )
        if not force:
            what = "a symbolic link" if stat.S_ISLNK(mode) else "exists"
            what = f"is {what}" if stat.S_ISLNK(mode) else what
            raise StoreError(
                f"{str(path)!r} {what}; use {{force}} to overwrite it", refers=("force",)
            )
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise StoreError(f"cannot write {str(path)!r}: directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise StoreError(f"cannot write {str(path)!r}: directory {str(parent)!r} is not writable")


@dataclass(frozen=True)
class OutputState:
    """What is at an output path: the file found, how far its run got, and its layout."""

    file: Path
    complete: bool
    samples_done: int
    n_samples: int
    n_times: int
    block_size: int
    blocks_left: int
    dtype: str
    chunks: tuple[int, ...] | None
    compression: str | None
    config_text: str
    writer: dict | None
    #: A study's analysis file (``MAP.sweep.h5``) that its ``--resume`` writes, what is there
    #: now (``"missing"``, ``"present"``, or why it would be refused); None: not a study.
    analysis: tuple[Path, str] | None = None

    @property
    def resume_action(self) -> str:
        """What ``drillmc run ... --resume`` (a study's command for a study) would do with it."""
        then = ""
        if self.analysis is not None:
            name, found = self.analysis
            if found not in ("missing", "present"):
                return f"refuse: {found}"
            then = (
                f"write its missing analysis {name.name}"
                if found == "missing"
                else f"write its analysis {name.name} again"
            )
        if self.complete:
            return f"{then} (the run is complete)" if then else "nothing: the run is complete"
        if self.writer is not None:
            return f"refuse: {writer_name(self.writer)} is writing it"
        left = self.n_samples - self.samples_done
        return (
            f"compute the remaining {left} samples ({self.blocks_left} blocks of "
            f"{self.block_size}), keeping the {self.samples_done} already written and verified"
            + (f", then {then}" if then else "")
        )


def output_state(
    path: str | Path,
    *,
    analysis: Callable[[Path, Config], tuple[Path, str] | None] | None = None,
) -> OutputState:
    """Describe the output ``path``: the complete file, or else the interrupted ``.partial``.

    ``analysis(output, config)`` says what a study's analysis file beside the output is
    (:func:`drillmc.sidecar.study_analysis`, given by the caller: the store reads no analysis
    file); ``None``: not looked at (:attr:`OutputState.analysis` is ``None``).

    Raises
    ------
    StoreError
        Neither exists, or the file is not a readable drillmc result.
    """
    path = Path(path)
    target = path
    if not path.exists() and not path.name.endswith(PARTIAL) and partial_path(path).exists():
        target = partial_path(path)
    output = Path(str(target)[: -len(PARTIAL)]) if target.name.endswith(PARTIAL) else target
    with open_result(target) as result:
        ds = result.bit_speed
        config = result.config
        done = result._file["progress/block_done"][:]  # noqa: SLF001  (checked by open_result)
        block = config.chunk_samples
        return OutputState(
            file=target,
            complete=result.complete,
            samples_done=samples_in(
                set(np.flatnonzero(done == 1).tolist()), result.n_samples, block
            ),
            n_samples=result.n_samples,
            n_times=len(result.time),
            block_size=block,
            blocks_left=int((done != 1).sum()),
            dtype=str(ds.dtype) if ds is not None else "none (summary-only)",
            chunks=ds.chunks if ds is not None else None,
            compression=ds.compression if ds is not None else None,
            config_text=result.config_text,
            writer=None if result.complete else holder(output),
            analysis=None if analysis is None else analysis(output, config),
        )

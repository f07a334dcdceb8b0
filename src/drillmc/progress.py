"""Progress reports: how a long call of the library tells its caller how far it has got.

No library module draws a progress bar. A run (:func:`drillmc.run`, and the studies through
it), :func:`drillmc.verify.verify` and :func:`drillmc.compare.compare` report to a
:class:`Progress` their caller hands them, and a command draws it
(:class:`drillmc.commands.common.Bar`, a tqdm bar on stderr); a test or a notebook may hand its
own. A :class:`Progress` hears of one piece of work at a time: :meth:`Progress.start` with its
total and the part of it done before (a resumed run's samples), then every count done as it is
done, then :meth:`Progress.end`, however the work ends. The counts of a piece of work that
finishes sum to its total less what was done before; a call of the library may run several
pieces one after another (``drillmc reproduce``: one a run).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Protocol, TypeVar

T = TypeVar("T")


class Progress(Protocol):
    """What a long call of the library reports its progress to (see the module)."""

    def start(self, total: int, done: int = 0) -> None:
        """A piece of work of ``total`` units begins, ``done`` of them done before."""

    def __call__(self, n: int) -> None:
        """``n`` more units of the piece of work are done."""

    def end(self) -> None:
        """The piece of work is over: finished, or stopped by an error or an interrupt."""


def given(progress: Progress | bool | None) -> Progress | None:
    """``progress`` as the library's calls take it, checked before any work.

    Parameters
    ----------
    progress
        A :class:`Progress`; ``None`` or ``False`` (what drillmc 0.9 took to draw no bar of its
        own) report to nothing.

    Returns
    -------
    Progress or None
        ``None`` for no reports.

    Raises
    ------
    TypeError
        ``True``: the library draws no bar itself (drillmc 0.9 drew one); hand it a
        :class:`Progress`.
    """
    if progress is True:
        raise TypeError(
            "progress=True: the library draws no progress bar of its own; give it "
            "a drillmc.progress.Progress (drillmc.commands.common.Bar draws one "
            "with tqdm), or None"
        )
    return None if progress is None or progress is False else progress


@contextmanager
def reporting(
    progress: Progress | bool | None, total: int, done: int = 0
) -> Iterator[Callable[[int], None]]:
    """One piece of work of ``total`` units (``done`` of them done before) reported to
    ``progress`` (as :func:`given` takes it): started on entering, ended on leaving, whether
    the work finished or raised.

    Yields
    ------
    Callable[[int], None]
        What to call with each count done: ``progress`` itself, or with no ``progress`` a
        callable that does nothing.
    """
    progress = given(progress)
    if progress is None:
        yield _nothing
        return
    progress.start(total, done)
    try:
        yield progress
    finally:
        progress.end()


def counted(items: Iterable[T], advance: Callable[[int], None]) -> Iterator[T]:
    """``items``, each counted (``advance(1)``) once the caller is done with it, when it asks
    for the next: as a tqdm bar over them counts."""
    for item in items:
        yield item
        advance(1)


def _nothing(n: int) -> None:
    """No report (no :class:`Progress` was given)."""

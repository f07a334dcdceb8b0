"""The blocks on a Dask cluster (``drillmc run ... --scheduler ADDRESS``).

The same blocks as a local run (one row of HDF5 chunks each): each task gets its slice of the
parameter matrix, built once from the seed on the client, so a result depends neither on the
number nor on the speed of the workers. Tasks have an explicit key per block and run and are
retried when they fail or their worker is lost. The client is the one writer: the drive loop
(:func:`drillmc.executors.drive`) stores blocks as they complete, in any order, recording each,
so ``--resume`` works the same way. At most a few blocks per worker are in flight, which
bounds the client's memory.

Imported only when a scheduler is asked for: without it nothing about Dask is imported.
"""

from __future__ import annotations

import collections
import itertools
import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from ..config import Config
from ..errors import ConfigError, DrillmcError
from ..store import block_slice
from . import Piece, by_cell, cell_block

#: How long to wait for a scheduler to answer [s].
CONNECT_TIMEOUT = 10
#: Blocks in flight per worker.
BLOCKS_PER_WORKER = 2
#: Attempts of a block whose task fails (a lost worker is rescheduled by Dask itself).
RETRIES = 2
#: The address schemes a client connects over (Dask's; ``tls`` and ``wss`` with Dask's TLS
#: settings). ``inproc`` (this process only) and ``ucx`` (gone from Dask) reach no scheduler.
SCHEMES = ("tcp", "tls", "ws", "wss")
#: Most worker processes of ``local:N``.
MAX_LOCAL_WORKERS = 1024


def run_block(
    config: Config, rows: np.ndarray, threads: int | None, first: int = 0
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The task: one block of samples (matrix rows ``first ..``) through the kernel, on a
    worker: its outputs by name and its summaries."""
    from ..kernel.blocks import integrate  # noqa: PLC0415  (numba only where blocks are run)

    if threads is not None:
        import numba  # noqa: PLC0415

        numba.set_num_threads(threads)
    if by_cell(config):
        return cell_block(config, rows, first)
    done = integrate(config, rows)
    return dict(done.outputs), done.summary


@contextmanager
def connect(scheduler: str) -> Iterator[tuple[object, int | None]]:
    """A Dask client for ``scheduler``: an address, or ``local[:N]`` for a ``LocalCluster``.

    Yields
    ------
    (client, threads)
        ``threads`` is the numba thread count for each task (``None``: the worker's default).

    Raises
    ------
    ConfigError
        Dask is not installed, ``local:N`` or the address is malformed
        (:func:`scheduler_address`), or the scheduler cannot be reached.
    """
    try:
        from distributed import Client, LocalCluster  # noqa: PLC0415
    except ImportError:
        raise ConfigError("scheduler", "needs Dask: pip install 'drillmc[dask]'") from None
    if scheduler == "local" or scheduler.startswith("local:"):
        count = scheduler.partition(":")[2] or str(os.cpu_count() or 1)
        if not (
            count.isascii()
            and count.isdigit()
            and len(count) <= 6
            and 1 <= int(count) <= MAX_LOCAL_WORKERS
        ):
            raise ConfigError(
                "scheduler",
                f"{_shown(scheduler)}: use local or local:N, N from 1 to {MAX_LOCAL_WORKERS}",
            )
        workers = int(count)
        threads = max(1, (os.cpu_count() or 1) // workers)
        with (
            LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            Client(cluster) as client,
        ):
            yield client, threads
        return
    address = scheduler_address(scheduler)
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(
            "scheduler",
            f"cannot reach the Dask scheduler at {scheduler!r} within {CONNECT_TIMEOUT} s "
            f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]})",
        ) from None
    with client:
        yield client, None


def scheduler_address(scheduler: str) -> str:
    """A scheduler's address, checked before any connection is tried: ``SCHEME://HOST:PORT``
    with a scheme of :data:`SCHEMES` (Dask's default, ``tcp``, if none is given), a host (an
    IPv6 one in brackets, ``[::1]:8786``) and a port from 1 to 65535; ``tls`` and ``wss`` only
    with Dask's TLS settings (``distributed.comm.tls.*`` in the Dask configuration).

    Raises
    ------
    ConfigError
        Keyed ``scheduler``: one line saying what is wrong with the address.
    """
    import dask  # noqa: PLC0415

    scheme, sep, location = scheduler.partition("://")
    if not sep:
        scheme, location = dask.config.get("distributed.comm.default-scheme", "tcp"), scheduler
    if scheme not in SCHEMES:
        raise ConfigError(
            "scheduler",
            f"{_shown(scheduler)}: unknown scheme {_shown(scheme)}; "
            f"give SCHEME://HOST:PORT, SCHEME one of {', '.join(SCHEMES)}, or "
            "local[:N]",
        )
    if location.startswith("["):
        host, bracket, port = location[1:].partition("]")
        port = port[1:] if bracket and port.startswith(":") else None
    else:
        host, colon, port = location.partition(":")
        port = port if colon and ":" not in port else None
    if not host or port is None or any(c.isspace() or c in "/?#@[]" for c in host):
        raise ConfigError(
            "scheduler",
            f"{_shown(scheduler)} is not {scheme}://HOST:PORT (an "
            "IPv6 host in brackets: [::1]:8786)",
        )
    if not (port.isascii() and port.isdigit() and len(port) <= 5 and 1 <= int(port) <= 65535):
        raise ConfigError(
            "scheduler",
            f"{_shown(scheduler)}: the port {_shown(port)} is not a whole number from 1 to 65535",
        )
    if scheme in ("tls", "wss"):
        _check_tls(scheduler)
    return f"{scheme}://{location}"


def _check_tls(scheduler: str) -> None:
    """Refuse a TLS address when Dask's configuration gives no TLS context to connect with."""
    import ssl  # noqa: PLC0415

    from distributed.security import Security  # noqa: PLC0415

    try:
        context = Security().get_connection_args("client")["ssl_context"]
    except (OSError, ssl.SSLError, ValueError) as exc:
        raise ConfigError(
            "scheduler",
            f"{_shown(scheduler)}: Dask's TLS settings cannot be "
            f"used ({type(exc).__name__}: {' '.join(str(exc).split())[:200]})",
        ) from None
    if context is None:
        raise ConfigError(
            "scheduler",
            f"{_shown(scheduler)} needs Dask's TLS settings "
            "(distributed.comm.tls.ca-file, .client.cert and .client.key in the "
            "Dask configuration), and none are set",
        )


def _shown(text: str) -> str:
    """A user's text for a message: its ``repr``, cut short if long."""
    return repr(text if len(text) <= 80 else text[:77] + "...")


class DaskExecutor:
    """Blocks as Dask tasks on the cluster of ``client``; each yielded as a whole block as it
    completes, in any order. At most a few blocks per worker are in flight, and at most as many
    finished ones wait to be written, which bounds the client's memory."""

    def __init__(self, client, threads: int | None) -> None:
        self.client = client
        self.threads = threads

    def pieces(
        self, config: Config, P: np.ndarray, todo: list[int], block_size: int
    ) -> Iterator[Piece]:
        from distributed import as_completed  # noqa: PLC0415

        client, n = self.client, config.n_samples
        token = uuid.uuid4().hex[:12]
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        window = BLOCKS_PER_WORKER * workers + 1
        config_future = client.scatter(config, broadcast=True)
        pending: dict[object, int] = {}
        writes: collections.deque = collections.deque()

        def submit(i: int):
            rows = block_slice(i, n, block_size)
            future = client.submit(
                run_block,
                config_future,
                P[rows],
                self.threads,
                rows.start,
                key=f"drillmc-block-{i}-{token}",
                retries=RETRIES,
            )
            pending[future] = i
            return future

        queue = iter(todo)
        stream = as_completed([submit(i) for i in itertools.islice(queue, window)])
        try:
            for future in stream:
                i = pending.pop(future)
                rows = block_slice(i, n, block_size)
                try:
                    outputs, summary = future.result()
                except Exception as exc:  # noqa: BLE001  (any worker error, reported here)
                    raise DrillmcError(
                        f"block {i} (samples {rows.start}-{rows.stop - 1}) failed on the "
                        f"cluster: {type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
                    ) from None
                future.release()
                while len(writes) >= window:
                    writes.popleft().result()
                yield Piece(i, 0, outputs, summary, writes.append)
                nxt = next(queue, None)
                if nxt is not None:
                    stream.add(submit(nxt))
        finally:
            client.cancel(list(pending))

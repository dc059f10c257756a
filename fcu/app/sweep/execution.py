"""Where a sweep's chunks run: a Dask distributed cluster, by default one of this machine's own.

The machinery is Dask's: ``Client.map`` hands the chunks to the workers and ``as_completed`` gives
them back as they finish (its scheduler balances, its nannies restart a dead worker).  The local
cluster lives inside this process (scheduler in a thread, one worker process per core), so there
is no server to start.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from distributed import Client, LocalCluster, as_completed

from fcu.app.sweep.grid import Point
from fcu.app.sweep.points import MAX_CHUNK, crashed_row, run_chunk
from fcu.config import Config

CONNECT_TIMEOUT_S = 20


@contextmanager
def dask_client(scheduler: str | None, workers: int) -> Iterator[Client]:
    """A client of the cluster at ``scheduler`` (tcp://HOST:PORT), or of a local one of ``workers``."""
    if scheduler is not None:
        with Client(scheduler, timeout=CONNECT_TIMEOUT_S) as client:
            yield client
        return
    # Only CRITICAL from the workers: after a Ctrl-C their shutdown races their heartbeat to the closed
    # scheduler and logs tracebacks nobody needs, and a task that fails comes back as its rows' reason.
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client:
        yield client


def chunked(points: Sequence[Point], workers: int, max_chunk: int) -> list[list[Point]]:
    """Points in chunks of at most ``max_chunk``, at least four per worker while there are enough."""
    size = max(1, min(max_chunk, -(-len(points) // (4 * workers))))
    return [list(points[i:i + size]) for i in range(0, len(points), size)]


def run_points(client: Client, base: Config, keys: Sequence[str], points: Sequence[Point],
               done: Callable[[list[dict[str, str]], int], None]) -> None:
    """Fly ``points`` on the cluster, in chunks; ``done(rows, steps)`` as each chunk finishes.  On an
    interrupt (KeyboardInterrupt) the chunks not yet finished are cancelled and it propagates."""
    chunks = chunked(points, cluster_workers(client), MAX_CHUNK)
    futures = client.map(run_chunk, [base] * len(chunks), [keys] * len(chunks), chunks, pure=False)
    chunk_of = {future.key: chunk for future, chunk in zip(futures, chunks)}
    try:
        for future in as_completed(futures):
            try:
                rows, steps = future.result()
            except Exception as err:  # noqa: BLE001 - a task that died (its worker crashed) is rows saying so
                rows, steps = [crashed_row(keys, p, f"task failed: {type(err).__name__}: {err}")
                               for p in chunk_of[future.key]], 0
            future.release()
            done(rows, steps)
    finally:
        client.cancel([f for f in futures if not f.done()])


def cluster_workers(client: Client) -> int:
    """How many worker threads the cluster has (at least 1)."""
    info: dict[str, Any] = client.scheduler_info()
    return max(1, sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()))

"""Work across processes and machines with Dask (``dask.distributed``).

:func:`open_client` gives the client of a campaign, a study or a Monte Carlo:
a ``LocalCluster`` of worker processes, or an existing scheduler.
:func:`map_chunks` cuts the cases of one batch into contiguous chunks, runs
each as one task and returns the chunks' results in order; the callers
combine them (each case is integrated on its own, so the values do not
depend on the split).
"""

from __future__ import annotations

import contextlib
import logging

from pipeline.errors import InputError

CONNECT_TIMEOUT_S = 5.0


@contextlib.contextmanager
def open_client(workers: int | None = None, scheduler: str | None = None,
                timeout_s: float = CONNECT_TIMEOUT_S):
    """A ``dask.distributed.Client``: to the scheduler at ``scheduler``, else to a
    ``LocalCluster`` of ``workers`` single-threaded worker processes (default:
    the usable cores). Workers are not daemonic, so a run's own forked helpers
    (the on-shore tracker's second half) still work inside them.

    Raises InputError (one line) when the scheduler does not answer within
    ``timeout_s``."""
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler is not None and workers is not None:
        raise InputError("give either a scheduler address or a worker count, not both")
    # one task a worker at a time: a run or a chunk is long, and a second one
    # queued on a busy worker waits there while another worker idles
    with dask.config.set({"distributed.worker.daemon": False,
                          "distributed.admin.tick.limit": "10s",
                          "distributed.scheduler.worker-saturation": 1.0}):
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout=timeout_s, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"scheduler {scheduler}: no Dask scheduler answered within "
                                 f"{timeout_s:g} s ({type(exc).__name__})") from None
            except ValueError as exc:
                raise InputError(f"scheduler {scheduler}: not a scheduler address ({exc})") from None
            with client:
                yield client
            return
        n = workers if workers is not None else default_workers()
        if n < 1:
            raise InputError(f"the worker count must be at least 1, got {n}")
        # each worker's share of the cores: a run's own helpers (a forked piece of
        # the tracking, native threads) must not oversubscribe the machine
        share = str(max(1, default_workers() // n))
        env = {"WATERENTRY_CORES": share, "OMP_NUM_THREADS": share,
               "OPENBLAS_NUM_THREADS": share}
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR, env=env)
        try:
            with Client(cluster, set_as_default=False) as client:
                yield client
        finally:
            cluster.close()


def default_workers() -> int:
    """The usable cores (the CPU affinity where the platform tells it)."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def chunk_bounds(n: int, parts: int) -> list[tuple[int, int]]:
    """Contiguous [start, stop) bounds of ``n`` cases in ``parts`` near-equal chunks."""
    parts = max(1, min(int(parts), n))
    edges = [round(k * n / parts) for k in range(parts + 1)]
    return [(a, b) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def workers_of(client) -> int:
    return max(1, len(client.scheduler_info().get("workers", {})))


def map_chunks(client, fn, n: int, make_args, chunks_per_worker: int = 2,
               max_chunk: int | None = None) -> list:
    """``fn(*make_args(start, stop))`` for contiguous chunks of ``n`` cases as Dask
    tasks; the results in chunk order. ``max_chunk`` caps the cases of one task
    (memory)."""
    parts = workers_of(client) * chunks_per_worker
    if max_chunk:
        parts = max(parts, -(-n // max_chunk))
    futures = [client.submit(fn, *make_args(a, b), pure=False)
               for a, b in chunk_bounds(n, parts)]
    return client.gather(futures)

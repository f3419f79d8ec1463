"""The points of a fixed-seed sweep as tasks on a Dask ``distributed`` cluster."""

from __future__ import annotations

import contextlib
import math
import os

import numpy as np

from ..errors import ParameterError


def dask_sweep(client, job, take, store, todo, y0, checkpoint, partial, progress, done):
    """The points as tasks on a Dask cluster, a few per task; each finished task is
    stored (and checkpointed) as it comes back, so an interrupted sweep keeps it.
    ``y0``: the start of every point, or a row per point (a basin's starts)."""
    from distributed import as_completed

    from .local import sweep_batch

    workers = max(1, sum(client.nthreads().values()))
    size = max(1, math.ceil(len(todo) / (4 * workers)))
    futures = {}
    for i in range(0, len(todo), size):
        idx = todo[i:i + size]
        starts = y0[idx] if y0.ndim == 2 else np.repeat(y0[None], len(idx), 0)
        # the job (about 1.3 kB pickled for the paper chain) goes with each task, not
        # scattered: a scattered copy dies with its worker, and a broadcast to a worker
        # killed mid-sweep could wait for ever; by value, a rerun task has all it needs
        fut = client.submit(sweep_batch, job, take(idx), starts, 1, pure=False)
        futures[fut] = idx
    try:
        for fut in as_completed(futures):
            store(futures[fut], fut.result())
            if checkpoint:
                checkpoint(partial())
            if progress:
                progress(int(done.sum()), len(done))
    except BaseException:
        client.cancel(list(futures))
        raise


@contextlib.contextmanager
def dask_client(address: str | None, seed: str = "fixed"):
    """A ``distributed.Client`` (closed afterwards), or None for ``address=None``.

    ``address``: a scheduler (``tcp://host:8786``), or ``local`` for a cluster of
    one process per core on this machine, started here and stopped afterwards.
    """
    if address is None:
        yield None
        return
    if seed != "fixed":
        raise ParameterError("client", "needs seed='fixed' (continuation is serial)", address,
                             "use seed='fixed' (or no client)")
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ParameterError("client", "needs the distributed package", address,
                             "pip install 'heavyhaul[dask]'") from None
    if address == "local":
        cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client, cluster = Client(address, timeout="10s"), None
        except OSError as exc:
            raise ParameterError("client", "must be a reachable scheduler address or 'local'",
                                 address, f"start one with `dask scheduler` ({exc})") from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

"""The points of a sweep on this machine: Numba threads, or one after another."""

from __future__ import annotations

import math

import numba
import numpy as np

from ..integrate import codegen, lanes
from ..integrate import kernels as K
from ..integrate import sections as S


def sweep_batch(job: dict, part: dict, starts: np.ndarray, threads: int | None = None) -> dict:
    """Run the points of one batch: ``job`` the sweep's shared inputs, ``part`` the
    batch's own (step, steps per period, masses, parameters, output buffers).

    Module-level so that a Dask worker can run it; ``threads`` limits Numba's
    threads there (one per worker process). Returns the filled buffers.
    """
    if threads is not None:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    # the threads take the points (or lane blocks) one at a time: their costs differ
    # (steps per period, events), and a static split in halves can give one thread the
    # costly half (docs/speed.md)
    with numba.parallel_chunksize(1):
        return _batch(job, part, starts)


def _batch(job, part, starts):
    ref, b = job["ref"], part["bufs"]
    if job["method"] == K.DP5:
        _dp5(job, part, starts)
        return b
    outs = S.Sections(b["strobe"], b["rt"], b["ry"], b["rs"], b["res"], b["lam"], b["yend"])
    pts = S.Points(starts, part["H"], part["nper"], part["npre"], part["minv"], part["PS"])
    op = S.orbit(0.0, 0, 0, job["transient"], job["record"], job["method"], job["u_bound"],
                 job["d0"], job["contact_e"])
    kernel = job["kernel"]
    if kernel == "gpu":
        from ..integrate import gpu

        gpu.sweep(ref, pts, op, ref.kernel(), outs)
        return b
    if kernel == "lanes" and lanes.usable(ref, job["method"]):
        rest = np.flatnonzero(~lanes.sweep(ref, pts, op, ref.kernel(), outs,
                                           job.get("lane_min", lanes.MIN_POINTS)))
        if len(rest) == 0:
            return b
        sub = S.Sections(*(a[rest] for a in outs))
        _scalar(job, S.Points(*(a[rest] for a in pts)), op, sub)
        for a, v in zip(outs, sub):
            a[rest] = v
        return b
    _scalar(job, pts, op, outs)
    return b


def _dp5(job, part, starts):
    """The batch by the adaptive Dormand-Prince 5(4) (``heavyhaul.integrate.dp5``), its
    points in parallel on the Numba threads: ``part`` holds each point's forcing period
    ``T`` and strobe time ``tpre`` (no step grid), the buffers a ``cnt`` of counters."""
    from ..integrate import dp5

    ref, b = job["ref"], part["bufs"]
    outs = dp5.DPSections(b["strobe"], b["rt"], b["ry"], b["rs"], b["res"], b["lam"],
                          b["yend"], b["cnt"])
    pts = dp5.DPPoints(starts, part["T"], part["tpre"], part["minv"], part["PS"])
    op = dp5.DPOrbit(0.0, 0.0, job["transient"], job["record"], job["u_bound"], job["d0"],
                     job["contact_e"])
    dp5.dp5_sweep(pts, op, job["tol"], ref.kernel(), outs)


def _scalar(job, pts, op, outs):
    """One point at a time: the plain-RK4 accelerator where it applies, else the core."""
    ref = job["ref"]
    fast = job["kernel"] != "core" and codegen.usable(ref, job["method"])
    run = codegen.plain_sweep(ref) if fast else S.sweep
    run(pts, op, ref.kernel(), outs)


def batch_size(kernel: str, threads: int, nv: int) -> int:
    """Points per batch: a multiple of the threads (on the lane path ``2 * MIN_POINTS``
    a thread where there are several: two lane blocks each, four with the exponent's
    twins), about ten progress updates, few barriers. A batch ends when its last block
    does: with one block a thread, every batch waited for its slowest thread
    (docs/speed.md, "An orbit diagram against C")."""
    unit = threads
    if kernel == "lanes":
        unit *= lanes.MIN_POINTS * (2 if threads > 1 else 1)
    return unit * max(1 if kernel == "lanes" else 2, math.ceil(nv / (10 * unit)))


def next_batch(kernel: str, threads: int, nv: int, left: int,
               lane_min: int = lanes.MIN_POINTS) -> int:
    """Points in the next batch of a sweep of ``nv`` with ``left`` still to run: as
    :func:`batch_size`, except that on the lane path a remainder too small for the lanes
    (fewer than ``lanes.MIN_POINTS``, which would run on the scalar path, about 4.5x
    slower per point) joins this batch. So whether a point runs on the lanes does not
    depend on the number of threads. ``lane_min``: the fewest points the lanes take (1
    in a check's pass over part of a sweep that ran on the lanes)."""
    b = batch_size(kernel, threads, nv)
    if kernel == "lanes" and left - b < lane_min:
        return left
    return min(b, left)


def run_points(job: dict, pts: dict, out: dict, done: np.ndarray, order: np.ndarray,
               y0: np.ndarray, *, seed: str = "fixed", client=None, checkpoint=None,
               partial=None, progress=None) -> bool:
    """Run every point of ``order`` not yet ``done`` into the buffers ``out``.

    ``pts``: per-point arrays (``H``, ``nper``, ``npre``, ``minv``, ``PS``; with dp5
    ``T``, ``tpre``, ``minv``, ``PS``). ``seed``
    ``fixed``: every point from ``y0`` (or from its own row of a 2-D ``y0``: a basin's
    starts), in batches on Numba threads, or as tasks on
    ``client`` (a ``distributed.Client``); ``continue``: in order, each from the last
    good point's final state. After every batch ``checkpoint(partial())`` and
    ``progress(done, total)``. Returns True if interrupted (Ctrl-C); what was done is
    in ``out`` and ``done``.
    """
    nv = len(done)

    def take(idx):
        part = {k: v[idx] for k, v in pts.items()}
        if "nper" in part:
            part["nper"] = part["nper"].astype(np.int64)
        part["bufs"] = {k: v[idx].copy() for k, v in out.items()}
        return part

    def store(idx, bufs):
        for k, v in bufs.items():
            out[k][idx] = v
        done[idx] = True

    def run(idx, starts):
        idx = np.asarray(idx)
        store(idx, sweep_batch(job, take(idx), starts))

    try:
        if seed == "fixed" and client is not None:
            from .dask import dask_sweep
            dask_sweep(client, job, take, store, order[~done[order]], y0, checkpoint, partial,
                       progress, done)
        elif seed == "fixed":
            lane_min = job.get("lane_min", lanes.MIN_POINTS)
            kernel = ("lanes" if lanes.takes(job["kernel"], job["ref"], job["method"], nv,
                                             lane_min) else "scalar")
            todo = order[~done[order]]
            i = 0
            while i < len(todo):
                # sized again for each batch: the threads may change between batches
                # (the report's two processes, heavyhaul.report)
                batch = next_batch(kernel, max(1, numba.get_num_threads()), nv, len(todo) - i,
                                   lane_min)
                idx = todo[i:i + batch]
                i += batch
                run(idx, y0[idx] if y0.ndim == 2 else np.repeat(y0[None], len(idx), axis=0))
                if checkpoint:
                    checkpoint(partial())
                if progress:
                    progress(int(done.sum()), nv)
        else:
            start = y0
            for j in order:
                if not done[j]:
                    run([j], start[None].copy())
                    if checkpoint:
                        checkpoint(partial())
                if out["res"][j, S.P_STATUS] == 0:
                    start = out["yend"][j]
                if progress:
                    progress(int(done.sum()), nv)
    except KeyboardInterrupt:
        return True
    return False

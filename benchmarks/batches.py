"""Lane blocks per thread in a batch of a sweep: one (before) or two (now).

A sweep runs in batches (progress and checkpoints after each), and a batch ends when the
last of its lane blocks does. With one block a thread, each batch waits for its slowest
thread; with two, the threads take the blocks one at a time and the waits are fewer.
The orbit diagram of ``make bench`` (64 omega in [4, 6], 2000 steps per period,
100 + 50 periods, sharp switch, plain RK4) on one thread and on all, the second under
both rules, alternated ROUNDS times in one process (the rule is
``heavyhaul.sweep.local.batch_size``; the old one is written out below):

    python benchmarks/batches.py [ROUNDS]
    python benchmarks/batches.py same   # both rules give the same Dataset, on all threads

``same``: that sweep (20 + 10 periods), and 80 omega in [0.5, 2.5] with the smooth blend,
``rk4_event`` and the exponent (points of differing cost, 8 a block), each under both
rules; every variable compared with ``DataArray.identical``.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
import warnings

import numba
import numpy as np

import heavyhaul as hh
from bench import OD  # make bench's orbit diagram
from heavyhaul.integrate import lanes
from heavyhaul.sweep import local


def one_block_a_thread(kernel: str, threads: int, nv: int) -> int:
    """``batch_size`` before: a batch of one lane block per thread."""
    unit = threads * (lanes.MIN_POINTS if kernel == "lanes" else 1)
    return unit * max(1 if kernel == "lanes" else 2, math.ceil(nv / (10 * unit)))


def main(rounds: int = 20) -> None:
    P = hh.preset("paper", branch_switch="sharp")
    vals = np.linspace(OD["lo"], OD["hi"], OD["n"])
    now, threads = local.batch_size, numba.config.NUMBA_NUM_THREADS

    def run(n, rule):
        numba.set_num_threads(n)
        local.batch_size = rule
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t = time.perf_counter()
                hh.orbit_diagram(P, "omega", vals, transient=OD["trans"], record=OD["rec"],
                                 integrator="rk4", steps_per_period=OD["nper"], lyapunov=False)
                return time.perf_counter() - t
        finally:
            local.batch_size = now
            numba.set_num_threads(threads)

    run(1, now)  # load the kernels
    rows = {"1 thread": [], f"{threads} threads, one block a thread (before)": [],
            f"{threads} threads, two blocks a thread (now)": []}
    for _ in range(rounds):
        for (name, times), (n, rule) in zip(rows.items(), [(1, now), (threads, one_block_a_thread),
                                                             (threads, now)]):
            times.append(run(n, rule))
    print(f"orbit diagram of make bench, {rounds} rounds alternated, wall time")
    print(f"{'':48s}{'best':>8s}{'median':>9s}  vs 1 thread (best, median)")
    b1, m1 = min(rows["1 thread"]), statistics.median(rows["1 thread"])
    for name, times in rows.items():
        b, m = min(times), statistics.median(times)
        print(f"{name:48s}{b:7.3f}s{m:8.3f}s  {b1 / b:.2f}x, {m1 / m:.2f}x")


def same() -> None:
    if numba.get_num_threads() < 2:
        sys.exit("batches.py same: needs two threads or more (on one the rules batch alike)")
    now = local.batch_size
    runs = [(hh.preset("paper", branch_switch="sharp"), np.linspace(OD["lo"], OD["hi"], OD["n"]),
             dict(integrator="rk4", steps_per_period=OD["nper"], transient=20, record=10,
                  lyapunov=False)),
            (hh.preset("paper"), np.linspace(0.5, 2.5, 80),
             dict(integrator="rk4_event", transient=2, record=2, lyapunov=True))]
    for P, vals, kw in runs:
        out = []
        for rule in (one_block_a_thread, now):
            local.batch_size = rule
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    out.append(hh.orbit_diagram(P, "omega", vals, **kw))
            finally:
                local.batch_size = now
        a, b = out
        differ = [k for k in a.data_vars if not a[k].identical(b[k])]
        print(f"{len(vals)} omega in [{vals[0]}, {vals[-1]}], {kw['integrator']}, "
              f"{numba.get_num_threads()} threads: {len(a.data_vars)} variables, "
              f"differing: {differ or 'none'}")


if __name__ == "__main__":
    if sys.argv[1:] == ["same"]:
        same()
    else:
        main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)

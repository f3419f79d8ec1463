"""Sweeps whose points differ in cost: ``PYTHONPATH=src python benchmarks/uneven.py``.

An omega sweep over [0.5, 2.5] at the default step has 5x the steps per period at its
low end (the step is fixed by the stiffest scale, the period is 2 pi / omega). The
envelope gear with the report's $E settings at Ft = 4e5 N, SIMD lanes, rk4_event,
Lyapunov exponent on, 3 + 3 periods: 17 points on one Numba thread and 32 on two, best
of 2 each, in three layouts run one after the other in this process:

* ``rising, halves``: lane blocks in rising cost (the last, partly empty block holding
  the costliest point alone) and Numba's static split of the blocks into one half per
  thread (the code before 2026-12-22);
* ``falling, halves``: the costliest block first (``lanes.blocks``), static split;
* ``falling, one at a time``: and the threads taking blocks one at a time
  (``numba.parallel_chunksize(1)`` in ``sweep.local.sweep_batch``), as heavyhaul runs.

The results are the same numbers in every layout (checked here). The first call
compiles the lane kernel if it is not cached (minutes)."""

import contextlib
import time
import warnings

import numba
import numpy as np

import heavyhaul as hh
from heavyhaul.integrate import lanes

MODEL = hh.preset("paper", gear_model="envelope", Cc=2e3, Ft=4e5, **{"buffer.travel": 1.0})
FALLING = lanes.blocks


def rising(g, work, width):
    """The layout before: blocks in rising cost."""
    return FALLING(g, -np.asarray(work), width)


def run(n, layout):
    vals = np.linspace(0.5, 2.5, n)
    lanes.blocks = FALLING if layout != "rising, halves" else rising
    chunks = numba.parallel_chunksize
    if layout != "falling, one at a time":
        numba.parallel_chunksize = lambda k: contextlib.nullcontext()
    try:
        best, ds = np.inf, None
        for _ in range(2):
            t0 = time.perf_counter()
            ds = hh.orbit_diagram(MODEL, "omega", vals, transient=3, record=3, kernel="lanes")
            best = min(best, time.perf_counter() - t0)
    finally:
        lanes.blocks, numba.parallel_chunksize = FALLING, chunks
    return best, ds


def main():
    warnings.simplefilter("ignore")
    hh.orbit_diagram(MODEL, "omega", np.linspace(0.5, 2.5, 16), transient=1, record=2,
                     kernel="lanes")  # the lane kernel, loaded or compiled
    threads = numba.get_num_threads()
    print("uneven sweep: omega in [0.5, 2.5], envelope gear ($E, Ft = 4e5 N), lanes, rk4_event")
    print(f"{'points, threads':<18}{'layout':<26}{'best of 2':>10}{'vs first':>10}")
    for n, t in ((17, 1), (32, 2)):
        if t > threads:
            print(f"{n} points, {t} threads: skipped ({threads} Numba thread)")
            continue
        numba.set_num_threads(t)
        base, ref = None, None
        for layout in ("rising, halves", "falling, halves", "falling, one at a time"):
            s, ds = run(n, layout)
            base = base or s
            if ref is None:
                ref = ds
            assert np.array_equal(ds["strobe"].values, ref["strobe"].values, equal_nan=True)
            print(f"{f'{n}, {t}':<18}{layout:<26}{s:>9.2f}s{base / s:>9.2f}x")
        numba.set_num_threads(threads)


if __name__ == "__main__":
    main()

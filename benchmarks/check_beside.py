"""A continued sweep with the half-step check: the check after the sweep, or beside it.

The envelope gear of the report's Cc cascade (omega = 4.1, the brackets as envelopes),
Cc falling over a few values, each point from the last one's end (``seed="continue"``:
one core), ``check_step=True``. Timed with the check run after the first pass (as
before ``heavyhaul.sweep.beside``) and beside it in another process, in one run here;
the two results must be the same bits.

    python benchmarks/check_beside.py [n_points] [transient] [record]
"""

from __future__ import annotations

import sys
import time
import warnings

import numpy as np

import heavyhaul as hh
from heavyhaul.analysis import orbit as O


def main(n=3, transient=40, record=20) -> None:
    P = hh.preset("paper", gear_model="envelope", **{"buffer.travel": 1.0}, omega=4.1)
    vals = np.linspace(3820.0, 3740.0, n)
    kw = dict(transient=transient, record=record, seed="continue", direction="down",
              check_step=True)
    warnings.simplefilter("ignore")
    hh.orbit_diagram(P, "Cc", vals[:1], transient=0, record=2)  # loads the kernels
    keep = O._check_beside
    times, out = {}, {}
    for how in ("after", "beside"):
        O._check_beside = keep if how == "beside" else (lambda *a, **k: None)
        t0 = time.perf_counter()
        out[how] = hh.orbit_diagram(P, "Cc", vals, **kw)
        times[how] = time.perf_counter() - t0
    O._check_beside = keep
    same = all(np.array_equal(out["after"][v].values, out["beside"][v].values, equal_nan=True)
               for v in ("strobe", "lyapunov", "period", "period_half_step"))
    print(f"{n} points of Cc in [{vals[-1]:g}, {vals[0]:g}], envelope gear, omega = 4.1, "
          f"seed continue, {transient} + {record} periods, check_step=True, "
          f"{int(out['after']['steps_per_period'].values[0])} steps per period")
    print(f"check after the sweep: {times['after']:.1f} s; beside it: {times['beside']:.1f} s "
          f"({times['after'] / times['beside']:.2f}x); the same bits: {same}")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))

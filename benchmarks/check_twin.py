"""The step check's half-step pass with the Lyapunov twin where a label needs it only.

``check_step=True`` reruns a sweep at half the step and compares the period codes. The
twin (the Lyapunov exponent's second trajectory) tells chaotic, quasi-periodic and
unresolved points apart, so the rerun needs it only at the points whose first-pass
label is one of those (``orbit.TWIN_LABELS``); since that change, it runs without it at
the others. Measured here, in one run, on the envelope gear's settings of the report:

* the quick report's omega sweep (its 10 values, 24 + 16 periods, one point at a time),
* 32 values of omega in [4, 5.7] (12 + 10 periods, on the SIMD lanes),

each as the first pass alone, the pass it replaced (half the step, the twin at every
point: ``orbit_diagram`` at twice the first pass's steps per period) and the whole
``check_step=True`` sweep now, with the ratio of the trajectories' RK4 steps (a twin
is a trajectory) the split would save (on the lanes it splits only where that frees
whole lane blocks: ``orbit._split_pays``). Wall seconds, on the machine's Numba threads (one
with ``NUMBA_NUM_THREADS=1``: the work itself, without threads waiting). The
``label_changed`` of the check must equal the one the replaced pass gives.

    python benchmarks/check_twin.py
"""

from __future__ import annotations

import time
import warnings

import numpy as np

import heavyhaul as hh
from heavyhaul.report.items import PAPER_FREQS
from heavyhaul.report.runs import ENVELOPE


REPEAT = 2  # best of: this machine's runs of the same work spread by up to 1.8x


def best(f):
    out = []
    for _ in range(REPEAT):
        c = time.perf_counter()
        r = f()
        out.append(time.perf_counter() - c)
    return min(out), r


def main() -> None:
    from heavyhaul.analysis.orbit import TWIN_LABELS

    warnings.simplefilter("ignore")
    P = hh.preset("paper", **ENVELOPE)
    named = [f for f, _ in PAPER_FREQS]
    cases = [("the quick report's omega sweep (10 points, one at a time)",
              np.union1d(np.linspace(4.0, 5.7, 4), named), 24, 16),
             ("32 points on the lanes", np.linspace(4.0, 5.7, 32), 12, 10)]
    hh.orbit_diagram(P, "omega", [5.0], transient=0, record=2)  # loads the kernels
    for name, vals, tr, rec in cases:
        t1, first = best(lambda: hh.orbit_diagram(P, "omega", vals, transient=tr, record=rec))
        nper = 2 * first["steps_per_period"].values
        t_old, fine = best(lambda: hh.orbit_diagram(P, "omega", vals, transient=tr,
                                                    record=rec, steps_per_period=nper))
        t_now, chk = best(lambda: hh.orbit_diagram(P, "omega", vals, transient=tr, record=rec,
                                                   check_step=True))
        same = bool((chk["period"].values == first["period"].values).all()
                    and ((fine["period"].values != first["period"].values)
                         == chk["label_changed"].values).all())
        # trajectories' RK4 steps (a twin is a trajectory): the first pass, then the check
        need = np.isin(first["period"].values, TWIN_LABELS)
        s1 = 2 * nper.sum() / 2
        before, now = s1 + 2 * nper.sum(), s1 + nper.sum() + nper[need].sum()
        print(f"{name}: {int((first['period'].values > 0).sum())} of {len(vals)} periodic, "
              f"{int(need.sum())} with the twin in the check; best of {REPEAT}, s: first pass "
              f"{t1:.1f}, the replaced half-step pass {t_old:.1f}, check_step now {t_now:.1f}; "
              f"before {t1 + t_old:.1f} -> now {t_now:.1f} ({(t1 + t_old) / t_now:.2f}x); "
              f"trajectory steps, if split: {before / now:.2f}x fewer; "
              f"label_changed the same: {same}")


if __name__ == "__main__":
    main()

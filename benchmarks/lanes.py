"""SIMD lanes against the scalar sweep: ``PYTHONPATH=src python benchmarks/lanes.py``.

The orbit diagram of docs/speed.md (SIMD lanes): the paper preset, 32 values of omega
in [4, 6], 2000 steps per period, 10 + 10 periods, Lyapunov exponent on, one Numba
thread; lanes and scalar alternate in one process and the second run of each counts
(the first may compile)."""

import time
import warnings

import numba
import numpy as np

import heavyhaul as hh


def main():
    warnings.simplefilter("ignore")
    numba.set_num_threads(1)
    P = hh.preset("paper")
    res = {}
    for integ in ("rk4", "rk4_event"):
        for kernel in ("lanes", "scalar", "lanes", "scalar"):
            t = time.perf_counter()
            hh.orbit_diagram(P, "omega", np.linspace(4, 6, 32), transient=10, record=10,
                             integrator=integ, steps_per_period=2000, kernel=kernel)
            res[integ, kernel] = time.perf_counter() - t
    for integ in ("rk4", "rk4_event"):
        lanes, scalar = res[integ, "lanes"], res[integ, "scalar"]
        print(f"{integ:10s} lanes {lanes:.3f} s  scalar {scalar:.3f} s  "
              f"lanes {scalar / lanes:.2f}x faster")
    print(f"rk4_event / rk4: lanes {res['rk4_event', 'lanes'] / res['rk4', 'lanes']:.2f}, "
          f"scalar {res['rk4_event', 'scalar'] / res['rk4', 'scalar']:.2f}")


if __name__ == "__main__":
    main()

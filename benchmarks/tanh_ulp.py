"""The lanes' tanh against 80-bit ``tanh``: largest and mean error in ulp of the double
result, over the ranges the model visits, beside the form it had before d3ac035 (its
``e^(2|x|) - 1`` computed twice and chosen: a polynomial doubled twice below
``|x| = 0.55``, the lanes' exp beyond), kept here for the comparison.

    python benchmarks/tanh_ulp.py
"""

import numpy as np
from numba import njit

from heavyhaul.models.lanemath import _expm1_small, vexp, vtanh


@njit
def two_polynomials(x):
    a = abs(x)
    e = _expm1_small(0.5 * min(a, 0.55))
    e = e * (e + 2.0)
    e = e * (e + 2.0)
    big = vexp(2.0 * min(a, 40.0)) - 1.0
    E = e if a < 0.55 else big
    t = E / (E + 2.0)
    t = t if x >= 0.0 else -t
    return t if x == x else x


@njit
def _apply(f, x):
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = f(x[i])
    return out


def main():
    rng = np.random.default_rng(1)
    L = np.longdouble
    print(f"{'range':12s} {'before: max, mean':>18s} {'now: max, mean':>16s}  (ulp, against 80-bit)")
    for name, x in (("[-25, 25]", rng.uniform(-25, 25, 400000)),
                    ("[-0.6, 0.6]", rng.uniform(-0.6, 0.6, 400000)),
                    ("[0.15, 0.6]", rng.uniform(0.15, 0.6, 400000)),
                    ("1e-300..0.1", 10.0 ** rng.uniform(-300, -1, 200000)),
                    ("[1, 20]", rng.uniform(1, 20, 400000))):
        ref = np.tanh(x.astype(L))
        sp = np.spacing(np.abs(ref.astype(np.float64)))
        cols = []
        for f in (two_polynomials, vtanh):
            u = np.abs(_apply(f, x).astype(L) - ref) / sp
            cols.append(f"{float(u.max()):.2f}, {float(u.mean()):.3f}")
        print(f"{name:12s} {cols[0]:>18s} {cols[1]:>16s}")


if __name__ == "__main__":
    main()

"""The lane kernels' first call from empty caches, their warm run time, and their bits.

In a fresh process with empty Numba and heavyhaul caches (temporary folders), for the
paper chain (sharp switch, ``rk4``) and the envelope gear (``rk4_event``): the first
16-point lane orbit diagram over omega in [4, 6] (5 + 5 periods, the default step, one
thread, with the Lyapunov twin), nearly all of it the lane kernel's compiling; then the
same sweep warm (best of 3). With ``--save F`` the strobe points and exponents go to
``F`` (npz); with ``--compare F`` they are compared bit for bit with a file another
checkout saved.

Run it in two checkouts to compare them (each with its own ``PYTHONPATH``):

    python benchmarks/lane_compile.py --save /tmp/a.npz
    python benchmarks/lane_compile.py --compare /tmp/a.npz
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import sys, time, warnings
warnings.simplefilter("ignore")
import numba
import numpy as np
import heavyhaul as hh
from heavyhaul.analysis.orbit import orbit_diagram
numba.set_num_threads(1)
vals = np.linspace(4.0, 6.0, 16)
out = {}
for name, kw, integ in (("paper", {}, "rk4"), ("envelope", {"gear_model": "envelope"}, "rk4_event")):
    P = hh.preset("paper", **kw)
    run = lambda: orbit_diagram(P, "omega", vals, transient=5, record=5, integrator=integ,
                                lyapunov=True, kernel="lanes")
    t0 = time.perf_counter()
    ds = run()
    first = time.perf_counter() - t0
    warm = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        run()
        warm = min(warm, time.perf_counter() - t0)
    print(f"{name}/{integ}: first call {first:.1f} s, warm {warm:.3f} s")
    for v in ds.data_vars:
        if ds[v].dtype.kind == "f":
            out[f"{name}.{v}"] = ds[v].values
np.savez(sys.argv[1], **out)
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--save", default=None)
    ap.add_argument("--compare", default=None)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "HEAVYHAUL_CACHE_DIR": tmp, "NUMBA_CACHE_DIR": str(Path(tmp) / "nb")}
        res = a.save or str(Path(tmp) / "bits.npz")
        subprocess.run([sys.executable, "-c", CHILD, res], env=env, check=True)
        if a.compare:
            import numpy as np

            new, old = np.load(res), np.load(a.compare)
            same = [k for k in old if k in new and np.array_equal(old[k], new[k], equal_nan=True)]
            print(f"bits: {len(same)} of {len(old)} arrays equal"
                  + ("" if len(same) == len(old) else f"; differ: {sorted(set(old) - set(same))}"))


if __name__ == "__main__":
    main()

"""Do the lanes give the same bits 8 and 4 doubles wide? ``python benchmarks/simd_bits.py``

Runs 16-point lane sweeps (omega in [4, 6], 3 + 3 periods, the exponent on) of the three
gears with ``rk4`` and ``rk4_event`` in two processes, one with the default width
(8 doubles on AVX-512, ``heavyhaul._simd``) and one with ``HEAVYHAUL_VECTOR_BITS=256``,
and compares every numeric output array with ``np.array_equal``. Each width compiles its
lane kernels the first time (minutes).
"""

import os
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

GEARS = (("sharp", dict(branch_switch="sharp")), ("smooth", dict(branch_switch="smooth")),
         ("envelope", dict(gear_model="envelope")))


def child(path):
    import heavyhaul as hh

    warnings.simplefilter("ignore")
    out = {}
    for gear, kw in GEARS:
        for integ in ("rk4", "rk4_event"):
            ds = hh.orbit_diagram(hh.preset("paper", **kw), "omega", np.linspace(4, 6, 16),
                                  transient=3, record=3, integrator=integ, lyapunov=True)
            for v in ds.data_vars:
                if ds[v].dtype.kind in "fiu":
                    out[f"{gear}/{integ}/{v}"] = ds[v].values
    np.savez(path, **out)


def main():
    with tempfile.TemporaryDirectory() as d:
        files = {}
        for bits in ("default", "256"):
            env = {k: v for k, v in os.environ.items() if k != "NUMBA_CPU_FEATURES"}
            if bits == "256":
                env["HEAVYHAUL_VECTOR_BITS"] = "256"
            files[bits] = Path(d, f"{bits}.npz")
            subprocess.run([sys.executable, __file__, "child", str(files[bits])], env=env,
                           check=True)
        a, b = np.load(files["default"]), np.load(files["256"])
        differ = [k for k in a.files if not np.array_equal(a[k], b[k], equal_nan=True)]
        print(f"{len(a.files)} output arrays compared; differing: {differ or 'none'}")
        return not differ


if __name__ == "__main__":
    if sys.argv[1:2] == ["child"]:
        child(sys.argv[2])
    else:
        sys.exit(0 if main() else 1)

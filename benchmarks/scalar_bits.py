"""Does a change keep the scalar path's numbers? Save its outputs in one checkout, then in
another, and compare them bit for bit.

    python benchmarks/scalar_bits.py save before.npz     # with the old checkout's python
    python benchmarks/scalar_bits.py save after.npz      # with the new one's
    python benchmarks/scalar_bits.py compare before.npz after.npz
    python benchmarks/scalar_bits.py save before.npz --lanes   # and the lane path's

What is saved: every float output of ``simulate`` (3 s, ``rk4`` and ``rk4_event``) and the
strobe points of a 2-point scalar orbit diagram, for the sharp switch, the smooth blend
and the envelope gear of the paper preset (81 arrays). With ``--lanes`` also the strobe
points of a 16-point lane orbit diagram (``rk4`` and ``rk4_event``) of each (6 more arrays;
a lane kernel compiles in 1.5-3 minutes).
"""

import sys
import warnings

import numpy as np


def save(path, lanes=False):
    import heavyhaul as hh

    warnings.simplefilter("ignore")
    out = {}
    for name, kw in (("sharp", dict(branch_switch="sharp")), ("smooth", {}),
                     ("envelope", dict(gear_model="envelope"))):
        for integ in ("rk4", "rk4_event"):
            r = hh.simulate(hh.preset("paper", **kw), t_end=3.0, integrator=integ)
            for v in r.data_vars:
                a = np.asarray(r[v].values)
                if a.dtype.kind == "f":
                    out[f"{name}_{integ}_{v}"] = a
        od = hh.orbit_diagram(hh.preset("paper", **kw), "omega", [4.5, 5.0], transient=2,
                              record=3, kernel="scalar")
        out[f"{name}_od"] = od["strobe"].values
        for integ in ("rk4", "rk4_event") if lanes else ():
            od = hh.orbit_diagram(hh.preset("paper", **kw), "omega", np.linspace(4, 6, 16),
                                  transient=2, record=3, integrator=integ, kernel="lanes")
            out[f"{name}_lanes_{integ}"] = od["strobe"].values
    np.savez(path, **out)
    print(f"saved {len(out)} arrays to {path}")


def compare(a_path, b_path):
    a, b = np.load(a_path), np.load(b_path)
    bad = [k for k in a.files if k not in b.files
           or not np.array_equal(a[k], b[k], equal_nan=True)]
    print(f"{len(a.files)} arrays compared; differing: {', '.join(bad) or 'none'}")
    return 1 if bad else 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["save"] and len(sys.argv) in (3, 4) and sys.argv[3:] in ([], ["--lanes"]):
        save(sys.argv[2], lanes=sys.argv[3:] == ["--lanes"])
    elif sys.argv[1:2] == ["compare"] and len(sys.argv) == 4:
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    else:
        sys.exit(__doc__)

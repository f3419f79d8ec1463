"""A small sweep through the CUDA path and through the CPU's ``sections.sweep``.

Run by ``tests/test_gpu.py`` in a subprocess with ``NUMBA_ENABLE_CUDASIM=1`` (the
simulator must be chosen before ``numba.cuda`` is first imported):

    NUMBA_ENABLE_CUDASIM=1 python tests/gpu_sim.py OUT.npz

writes, for every run of ``RUNS``, every ``Sections`` buffer of both paths
(``CASE/METHOD/gpu/strobe``, ``.../cpu/strobe`` ...) and the mask the CUDA path
returned, and what ``gpu.available`` says, to OUT.npz.
"""

import math
import sys
import warnings

import numpy as np

import heavyhaul as hh
from heavyhaul.integrate import gpu
from heavyhaul.integrate import kernels as K
from heavyhaul.integrate import sections as S

# Tiny sweeps: a few periods of 2000-odd steps (the compiled core runs them; only the
# kernel's own body is interpreted), seconds under the simulator.
CASES = {
    # the paper preset, points that differ in omega and steps per period: strobe,
    # impacts, the twin
    "paper": dict(params={}, values=(4.6, 5.0, 5.654), n_per=(2000, 2200, 2100), transient=2,
                  record=4, d0=1e-8, cap=16),
    # the envelope gear: element state in the rows, the twin renormalising it
    "envelope": dict(params=dict(gear_model="envelope"), values=(5.0, 5.3), n_per=(2000, 2000),
                     transient=1, record=3, d0=1e-8, cap=16),
    # a point that diverges (a tiny bound) beside one that does not, strobe phases, an
    # impact capacity that overflows
    "fail": dict(params={}, values=(5.0, 5.2), n_per=(2000, 2000), transient=1, record=2,
                 d0=0.0, cap=1, u_bound=(1.0, 1e-3), npre=(500, 700)),
}


def inputs(case: str, method: str):
    """The sweep's ``Points``, ``Orbit``, chain bundle, packed chain and empty
    ``Sections`` buffers (nan, as ``orbit_diagram`` makes them)."""
    c = CASES[case]
    model = hh.Model.from_params(hh.preset("paper", **c["params"]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        packs = [model.at("omega", v).chain.pack() for v in c["values"]]
    ref = packs[0]
    nv = len(packs)
    y0 = np.concatenate([model.initial(), ref.state0()])
    nper = np.array(c["n_per"], dtype=np.int64)
    H = np.array([2 * math.pi / v for v in c["values"]]) / nper
    npre = np.array(c.get("npre", (0,) * nv), dtype=np.int64)
    pts = S.Points(np.repeat(y0[None], nv, axis=0), H, nper, npre,
                   np.stack([p.minv for p in packs]), np.stack([p.p for p in packs]))
    m = 2 * len(ref.minv)
    rec, cap = c["record"], c["cap"] * c["record"]
    out = S.Sections(np.full((nv, rec, m), np.nan), np.full((nv, cap), np.nan),
                     np.full((nv, cap, m), np.nan), np.zeros((nv, cap)),
                     np.zeros((nv, S.RES_SIZE), dtype=np.int64), np.full((nv, 1), np.nan),
                     np.full((nv, y0.size), np.nan))
    bounds = c.get("u_bound", (1.0,))
    ops = [S.orbit(0.0, 0, 0, c["transient"], rec, K.METHODS[method], b, c["d0"],
                   model.contact_element) for b in bounds]
    return pts, ops, ref, out


# (case, method, points per launch): the first in two launches, one of them partial
RUNS = (("paper", "rk4", 2), ("paper", "rk4_event", None), ("envelope", "rk4", None),
        ("envelope", "rk4_event", None), ("fail", "rk4", None), ("fail", "rk4_event", 1))


def run(case: str, method: str, chunk=None) -> dict:
    pts, ops, pk, out = inputs(case, method)
    ch = pk.kernel()
    cpu = S.Sections(*(a.copy() for a in out))
    dev = S.Sections(*(a.copy() for a in out))
    ran = np.zeros(len(pts.H), dtype=bool)
    for k, op in enumerate(ops):  # one bound per run: the points split between them
        idx = np.arange(len(pts.H)) if len(ops) == 1 else np.array([k])
        sub = S.Points(*(a[idx] for a in pts))
        c_sub = S.Sections(*(a[idx] for a in cpu))
        d_sub = S.Sections(*(a[idx] for a in dev))
        S.sweep(sub, op, ch, c_sub)
        ran[idx] = gpu.sweep(pk, sub, op, ch, d_sub, chunk=chunk)
        for full, part in zip(cpu, c_sub):
            full[idx] = part
        for full, part in zip(dev, d_sub):
            full[idx] = part
    res = {f"cpu/{k}": v for k, v in zip(S.Sections._fields, cpu)}
    res.update({f"gpu/{k}": v for k, v in zip(S.Sections._fields, dev)})
    res["ran"] = ran
    return res


if __name__ == "__main__":
    out = dict(simulated=np.array(gpu.simulated()), available=np.array(gpu.available()),
               available_sim=np.array(gpu.available(simulator=True)))
    for case, method, chunk in RUNS:
        out.update({f"{case}/{method}/{k}": v for k, v in run(case, method, chunk).items()})
    np.savez(sys.argv[1], **out)

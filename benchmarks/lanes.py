"""SIMD lanes against the scalar sweep: ``PYTHONPATH=src python benchmarks/lanes.py``.

The orbit diagram of docs/speed.md (SIMD lanes): the paper preset, 32 values of omega
in [4, 6], 2000 steps per period, 10 + 10 periods, Lyapunov exponent on, one Numba
thread; lanes and scalar alternate in one process and the second run of each counts
(the first may compile).

``python benchmarks/lanes.py steps``: the lanes' vector RK4 step alone (``step_plain``
of each gear's lane module, driven 200,000 times from a compiled loop over a block of
16 lanes at the preset's x0 and parameters), ns per lane and step, compiled 8 doubles
wide (``heavyhaul._simd``) and 4 wide (``HEAVYHAUL_VECTOR_BITS=256``, LLVM's own
choice on this CPU), each in its own process. The first run of each width compiles
(minutes).

``python benchmarks/lanes.py fill``: a lane block's cost against how many of its lanes
hold points: the envelope gear with the report's ``$E`` settings, ``rk4_event``, 1, 2,
4, 8 and 16 values of omega in [5.0, 5.1] run on the lanes whatever their number (the
sweep's internal ``lane_min = 1``) and on the scalar path, 4 + 4 periods, one Numba
thread, with and without the Lyapunov twin (a block holds 8 points and their twins, or
16 points); seconds per point, the second of two runs of each.

``python benchmarks/lanes.py report``: the quick report's orbit sweeps (with their step
check and views, through the report's own code) on the lanes with ``lane_min = 1`` and
on the scalar path, one Numba thread, one run each, lanes first (their modules
compiled by ``heavyhaul compile``); whether their labels agree. ``report --full
omega_default``: the full report's runs named (all four without names)."""

import os
import subprocess
import sys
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


GEARS = (("sharp", dict(branch_switch="sharp")), ("smooth", dict(branch_switch="smooth")),
         ("envelope", dict(gear_model="envelope")))


def steps_child():
    from heavyhaul.integrate import codegen, lanes
    from heavyhaul.model import as_model

    for name, kw in GEARS:
        m = as_model(hh.preset("paper", **kw))
        pk = m.chain.pack()
        mod = lanes.module(pk, dict(lanes.form(pk, pk.p)))  # the form a sweep compiles
        lay = lanes.layout(codegen.structure(pk))
        NL = lanes.NL
        W = np.zeros(lay[12] * NL)
        rows = list(pk.p) + list(pk.minv)
        for i, v in enumerate(rows):
            W[i * NL:(i + 1) * NL] = v
        x0 = np.asarray(m.x0, dtype=np.float64)
        for i, v in enumerate(x0):
            W[(lay.y + i) * NL:(lay.y + i + 1) * NL] = v
        W[lay.h * NL:(lay.h + 1) * NL] = 1e-5
        step = mod.step_plain

        @numba.njit
        def drive(W, n):
            for _ in range(n):
                step(W, 1e3)
        drive(W.copy(), 10)
        n = 200_000
        best = min(_timed(drive, W, n) for _ in range(3))
        print(f"STEP {name} {best / n / NL * 1e9:.1f}")


def _timed(f, W, n):
    w = W.copy()
    t = time.perf_counter()
    f(w, n)
    return time.perf_counter() - t


def steps():
    res = {}
    for bits in ("512", "256"):
        env = dict(os.environ)
        env.pop("NUMBA_CPU_FEATURES", None)
        if bits == "256":
            env["HEAVYHAUL_VECTOR_BITS"] = "256"
        r = subprocess.run([sys.executable, __file__, "steps-child"], env=env, capture_output=True,
                           text=True, check=True)
        for line in r.stdout.splitlines():
            if line.startswith("STEP "):
                _, name, ns = line.split()
                res[name, bits] = float(ns)
    print("vector RK4 step, ns per lane (best of 3 x 200,000 steps of 16 lanes)")
    print(f"{'gear':10s} {'8 wide':>8s} {'4 wide':>8s}  8 wide faster by")
    for name, _ in GEARS:
        print(f"{name:10s} {res[name, '512']:8.1f} {res[name, '256']:8.1f}  "
              f"{res[name, '256'] / res[name, '512']:.2f}x")


def fill():
    from heavyhaul.analysis.orbit import _orbit
    from heavyhaul.model import as_model
    from heavyhaul.report.runs import ENVELOPE

    warnings.simplefilter("ignore")
    numba.set_num_threads(1)
    m = as_model(hh.preset("paper", **ENVELOPE))
    kw = dict(transient=4, record=4, seed="fixed", direction="up", integrator="rk4_event",
              phi0=0.0, x0=None, d0=1e-8, tol=1e-6, max_period=32, lyap_tol=0.02,
              max_impacts_per_period=16, u_bound=1.0)
    print("lane block fill: envelope gear ($E), rk4_event, omega in [5.0, 5.1], 4 + 4 "
          "periods, one thread; s per point, second of two runs")
    print(f"{'twin':5s} {'points':>6s} {'lanes':>8s} {'scalar':>8s}  lanes faster by")
    for twin in (True, False):
        for n in (1, 2, 4, 8, 16):
            vals = np.linspace(5.0, 5.1, n)
            t = {}
            for _ in range(2):
                for kernel in ("lanes", "scalar"):
                    t0 = time.perf_counter()
                    _orbit(m, "omega", vals, None, None, lyapunov=twin, kernel=kernel,
                           lane_min=1, **kw)
                    t[kernel] = (time.perf_counter() - t0) / n
            print(f"{'on' if twin else 'off':5s} {n:6d} {t['lanes']:8.3f} {t['scalar']:8.3f}"
                  f"  {t['scalar'] / t['lanes']:.2f}x", flush=True)


REPORT_RUNS = ("omega_default", "omega_envelope", "ft4e5_envelope", "ft4e6_envelope")


def report(mode="quick", names=REPORT_RUNS):
    import tempfile
    from pathlib import Path

    from heavyhaul.report.items import sections
    from heavyhaul.report.runs import _compute

    warnings.simplefilter("ignore")
    numba.set_num_threads(1)
    runs = {r.name: r for s in sections() for r in s.runs(mode)}
    folder = Path(tempfile.mkdtemp())
    print(f"the {mode} report's orbit sweeps, step check and views, one thread, one run each")
    print(f"{'run':16s} {'points':>6s} {'lanes (s)':>9s} {'scalar (s)':>10s}  lanes faster by"
          "  labels")
    for name in names:
        t, lab = {}, {}
        for lane_min in (1, None):
            run = runs[name]
            run.options["lane_min"] = lane_min
            t0 = time.perf_counter()
            ds = _compute(run, folder / f"{name}-{lane_min}.nc", None)
            t[lane_min] = time.perf_counter() - t0
            lab[lane_min] = (list(ds["label"].values), list(ds["label_changed"].values))
        print(f"{name:16s} {len(run.options['values']):6d} {t[1]:9.1f} {t[None]:10.1f}  "
              f"{t[None] / t[1]:.2f}x           "
              f"{'the same' if lab[1] == lab[None] else 'differ'}", flush=True)


if __name__ == "__main__":
    arg = sys.argv[1:]
    if arg == ["steps"]:
        steps()
    elif arg == ["fill"]:
        fill()
    elif arg[:1] == ["report"]:  # report [--full] [run names]
        names = [a for a in arg[1:] if a != "--full"]
        report("full" if "--full" in arg else "quick", names or REPORT_RUNS)
    elif arg == ["steps-child"]:
        warnings.simplefilter("ignore")
        steps_child()
    else:
        main()

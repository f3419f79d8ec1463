"""The CUDA sweep against the CPU path: ``PYTHONPATH=src python3 benchmarks/gpu.py``.

One prepared run for a machine with an NVIDIA GPU and numba-cuda (DEVELOPERS.md says
how to get one), within ``--budget`` seconds of wall time (default 280; a stage that
would not fit is skipped and says so):

1. a subprocess measures the CPU path that ``orbit_diagram`` takes (SIMD lanes on
   every core, ``heavyhaul.sweep.local.sweep_batch``) on a subset of the points:
   compile, then the best of three timed runs, ``rk4`` and, time allowing,
   ``rk4_event``; meanwhile the GPU kernel compiles;
2. the GPU sweep (``heavyhaul.integrate.gpu.sweep``) of the same subset with the same
   settings, to compare with the CPU's: how many points find the same period, how far
   their strobe points are apart (chaotic points part after a few periods: the last
   bits of exp, pow and sin differ);
3. the GPU sweep of all ``--points`` (default 100,000) points: one period to calibrate,
   then a timed run of as many periods as take about ``--seconds`` (default 20) seconds;
4. the same for ``rk4_event``, time allowing.

The sweep: the paper preset (smooth switch), omega from 4 to 6 rad/s, 2000 steps per
period, the Lyapunov twin off (``--lyapunov`` turns it on: every point then takes twice
the RK4 steps, which the counts include). Steps per second count every RK4 step of
every trajectory; for the GPU the kernels' time and the whole sweep's (copies and
transpositions included) are given apart.

Prints a markdown report, also written to ``$OUT/gpu.md`` when ``OUT`` is set.

Under Numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``) it runs tiny (4 points, the
CPU's on its scalar path): a check of the script on a machine without a GPU; its numbers
mean nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
import warnings

import numpy as np

import heavyhaul as hh
from heavyhaul.integrate import gpu
from heavyhaul.integrate import kernels as K
from heavyhaul.integrate import sections as S
from heavyhaul.models import elements as el

T_START = time.perf_counter()
D0 = 1e-8
TRANSIENT, RECORD = 4, 8  # the periods of the comparison runs
CAP = 8  # impacts recorded per period at most


def elapsed() -> float:
    return time.perf_counter() - T_START


def values(n: int) -> np.ndarray:
    return np.linspace(4.0, 6.0, n)


def subset(n: int, k: int) -> np.ndarray:
    """The indices of the CPU's points among the GPU's ``n``: ``k`` spread over the range."""
    return np.unique(np.linspace(0, n - 1, min(n, k)).round().astype(np.int64))


def inputs(omega, n_per, transient, record, method, lyapunov, switch="smooth"):
    """``Points``, ``Orbit``, packed chain and empty ``Sections`` of a sweep of the paper
    preset over ``omega`` (what ``orbit_diagram`` builds, with the omega slot written
    directly: a preset's ``Model.at`` per point takes minutes at 1e5 points)."""
    model = hh.Model.from_params(hh.preset("paper", branch_switch=switch))
    pk = model.chain.pack()
    slot = [int(o) for k, o in zip(pk.kind, pk.off) if k == el.HARMONIC][0] + 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert np.array_equal(model.at("omega", float(omega[-1])).chain.pack().p,
                              np.where(np.arange(pk.p.size) == slot, omega[-1], pk.p))
    nv = len(omega)
    PS = np.repeat(pk.p[None], nv, axis=0)
    PS[:, slot] = omega
    nper = np.full(nv, n_per, dtype=np.int64)
    H = 2 * math.pi / np.asarray(omega) / nper
    y0 = np.concatenate([model.initial(), pk.state0()])
    pts = S.Points(np.repeat(y0[None], nv, axis=0), H, nper, np.zeros(nv, dtype=np.int64),
                   np.repeat(pk.minv[None], nv, axis=0), PS)
    m, cap = y0.size, CAP * record
    out = S.Sections(np.full((nv, record, m), np.nan), np.full((nv, cap), np.nan),
                     np.full((nv, cap, m), np.nan), np.zeros((nv, cap)),
                     np.zeros((nv, S.RES_SIZE), dtype=np.int64), np.full((nv, 1), np.nan),
                     np.full((nv, m), np.nan))
    op = S.orbit(0.0, 0, 0, transient, record, K.METHODS[method], 1.0,
                 D0 if lyapunov else 0.0, model.contact_element)
    return pts, op, pk, out


def steps_of(pts, op) -> int:
    """RK4 steps of a sweep (the twin's too)."""
    per = pts.NPRE + (op.n_trans + op.n_rec) * pts.NPER
    return int(per.sum()) * (2 if op.d0 > 0 else 1)


# --- the CPU path (a subprocess) ---------------------------------------------------------

def cpu_main(a) -> None:
    """Time the CPU path on the subset; one JSON line per method done."""
    from numba import get_num_threads

    from heavyhaul.sweep.local import sweep_batch

    idx = subset(a.points, a.cpu_points)
    for method in ("rk4", "rk4_event"):
        if elapsed() > a.deadline:
            break
        pts, op, pk, out = inputs(values(a.points)[idx], a.n_per, TRANSIENT, RECORD, method,
                                  a.lyapunov, a.switch)
        job = dict(ref=pk, method=op.method, kernel="lanes", transient=op.n_trans,
                   record=op.n_rec, u_bound=op.u_bound, contact_e=op.contact_e, d0=op.d0)

        def run():
            part = dict(H=pts.H, nper=pts.NPER, npre=pts.NPRE, minv=pts.MINV, PS=pts.PS,
                        bufs={k: v.copy() for k, v in zip(S.Sections._fields, out)})
            t = time.perf_counter()
            b = sweep_batch(job, part, pts.Y0.copy())
            return time.perf_counter() - t, b

        first, _ = run()  # compiles the lane kernel (1-2 minutes, once per machine)
        times, bufs = [], None
        for _ in range(3):
            t, bufs = run()
            times.append(t)
        print(json.dumps(dict(method=method, points=len(idx), steps=steps_of(pts, op),
                              first_s=first, seconds=min(times), threads=get_num_threads(),
                              strobe=bufs["strobe"].tolist(), res=bufs["res"].tolist())),
              flush=True)


# --- the GPU path -------------------------------------------------------------------------

def gpu_run(a, omega, transient, record, method):
    pts, op, pk, out = inputs(omega, a.n_per, transient, record, method, a.lyapunov, a.switch)
    stats = {}
    t = time.perf_counter()
    ran = gpu.sweep(pk, pts, op, pk.kernel(), out, max_registers=a.max_registers, stats=stats)
    stats["sweep_s"] = time.perf_counter() - t
    assert ran.all()
    stats["steps"] = steps_of(pts, op)
    stats["points"] = len(omega)
    stats["periods"] = transient + record
    return stats, out


def agreement(cpu: dict, out) -> str:
    """How the GPU's subset agrees with the CPU's: same period found, strobe distance."""
    from heavyhaul.analysis.orbit import find_period

    a, b = out.strobe, np.asarray(cpu["strobe"])
    scale = np.nanmax(np.abs(b), axis=(1, 2))
    d = np.nanmax(np.abs(a - b), axis=(1, 2)) / scale
    same = [find_period(a[j], 1e-6, 4) == find_period(b[j], 1e-6, 4) for j in range(len(a))]
    st_gpu, st_cpu = out.res[:, S.P_STATUS], np.asarray(cpu["res"])[:, S.P_STATUS]
    return (f"same period found (tol 1e-6, up to 4) at {sum(same)} of {len(a)} points; "
            f"strobe distance / size: median {np.nanmedian(d):.2e}, "
            f"{int((d < 1e-6).sum())} points below 1e-6; status equal at "
            f"{int((st_gpu == st_cpu).sum())}, failed points: GPU {int((st_gpu != 0).sum())}, "
            f"CPU {int((st_cpu != 0).sum())}")


def device_info() -> str:
    from numba import cuda
    import numba

    try:
        import numba_cuda
        nc = getattr(numba_cuda, "__version__", "?")
    except ImportError:
        nc = "not installed"
    if gpu.simulated():
        dev = "Numba's CUDA simulator (numbers mean nothing)"
    else:
        d = cuda.get_current_device()
        name = d.name.decode() if isinstance(d.name, bytes) else d.name
        dev = f"{name}, cc {d.compute_capability}, {d.MULTIPROCESSOR_COUNT} SMs"
    return (f"{dev}; numba {numba.__version__}, numba-cuda {nc}, numpy {np.__version__}, "
            f"Python {platform.python_version()}, {os.cpu_count()} CPU cores")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=None)
    ap.add_argument("--cpu-points", type=int, default=None)
    ap.add_argument("--n-per", type=int, default=None)
    ap.add_argument("--seconds", type=float, default=None, help="of the timed GPU run")
    ap.add_argument("--budget", type=float, default=280.0, help="wall seconds in all")
    ap.add_argument("--lyapunov", action="store_true")
    ap.add_argument("--switch", choices=("smooth", "sharp"), default="smooth",
                    help="the gears' branch switch")
    ap.add_argument("--max-registers", type=int, default=None,
                    help="per GPU thread (default: the compiler's choice)")
    ap.add_argument("--cpu", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--deadline", type=float, default=0.0, help=argparse.SUPPRESS)
    a = ap.parse_args()
    sim = gpu.simulated()
    a.points = a.points or (4 if sim else 100_000)
    a.cpu_points = a.cpu_points or (16 if sim else 32 * (os.cpu_count() or 1))
    a.n_per = a.n_per or 2000
    a.seconds = a.seconds or (1.0 if sim else 20.0)
    if a.cpu:
        return cpu_main(a)
    warnings.simplefilter("ignore")
    if not (sim or gpu.available()):
        sys.exit("no CUDA device (heavyhaul.integrate.gpu.available() is False): see "
                 "DEVELOPERS.md; NUMBA_ENABLE_CUDASIM=1 runs this script tiny on a CPU")
    lines = [f"# GPU sweep against the CPU path ({time.strftime('%Y-%m-%d')})", "",
             f"`python3 benchmarks/gpu.py` on {device_info()}.", "",
             f"The paper preset ({a.switch} switch), omega in [4, 6], {a.n_per} steps per "
             f"period, Lyapunov twin {'on' if a.lyapunov else 'off'}, registers per GPU thread "
             f"{a.max_registers or 'as compiled'}; steps count every RK4 step.", ""]
    say = print
    say("\n".join(lines))
    # 1. the CPU path in a subprocess, while the GPU kernels compile here
    cpu_budget = 0.6 * a.budget
    cmd = [sys.executable, __file__, "--cpu", "--points", str(a.points), "--cpu-points",
           str(a.cpu_points), "--n-per", str(a.n_per), "--deadline", str(0.4 * a.budget),
           "--switch", a.switch]
    if a.lyapunov:
        cmd.append("--lyapunov")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    compile_s = {}
    _, op, pk, _ = inputs(values(2), a.n_per, 1, 2, "rk4", a.lyapunov, a.switch)
    for method in ("rk4", "rk4_event"):
        if method == "rk4_event" and elapsed() > 0.3 * a.budget:
            break
        t = time.perf_counter()
        gpu.compiled(gpu.structure(pk.kernel()), K.METHODS[method], op.contact_e, a.lyapunov,
                     a.max_registers)
        gpu_run(a, values(1), 0, 1, method)  # the first launch loads the module (ptxas)
        compile_s[method] = time.perf_counter() - t
        say(f"GPU kernel {method}: compiled and loaded in {compile_s[method]:.1f} s")
    try:
        cpu_out, _ = proc.communicate(timeout=max(1.0, cpu_budget - elapsed()))
    except subprocess.TimeoutExpired:
        proc.kill()
        cpu_out, _ = proc.communicate()
    cpu = {r["method"]: r for r in map(json.loads, filter(None, cpu_out.splitlines()))}
    rows = ["| path | method | points | periods | RK4 steps | seconds | steps/s |",
            "|---|---|---|---|---|---|---|"]
    for method, r in cpu.items():
        rows.append(f"| CPU lanes, {r['threads']} threads | {method} | {r['points']} | "
                    f"{TRANSIENT + RECORD} | {r['steps']:.3g} | {r['seconds']:.3f} | "
                    f"{r['steps'] / r['seconds']:.3g} |")
        say(f"CPU {method}: first call {r['first_s']:.1f} s, {r['steps'] / r['seconds']:.3g} "
            "steps/s")
    notes = []
    # 2.-4. the GPU: agreement on the subset, then all points
    idx = subset(a.points, a.cpu_points)
    for method in ("rk4", "rk4_event"):
        if method not in compile_s:
            notes.append(f"GPU {method}: not compiled within the budget")
            continue
        if method in cpu:
            _, sub = gpu_run(a, values(a.points)[idx], TRANSIENT, RECORD, method)
            notes.append(f"GPU against CPU, {method}, the CPU's {len(idx)} points: "
                         + agreement(cpu[method], sub))
            say(notes[-1])
        cal, _ = gpu_run(a, values(a.points), 0, 1, method)
        per_period = cal["sweep_s"]
        say(f"GPU {method}: one period of {a.points} points in {per_period:.3f} s")
        left = a.budget - elapsed() - 10  # for the report
        per = max(per_period, 1e-9)
        periods = int(min(max(2, a.seconds // per), TRANSIENT + RECORD, left // per))
        if periods < 2:
            notes.append(f"GPU {method}: timed run skipped (a period takes {per_period:.1f} "
                         f"s, {left:.0f} s left)")
            continue
        st, _ = gpu_run(a, values(a.points), periods // 3, periods - periods // 3, method)
        for label, sec in (("GPU kernels", st["kernel_s"]), ("GPU whole sweep", st["sweep_s"])):
            rows.append(f"| {label} | {method} | {st['points']} | {st['periods']} | "
                        f"{st['steps']:.3g} | {sec:.3f} | {st['steps'] / sec:.3g} |")
        say(rows[-2] + "\n" + rows[-1])
        if method in cpu:
            r = cpu[method]
            ratio = st["steps"] / st["kernel_s"] / (r["steps"] / r["seconds"])
            notes.append(f"{method}: the GPU kernels take {ratio:.1f}x the CPU path's steps/s "
                         f"({st['chunks']} launch(es); copies and transpositions "
                         f"{st['copy_s']:.2f} s)")
    for method in ("rk4", "rk4_event"):
        if method not in cpu:
            notes.append(f"CPU {method}: not measured within the budget")
    notes.append("GPU compile and first launch: "
                 + ", ".join(f"{k} {v:.1f} s" for k, v in compile_s.items()))
    notes.append(f"wall time of the whole run: {elapsed():.0f} s")
    report = "\n".join(lines + rows + [""] + [f"- {n}" for n in notes]) + "\n"
    print("\n" + report)
    if os.environ.get("OUT"):
        with open(os.path.join(os.environ["OUT"], "gpu.md"), "w") as f:
            f.write(report)


if __name__ == "__main__":
    main()

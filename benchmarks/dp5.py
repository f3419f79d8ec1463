"""Adaptive DP5 against rk4_event with --check-step: time to step-converged labels.

Issue 13, goal 5. ``PYTHONPATH=src python benchmarks/dp5.py MODE``:

``verify``
    The prototype (``heavyhaul.integrate.dp5``) against the DOP853 reference with
    events (``integrate.reference``): the paper preset at omega = 5, 0.3 s from x0
    (67 switches), 61 outputs; the largest error over the outputs relative to the
    state's size, for rtol = 1e-6 ... 1e-10.
``strobe``
    A settled 1P point (omega = 5, 100 + 20 periods, no exponent): dp5's last strobe
    point against rk4_event's at the default step, half and quarter of it.
``accuracy``
    Every 4th of the sweep's 64 points (100 + 50 periods, no exponent): the last strobe
    point of rk4_event at its default step h and at h/2, and of dp5 at ``--rtol``,
    relative to the state's size; contact entries per period.
``tolerance``
    Every 8th of the sweep's points (100 + 50 periods, no exponent) at rtol = 1e-5 ...
    1e-9: labels, evaluations, rejections, the strobe against rtol = 1e-10, CPU time.
``profile``
    Where dp5's steps go over one settled period (omega = 5): steps in each 1/400
    of the period, with the state.
``sweep``
    The measurement: ``--n`` values of omega in [4, 6] (default 64), ``--transient``
    and ``--record`` periods (default 100 + 50: the default 300 + 100 takes hours
    here), on the Numba threads. For the exponent on and off (``--lyapunov``):
    rk4_event with check_step at its default step (with the exponent through the
    command line, ``heavyhaul orbit-diagram --check-step``, timed as a child process;
    without it through ``orbit_diagram``), then dp5 at ``--rtol`` and at half of it.
    Wall and CPU seconds (the machine is shared: CPU time is the steadier figure),
    labels, the points whose label changes at half the step or half the tolerance,
    the points where the methods disagree, the exponents. ``--json`` writes it all.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
import warnings

import numba
import numpy as np

import heavyhaul as hh
from heavyhaul.integrate import dp5
from heavyhaul.integrate.reference import reference


def verify(args):
    print("| v_eps | rtol | max error / max abs(y) | error / rtol | steps | rejected | rhs |")
    print("|---|---|---|---|---|---|---|")
    for veps in (0.1, 0.01):
        P = hh.preset("paper", omega=5.0, v_eps=veps)
        tt = np.linspace(0, 0.3, 61)
        log = []
        ref = reference(P, tt, log=log)
        for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
            out, cnt, st = dp5.integrate_model(P, tt, dp5.tolerances(rtol))
            assert st == dp5.OK
            err = np.abs(out - ref).max() / np.abs(ref).max()
            print(f"| {veps} | {rtol:.0e} | {err:.2e} | {err / rtol:.1f} | {cnt[0]} | {cnt[1]} "
                  f"| {cnt[3]} |")
        print(f"(reference: {len(log)} switches in 0.3 s; dp5: {cnt[2]} events)")


def strobe(args):
    warnings.simplefilter("ignore")
    kw = dict(transient=100, record=20, lyapunov=False)
    om = [5.0]
    rk = {}
    for f in (1, 2, 4):
        ds = hh.orbit_diagram("paper", "omega", om, steps_per_period=None if f == 1 else 37138 * f,
                              **kw)
        rk[f] = ds["strobe"].values[0, -1]
        print(f"rk4_event steps/period {int(ds['steps_per_period'][0])}: "
              f"{ds['label'].values[0]}, last strobe {rk[f]}")
    size = np.abs(rk[4]).max()
    print(f"rk4_event: |h - h/2| = {np.abs(rk[1] - rk[2]).max():.2e}, "
          f"|h/2 - h/4| = {np.abs(rk[2] - rk[4]).max():.2e} (state size {size:.3f})")
    print("| rtol | label | max abs(dp5 - rk4_event h/4) | relative to the state | "
          "repeat of the last two strobe points |")
    print("|---|---|---|---|---|")
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        d = dp5.orbit_sweep("paper", "omega", om, rtol=rtol, **kw)
        s = d["strobe"][0]
        diff = np.abs(s[-1] - rk[4]).max()
        print(f"| {rtol:.0e} | {d['label'][0]} | {diff:.2e} | {diff / size:.2e} | "
              f"{np.abs(s[-1] - s[-2]).max():.1e} |")


def accuracy(args):
    warnings.simplefilter("ignore")
    om = np.linspace(4, 6, 64)[::4]
    kw = dict(transient=args.transient, record=args.record, lyapunov=False)
    a = hh.orbit_diagram("paper", "omega", om, **kw)
    b = hh.orbit_diagram("paper", "omega", om, steps_per_period=2 * a["steps_per_period"].values,
                         **kw)
    d = dp5.orbit_sweep("paper", "omega", om, rtol=args.rtol, **kw)
    sa, sb, sd = a["strobe"].values[:, -1], b["strobe"].values[:, -1], d["strobe"][:, -1]
    size = np.abs(sb).max(axis=1)
    print(f"| omega | rk4_event h vs h/2 | dp5 rtol {args.rtol:g} vs h | dp5 vs h/2 | "
          "contact entries per period, rk4_event / dp5 | labels |")
    print("|---|---|---|---|---|---|")
    for j in range(len(om)):
        print(f"| {om[j]:.4f} | {np.abs(sa[j] - sb[j]).max() / size[j]:.1e} | "
              f"{np.abs(sd[j] - sa[j]).max() / size[j]:.1e} | "
              f"{np.abs(sd[j] - sb[j]).max() / size[j]:.1e} | "
              f"{a['impacts_per_period'].values[j]:g} / {d['impacts_per_period'][j]:g} | "
              f"{a['label'].values[j]} {b['label'].values[j]} {d['label'][j]} |")


def tolerance(args):
    warnings.simplefilter("ignore")
    om = np.linspace(4, 6, 64)[::8]
    kw = dict(transient=args.transient, record=args.record, lyapunov=False)
    ref = dp5.orbit_sweep("paper", "omega", om, rtol=1e-10, **kw)["strobe"][:, -1]
    print("| rtol | labels | evaluations | rejected | strobe vs dp5 at 1e-10 (relative) | CPU s |")
    print("|---|---|---|---|---|---|")
    for rtol in (1e-5, 1e-6, 1e-7, 1e-8, 1e-9):
        c = time.process_time()
        d = dp5.orbit_sweep("paper", "omega", om, rtol=rtol, **kw)
        c = time.process_time() - c
        dev = (np.abs(d["strobe"][:, -1] - ref).max(axis=1) / np.abs(ref).max(axis=1)).max()
        print(f"| {rtol:.0e} | {', '.join(sorted(set(d['label'])))} | "
              f"{d['counts'][:, 3].sum() / 1e6:.0f}e6 | {d['counts'][:, 1].sum()} | {dev:.1e} | "
              f"{c:.0f} |")


def profile(args):
    from numba import njit

    from heavyhaul.integrate.kernels import no_recorder, set_modes
    from heavyhaul.integrate.step import default_step
    from heavyhaul.model import as_model

    warnings.simplefilter("ignore")
    om = 5.0
    T = 2 * math.pi / om
    d = dp5.orbit_sweep("paper", "omega", [om], rtol=args.rtol, lyapunov=False, transient=100,
                        record=2)
    y0 = d["yend"][0][:4].copy()
    ch = as_model(hh.preset("paper", omega=om)).chain.pack().kernel()

    @njit
    def run(y0, t0, T, nint, tol, ch, steps, states):
        A = dp5.new_copy(y0.copy(), np.empty(0), ch.kind.shape[0])
        set_modes(A.y, A.s, ch, A.wk.modes)
        cnt = np.zeros(dp5.N_COUNT, dtype=np.int64)
        ctl = np.zeros(3)
        ctl[0] = 1e-5
        ctl[1] = 1e-4
        rec = no_recorder(y0.shape[0])
        dp5.first_stage(t0, A, ch, cnt)
        t = t0
        for j in range(nint):
            c0 = cnt[0]
            st, t = dp5.advance(t, t0 + (j + 1) * T / nint, A, A, False, ch, tol, ctl, cnt, rec,
                                T)
            steps[j] = cnt[0] - c0
            states[j, :] = A.y
        return cnt

    nint = 400
    steps = np.zeros(nint, dtype=np.int64)
    states = np.zeros((nint, 4))
    cnt = run(y0, 102 * T, T, nint, dp5.tolerances(args.rtol), ch, steps, states)
    P = as_model("paper").at("omega", om)
    nper = round(T / default_step(P.chain, P.drive))
    print(f"rtol {args.rtol:g}: {steps.sum()} steps in one period ({cnt[3]} evaluations, "
          f"{cnt[1]} rejected, {cnt[2]} events); rk4_event: {nper} steps, {4 * nper} evaluations")
    slow = np.abs(states[:, 2]) < 0.05
    print(f"stretches with |V1| < 0.05 m/s: {slow.mean():.0%} of the period, "
          f"{steps[slow].sum() / steps.sum():.0%} of the steps")
    for j in range(0, nint, 20):
        print(f"  {j / nint:5.3f} T: {steps[j]:4d} steps  X {states[j, 0]:+.4f} {states[j, 1]:+.4f}"
              f"  V {states[j, 2]:+.4f} {states[j, 3]:+.4f}")


class Clock:
    def __enter__(self):
        self.w = time.perf_counter()
        self.c = time.process_time()
        self.ch = resource.getrusage(resource.RUSAGE_CHILDREN)
        return self

    def __exit__(self, *a):
        ch = resource.getrusage(resource.RUSAGE_CHILDREN)
        self.wall = time.perf_counter() - self.w
        self.cpu = (time.process_time() - self.c + ch.ru_utime - self.ch.ru_utime
                    + ch.ru_stime - self.ch.ru_stime)


def _rk4_cli(args, values, out):
    cmd = [sys.executable, "-m", "heavyhaul", "orbit-diagram", "--range", "4:6", "--n",
           str(args.n), "--check-step", "--transient", str(args.transient), "--record",
           str(args.record), "--out", out]
    with Clock() as c:
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL,
                       env=dict(os.environ, PYTHONPATH="src"))
    import xarray as xr
    ds = xr.load_dataset(out)
    assert np.allclose(ds["omega"].values, values)
    return c, ds, " ".join(cmd[1:]).replace(out, "rk4.nc")


def _rk4_py(args, values, lyapunov):
    marks = []
    with Clock() as c:
        ds = hh.orbit_diagram("paper", "omega", values, transient=args.transient,
                              record=args.record, check_step=True, lyapunov=lyapunov,
                              progress=lambda d, n: marks.append((d, n, time.perf_counter())))
    first = next(t for d, n, t in marks if d == n)  # the coarse pass done
    return c, ds, first - c.w


def sweep(args):
    warnings.simplefilter("ignore")
    values = np.linspace(4, 6, args.n)
    # compile / load everything first, outside the clocks
    hh.orbit_diagram("paper", "omega", values[:2], transient=1, record=2, check_step=True)
    for lyap in (True, False):
        dp5.orbit_sweep("paper", "omega", values[:2], transient=1, record=2, lyapunov=lyap)
    res = dict(machine=dict(cpu=platform.processor() or platform.machine(),
                            cores=os.cpu_count(), threads=numba.get_num_threads(),
                            python=platform.python_version(), numba=numba.__version__,
                            loadavg_start=os.getloadavg()),
               n=args.n, transient=args.transient, record=args.record, rtol=args.rtol, runs=[])
    modes = {"both": (True, False), "on": (True,), "off": (False,)}[args.lyapunov]
    if not args.no_cli:  # what the command line costs besides the sweep: start, import, load
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "heavyhaul", "orbit-diagram", "--values", "5",
                   "--transient", "0", "--record", "2", "--steps-per-period", "100", "--out",
                   os.path.join(tmp, "o.nc")]
            with Clock() as c:
                subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, env=dict(os.environ, PYTHONPATH="src"))
        res["cli_overhead"] = dict(wall=c.wall, cpu=c.cpu)
        print(f"command line overhead (a 2-period, 1-point run): wall {c.wall:.1f} s, "
              f"cpu {c.cpu:.1f} s", flush=True)
    for lyap in modes:
        if lyap and not args.no_cli:
            with tempfile.TemporaryDirectory() as tmp:
                c, ds, cmd = _rk4_cli(args, values, os.path.join(tmp, "rk4.nc"))
            coarse_wall = None
        else:
            c, ds, coarse_wall = _rk4_py(args, values, lyap)
            cmd = "orbit_diagram(..., check_step=True)"
        lab = [str(x) for x in ds["label"].values]
        half = [str(x) for x in ds["label_half_step"].values]
        run = dict(method="rk4_event", lyapunov=lyap, wall=c.wall, cpu=c.cpu, how=cmd,
                   coarse_wall=coarse_wall, label=lab, label_half=half,
                   changed=[float(values[j]) for j in np.flatnonzero(
                       ds["label_changed"].values)],
                   refined=int(sum("refined" in s for s in ds["status"].values)),
                   lyap=ds["lyapunov"].values.tolist(),
                   steps=float((ds["steps_per_period"].values * (args.transient + args.record)
                                ).sum()))
        res["runs"].append(run)
        rk_strobe = ds["strobe"].values[:, -1]
        print(f"rk4_event lyapunov={lyap}: wall {c.wall:.1f} s, cpu {c.cpu:.1f} s, changed at "
              f"half step: {run['changed']}, labels {sorted(set(lab))}", flush=True)
        dd = []
        for rtol in (args.rtol, args.rtol / 2):
            with Clock() as c:
                d = dp5.orbit_sweep("paper", "omega", values, transient=args.transient,
                                    record=args.record, rtol=rtol, lyapunov=lyap)
            dd.append(d)
            size = np.abs(rk_strobe).max(axis=1)
            dev = np.abs(d["strobe"][:, -1] - rk_strobe).max(axis=1) / size
            run = dict(method="dp5", rtol=rtol, lyapunov=lyap, wall=c.wall, cpu=c.cpu,
                       label=list(d["label"]), lyap=d["lyapunov"].tolist(),
                       counts=d["counts"].sum(axis=0).tolist(),
                       strobe_vs_rk4=float(np.nanmax(dev)), strobe_vs_rk4_points=dev.tolist())
            res["runs"].append(run)
            print(f"dp5 rtol={rtol:g} lyapunov={lyap}: wall {c.wall:.1f} s, cpu {c.cpu:.1f} s, "
                  f"labels {sorted(set(run['label']))}, counts {run['counts']}, "
                  f"strobe vs rk4_event {run['strobe_vs_rk4']:.1e}", flush=True)
        changed = [float(values[j]) for j in range(args.n)
                   if dd[0]["label"][j] != dd[1]["label"][j]]
        differ = [(float(values[j]), lab[j], half[j], dd[1]["label"][j]) for j in range(args.n)
                  if not (lab[j] == half[j] == dd[0]["label"][j] == dd[1]["label"][j])]
        res["runs"][-1]["changed"] = changed
        res["runs"][-1]["differ"] = differ
        print(f"dp5: changed at half tolerance {changed}; points where any label differs "
              f"(omega, rk4 h, rk4 h/2, dp5 rtol/2): {differ}", flush=True)
    res["machine"]["loadavg_end"] = os.getloadavg()
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
    table(res)


def table(res):
    print(f"\n{res['n']} values of omega in [4, 6], {res['transient']} + {res['record']} periods, "
          f"{res['machine']['threads']} Numba threads")
    print("| method | exponent | wall s | CPU s | labels | label changes at the check |")
    print("|---|---|---|---|---|---|")
    runs = res["runs"]
    for lyap in (True, False):
        rk = [r for r in runs if r["method"] == "rk4_event" and r["lyapunov"] == lyap]
        dd = [r for r in runs if r["method"] == "dp5" and r["lyapunov"] == lyap]
        if not rk:
            continue
        rk = rk[0]
        on = "on" if lyap else "off"
        labs = lambda r: ", ".join(f"{v} {k}" for k, v in
                                   sorted({x: r["label"].count(x) for x in r["label"]}.items()))
        print(f"| rk4_event h and h/2 (check_step) | {on} | {rk['wall']:.0f} | {rk['cpu']:.0f} | "
              f"{labs(rk)} | {len(rk['changed'])} |")
        for r in dd:
            print(f"| dp5 rtol {r['rtol']:.1e} | {on} | {r['wall']:.0f} | {r['cpu']:.0f} | "
                  f"{labs(r)} | |")
        w = sum(r["wall"] for r in dd)
        c = sum(r["cpu"] for r in dd)
        print(f"| dp5 rtol and rtol/2 | {on} | {w:.0f} | {c:.0f} | | "
              f"{len(dd[-1].get('changed', []))} |")
        print(f"| rk4_event / dp5 | {on} | {rk['wall'] / w:.2f}x | {rk['cpu'] / c:.2f}x | | |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mode", choices=("verify", "strobe", "accuracy", "tolerance", "profile",
                                     "sweep", "table"))
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--transient", type=int, default=100)
    ap.add_argument("--record", type=int, default=50)
    ap.add_argument("--rtol", type=float, default=1e-7)
    ap.add_argument("--lyapunov", choices=("both", "on", "off"), default="both")
    ap.add_argument("--no-cli", action="store_true", help="time orbit_diagram, not the CLI")
    ap.add_argument("--json", help="write the sweep's results here (or read them: table)")
    args = ap.parse_args()
    if args.mode == "table":
        with open(args.json) as f:
            table(json.load(f))
        return
    {"verify": verify, "strobe": strobe, "accuracy": accuracy, "tolerance": tolerance,
     "profile": profile, "sweep": sweep}[args.mode](args)


if __name__ == "__main__":
    main()

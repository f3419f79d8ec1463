"""`make bench`: heavyhaul's RK4 kernels against plain C -O3 RK4 of the same model.

The C baseline (benchmarks/rk4_paper.c) reads its parameters at run time, as
heavyhaul does, and times its own loop. heavyhaul is timed around the kernel
call (the same work: N steps, no output but the final state) and around a
whole ``simulate()`` call. Best of REPEAT; ratios are speed ratios (C time /
heavyhaul time: 1.0 = as fast as C), measured in the same run.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import heavyhaul as hh
from heavyhaul.integrate import kernels as K
from heavyhaul.integrate.codegen import plain_kernel
from heavyhaul.models.chain import build_chain

HERE = Path(__file__).parent
N_STEPS = 300_000
DT = 1e-4
OMEGA = 5.0
REPEAT = 5


def build_c(name="rk4_paper") -> Path:
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        sys.exit("bench: no C compiler found (set CC)")
    exe = HERE / "bin" / name
    exe.parent.mkdir(exist_ok=True)
    subprocess.run([cc, "-O3", "-march=native", "-o", str(exe), str(HERE / f"{name}.c"), "-lm"],
                   check=True)
    return exe


# The orbit-diagram benchmark of issue 3: 64 omega values in [4, 6], 2000 steps per
# period, 100 transient + 50 recorded periods, sharp switch, plain RK4, strobe section.
OD = dict(lo=4.0, hi=6.0, n=64, nper=2000, trans=100, rec=50)


def labels(ds) -> dict:
    """A sweep's labels and how many points have each, as plain str: int."""
    names, counts = np.unique(ds["label"].values.astype(str), return_counts=True)
    return {str(k): int(c) for k, c in zip(names, counts)}


def orbit_bench():
    import numba

    from heavyhaul.analysis.orbit import orbit_diagram
    from heavyhaul.integrate import lanes

    exe = build_c("orbit_paper")
    args = [str(exe), "0", str(OD["lo"]), str(OD["hi"]), str(OD["n"]), str(OD["nper"]),
            str(OD["trans"]), str(OD["rec"])]
    P = hh.preset("paper", branch_switch="sharp")
    vals = np.linspace(OD["lo"], OD["hi"], OD["n"])
    inside, sweep0 = [], lanes.sweep  # the lane kernel's calls: the rest of the wall is serial

    def timed(*a, **k):
        t = time.perf_counter()
        try:
            return sweep0(*a, **k)
        finally:
            inside.append(time.perf_counter() - t)

    def ours(threads):
        numba.set_num_threads(threads)
        inside.clear()
        lanes.sweep = timed
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t = time.perf_counter()
                ds = orbit_diagram(P, "omega", vals, transient=OD["trans"], record=OD["rec"],
                                   integrator="rk4", steps_per_period=OD["nper"], lyapunov=False)
                wall = time.perf_counter() - t
        finally:
            lanes.sweep = sweep0
        return wall, ds, wall - sum(inside)

    ours(1)  # compile / load
    all_threads = numba.config.NUMBA_NUM_THREADS
    tc = min(float(subprocess.run(args, capture_output=True, text=True, check=True).stdout.split()[0])
             for _ in range(3))
    # the machine's own scaling: the same C work split over all cores as processes
    vals_c = np.linspace(OD["lo"], OD["hi"], OD["n"])
    parts = np.array_split(vals_c, numba.config.NUMBA_NUM_THREADS)
    step = (OD["hi"] - OD["lo"]) / (OD["n"] - 1)

    def c_parallel():
        t = time.perf_counter()
        procs = [subprocess.Popen([str(exe), "0", repr(float(q[0])),
                                   repr(float(q[-1] if len(q) > 1 else q[0] + step)), str(len(q)),
                                   str(OD["nper"]), str(OD["trans"]), str(OD["rec"])],
                                  stdout=subprocess.DEVNULL) for q in parts]
        for pr in procs:
            pr.wait()
        return time.perf_counter() - t

    tcn = min(c_parallel() for _ in range(3))
    # one thread and all, alternated (a slow spell of the shared machine hits both), best of 5
    runs = [(ours(1)[0], ours(all_threads)) for _ in range(5)]
    t1 = min(r[0] for r in runs)
    tn, ds, serial = min((r[1] for r in runs), key=lambda r: r[0])
    numba.set_num_threads(all_threads)
    print(f"\norbit diagram: {OD['n']} omega in [{OD['lo']}, {OD['hi']}], {OD['nper']} steps per "
          f"period, {OD['trans']} + {OD['rec']} periods, sharp switch, plain RK4, best of 3 (C), "
          "of 5 (heavyhaul, one thread and all alternated)")
    print(f"{'plain C -O3 -march=native, one core':48s} {tc:8.3f} s   1.00x")
    print(f"{f'plain C, {len(parts)} processes on parts of the range':48s} {tcn:8.3f} s   "
          f"{tc / tcn:.2f}x (the machine's own scaling)")
    print(f"{'heavyhaul orbit_diagram, 1 thread':48s} {t1:8.3f} s   {tc / t1:.2f}x C")
    print(f"{f'heavyhaul orbit_diagram, {all_threads} threads':48s} {tn:8.3f} s   {tc / tn:.2f}x C, "
          f"{t1 / tn:.2f}x one thread")
    print(f"{'  of which outside the lane kernel (serial)':48s} {serial:8.3f} s   with the "
          f"rest at exactly {all_threads}x: {t1 / ((t1 - serial) / all_threads + serial):.2f}x "
          "one thread")
    print(f"(heavyhaul also locates every impact; labels: "
          f"{labels(ds)})")


# Issue 13's configurations: gear (preset keywords, C baseline's GEAR argument) and the
# heavyhaul integrators timed on it. The C baseline is plain RK4 for every integrator.
GEARS = {"sharp": (dict(branch_switch="sharp"), 0),
         "smooth": (dict(branch_switch="smooth"), 1),
         "envelope": (dict(gear_model="envelope"), 2)}
CONFIGS = (("sharp", "rk4"), ("smooth", "rk4"), ("smooth", "rk4_event"),
           ("envelope", "rk4"), ("envelope", "rk4_event"))
# 16 omega in [4, 6] (one lane group), each at its gear's default step (a different
# number of steps per period at every point; the smooth blend needs 31000-46000 for
# RK4's stability, where 2000 would be 13x beyond it), 5 + 5 periods.
CONF_OD = dict(lo=4.0, hi=6.0, n=16, trans=5, rec=5)
CONF_ROUNDS = 3  # rounds of a gear's runs: C, the scalar sweeps, LANE_ROUND of each lane run
LANE_ROUND = 3


def default_steps(P, vals):
    """The default step's steps per period at each value of omega."""
    from heavyhaul.integrate.step import default_step

    out = []
    for w in vals:
        Q = P.replace(omega=float(w))
        out.append(round(2 * np.pi / w / default_step(build_chain(Q), Q)))
    return np.array(out)
AGREE_STEPS, AGREE_DT, AGREE_OMEGA = 5000, 1e-4, 5.0  # 0.5 s: not yet chaotic


def c_agreement(exe):
    """The C baseline against heavyhaul's ``simulate(integrator="rk4")`` from the same x0,
    step and number of steps: max |x_C - x_hh| / max |x_hh| of the final state per gear.
    Rounding only (fused multiply-adds, summation order) should be left: ~1e-12."""
    out = {}
    for gear, (kw, code) in GEARS.items():
        P = hh.preset("paper", omega=AGREE_OMEGA, **kw)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = hh.simulate(P, t_end=AGREE_STEPS * AGREE_DT, dt=AGREE_DT, integrator="rk4",
                             save_every=AGREE_STEPS)
        xh = np.asarray(ds.attrs["x_end"], dtype=float)
        r = subprocess.run([str(exe), str(code), repr(AGREE_OMEGA), repr(AGREE_DT),
                            str(AGREE_STEPS)], capture_output=True, text=True, check=True)
        xc = np.array(r.stdout.split()[1:], dtype=float)
        out[gear] = float(np.abs(xc - xh).max() / np.abs(xh).max())
        print(f"{gear:8s} C matches heavyhaul to {out[gear]:.1e} (relative, final state after "
              f"{AGREE_STEPS} rk4 steps of {AGREE_DT} s at omega = {AGREE_OMEGA})")
    return out


def configurations():
    """Issue 13: heavyhaul's orbit-diagram sweep on one thread per gear and integrator,
    on the SIMD lanes and on the scalar sweep, against the plain C RK4 sweep of the
    same gear (benchmarks/orbit_paper.c), best of 3 after a warm-up call (of 9 for the
    short lane runs, three a round). A gear's C run and all its heavyhaul runs (each
    integrator, lanes and scalar) alternate in the same rounds, so that a slow spell of
    the shared host hits all of them, and one C time is the baseline of both
    integrators (it is plain RK4 for each): timed a row after another, C's two rows of
    the same work came out up to 1.64x apart."""
    import numba

    from heavyhaul.analysis.orbit import orbit_diagram

    od = CONF_OD
    print("\nconfigurations: C baseline against heavyhaul's rk4 run of each gear")
    c_agreement(build_c("rk4_paper"))
    exe = build_c("orbit_paper")
    vals = np.linspace(od["lo"], od["hi"], od["n"])

    def c_run(code, steps):  # one point per call: each its own steps per period
        t = 0.0
        for w, n in zip(vals, steps):
            r = subprocess.run([str(exe), str(code), repr(float(w)), repr(float(w)), "1",
                                str(n), str(od["trans"]), str(od["rec"])],
                               capture_output=True, text=True, check=True)
            t += float(r.stdout.split()[0])
        return t

    def ours(P, integrator, kernel, steps):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t = time.perf_counter()
            orbit_diagram(P, "omega", vals, transient=od["trans"], record=od["rec"],
                          integrator=integrator, steps_per_period=steps, lyapunov=False,
                          kernel=kernel)
            return time.perf_counter() - t

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    rows, by_gear = [], {}
    for gear, integrator in CONFIGS:
        by_gear.setdefault(gear, []).append(integrator)
    try:
        for gear, integrators in by_gear.items():
            kw, code = GEARS[gear]
            P = hh.preset("paper", **kw)
            steps = default_steps(P, vals)
            scalar = [(i, "scalar") for i in integrators]
            lane = [(i, "lanes") for i in integrators]
            for run in scalar + lane:
                ours(P, *run, steps)  # compile / load
            tc, best = np.inf, dict.fromkeys(scalar + lane, np.inf)
            for _ in range(CONF_ROUNDS):
                tc = min(tc, c_run(code, steps))
                # the lanes' runs are short (0.1-0.9 s) beside the host's slow spells:
                # LANE_ROUND of each a round, alternated
                for run in scalar + LANE_ROUND * lane:
                    best[run] = min(best[run], ours(P, *run, steps))
            rows += [(gear, i, tc, best[i, "lanes"], best[i, "scalar"]) for i in integrators]
    finally:
        numba.set_num_threads(threads)
    rk4 = {(g, 0): tl for g, i, _, tl, _ in rows if i == "rk4"}
    rk4.update({(g, 1): ts for g, i, _, _, ts in rows if i == "rk4"})
    print(f"orbit diagram: {od['n']} omega in [{od['lo']}, {od['hi']}], each gear's default "
          f"step at every point, {od['trans']} + {od['rec']} periods, lyapunov=False, 1 thread, "
          f"best of {CONF_ROUNDS} (C, scalar) and of {CONF_ROUNDS * LANE_ROUND} (lanes), a gear's "
          f"runs alternated; "
          f"the C baseline is plain RK4, one time for both rk4 and rk4_event")
    print(f"{'configuration':20s} {'C (s)':>7s} {'lanes (s)':>10s} {'vs C':>6s} "
          f"{'event/rk4':>10s} {'scalar (s)':>11s} {'vs C':>6s} {'event/rk4':>10s} "
          f"{'lanes/scalar':>13s}")
    for gear, integrator, tc, tl, ts in rows:
        el = f"{tl / rk4[gear, 0]:.2f}x" if integrator != "rk4" else ""
        es = f"{ts / rk4[gear, 1]:.2f}x" if integrator != "rk4" else ""
        print(f"{gear + '/' + integrator:20s} {tc:7.3f} {tl:10.3f} {tc / tl:5.2f}x {el:>10s} "
              f"{ts:11.3f} {tc / ts:5.2f}x {es:>10s} {ts / tl:12.2f}x")
    return rows


def time_c(exe, smooth):
    best = np.inf
    for _ in range(REPEAT):
        r = subprocess.run([str(exe), str(int(smooth)), str(OMEGA), str(DT), str(N_STEPS)],
                           capture_output=True, text=True, check=True)
        best = min(best, float(r.stdout.split()[0]))
    return best, np.array(r.stdout.split()[1:], dtype=float)


def time_kernel(P, generated):
    pk = build_chain(P).pack()
    y0 = np.array(P.preset.x0)
    out = np.empty((1, 4))
    ylast = np.empty(4)
    stat = np.zeros(5, dtype=np.int64)
    kern = plain_kernel(pk) if generated else K.integrate
    ch, plan = pk.kernel(), K.plan(0, DT, 0, 1, 1, N_STEPS, K.RK4, 1.0)
    call = lambda: kern(y0, pk.state0(), plan, ch, out, ylast, stat)  # noqa: E731
    call()  # compile / load from cache
    best = np.inf
    for _ in range(REPEAT):
        t = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - t)
    return best, ylast.copy()


def time_simulate(P, integrator, repeat=REPEAT):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hh.simulate(P, t_end=0.01, dt=DT, integrator=integrator)
        best = np.inf
        for _ in range(repeat):
            t = time.perf_counter()
            hh.simulate(P, t_end=N_STEPS * DT, dt=DT, integrator=integrator, save_every=N_STEPS)
            best = min(best, time.perf_counter() - t)
    return best


def envelope_bench():
    """The envelope gear with rk4_event against the sharp switch with plain rk4, per step,
    both through ``simulate`` on the same 300,000 steps (issue 11: today about 5x)."""
    sharp = time_simulate(hh.preset("paper", branch_switch="sharp", omega=OMEGA), "rk4")
    env = time_simulate(hh.preset("paper", gear_model="envelope", omega=OMEGA), "rk4_event")
    print(f"\nenvelope gear, rk4_event, via simulate: {env:.4f} s = {env / sharp:.2f}x the sharp "
          f"switch with rk4 ({sharp:.4f} s), {N_STEPS} steps each, best of {REPEAT}")


def main():
    exe = build_c()
    print(f"paper preset, omega = {OMEGA} rad/s, {N_STEPS} RK4 steps of {DT} s, best of {REPEAT}")
    print(f"{'switch':8s} {'implementation':42s} {'time (s)':>9s} {'speed vs C':>11s}")
    for switch in ("sharp", "smooth"):
        P = hh.preset("paper", branch_switch=switch, omega=OMEGA)
        tc, yc = time_c(exe, switch == "smooth")
        rows = [("plain C -O3 -march=native (baseline)", tc)]
        tg, yg = time_kernel(P, generated=True)
        rows.append(("heavyhaul rk4, generated kernel", tg))
        tk, yk = time_kernel(P, generated=False)
        rows.append(("heavyhaul rk4, core (one loop, all chains)", tk))
        rows.append(("heavyhaul simulate(integrator='rk4')", time_simulate(P, "rk4")))
        rows.append(("heavyhaul simulate(integrator='rk4_event')",
                     time_simulate(P, "rk4_event", repeat=1 if switch == "sharp" else REPEAT)))
        for name, t in rows:
            print(f"{switch:8s} {name:42s} {t:9.4f} {tc / t:10.2f}x")
        # 30 s of a chaotic run: fused multiply-adds (C, generated kernel) against none
        # (generic kernel) move the final states apart; tests compare on short horizons.
        print(f"{'':8s} final states differ by rounding over this chaotic horizon: generated vs "
              f"generic {np.abs(yg - yk).max():.1e}, generated vs C {np.abs(yg - yc).max():.1e}")
    envelope_bench()
    orbit_bench()
    configurations()


if __name__ == "__main__":
    if sys.argv[1:] == ["configurations"]:  # that section alone
        configurations()
    else:
        main()

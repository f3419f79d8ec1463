"""Peers side by side (issue 13, goal 4): ``PYTHONPATH=src python benchmarks/peers.py``.

The work is the orbit-diagram sweep of ``bench.orbit_bench``: the paper preset, 64 omega
in [4, 6] rad/s, 2000 RK4 steps per forcing period, 100 transient + 50 recorded periods
from the preset's x0, Lyapunov exponent off, with the sharp switch and the smooth blend.
On one core each, in one run, so that every ratio has the same baseline:

* heavyhaul: ``orbit_diagram(..., integrator="rk4" | "rk4_event", lyapunov=False)`` on one
  Numba thread, after a small warm-up sweep (compiles or loads the cached kernels);
* plain C: ``benchmarks/orbit_paper.c`` (plain RK4, -O3 -march=native), the common baseline;
* scipy ``solve_ivp`` DOP853 with event location at every switch and a Python right-hand
  side (``heavyhaul.integrate.reference``). It runs on short horizons (the whole sweep would
  take CPU-hours, and the reference refuses the sharp switch's sliding) and is
  compared per step, per right-hand-side evaluation and, at matched accuracy, per
  simulated second. heavyhaul's ``rk4_event`` per step is also taken from the same 64
  omega of the smooth blend at each point's default step, 3 + 3 periods: at 2000 steps
  per period that blend is beyond RK4's stability, and the event method's cost there is
  that of switches the spoilt state crosses;
* JAX (+ diffrax) on the CPU, float64, ``vmap`` over the 64 omega, one core: a hand-written
  RK4 in ``lax.fori_loop`` and diffrax's ``diffeqsolve`` with the classical RK4 tableau and
  ``ConstantStepSize``. Compile time is reported apart. JAX runs in a subprocess of the
  interpreter in ``HEAVYHAUL_JAX_PYTHON`` (``make bench`` makes ``.venv-jax`` with them
  and names it), else of this interpreter if it can import jax; otherwise that part is
  skipped with a message.

Options: ``--repeat N`` (best of N, default 3; the sharp switch under rk4_event, several
minutes a sweep, always runs once), ``--no-sharp-event`` (skip that row). Times are CPU
times (the benchmark machine is shared; wall times are printed beside them). Results and
what they mean: benchmarks/results/peers.md. The whole run takes about 12 CPU-minutes,
8 of them the sharp switch under rk4_event.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
OD = dict(lo=4.0, hi=6.0, n=64, nper=2000, trans=100, rec=50)  # = bench.OD
INF = (np.inf, np.inf)
GEARS = {"sharp": 0, "smooth": 1}  # branch_switch -> orbit_paper.c / rk4_paper.c GEAR
AGREE_STEPS, AGREE_DT, AGREE_OMEGA = 5000, 1e-4, 5.0  # = bench.c_agreement's
# solve_ivp's short horizons: one forcing period of the smooth blend at each omega; the
# sharp switch only up to 0.05 s, before the first Filippov sliding (t = 0.058 s at
# omega = 4), which the reference refuses to integrate.
REF_OMEGAS = (4.0, 5.0, 6.0)
SHARP_HORIZON = 0.05
REF_RTOL, REF_ATOL = 1e-11, 1e-13  # reference()'s defaults: the truth of the short horizons
LOOSE_RTOL, LOOSE_ATOL = 1e-6, 1e-8  # solve_ivp at an everyday tolerance
MATCH_NPER = (8000, 32000, 128000, 512000)  # heavyhaul rk4_event steps per period tried


# ----------------------------------------------------------------------------- JAX part
# Runs in its own interpreter (``--jax-worker``, its configuration as JSON on stdin): no
# heavyhaul, numba or scipy there.

def jax_worker(cfg):
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core, before jax starts
    import jax
    jax.config.update("jax_enable_x64", True)
    import diffrax
    import jax.numpy as jnp
    from diffrax._local_interpolation import ThirdOrderHermitePolynomialInterpolation

    class RK4(diffrax.AbstractERK):
        """The classical RK4 tableau (diffrax has none built in)."""
        tableau = diffrax.ButcherTableau(
            c=np.array([0.5, 0.5, 1.0]), b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
            b_error=np.zeros(4),
            a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])))
        interpolation_cls = ThirdOrderHermitePolynomialInterpolation.from_k

        def order(self, terms):
            return 4

    od, repeat = cfg["od"], cfg["repeat"]
    x0 = jnp.array(cfg["x0"])
    out = {"jax": jax.__version__, "diffrax": diffrax.__version__, "rows": [], "agree": {},
           "cores": len(os.sched_getaffinity(0))}
    for gear, P in cfg["params"].items():
        rhs, pars = jax_model(jnp, P)

        def rk4(t, h, y, om):
            k1 = rhs(pars, t, y, om)
            k2 = rhs(pars, t + 0.5 * h, y + 0.5 * h * k1, om)
            k3 = rhs(pars, t + 0.5 * h, y + 0.5 * h * k2, om)
            k4 = rhs(pars, t + h, y + h * k3, om)
            return y + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)

        term = diffrax.ODETerm(lambda t, y, a: rhs(pars, t + a[1], y, a[0]))

        def dfx(y, om, T, n, offset):  # n RK4 steps over [0, T], forcing time t + offset
            sol = diffrax.diffeqsolve(term, RK4(), 0.0, T, T / n, y, args=(om, offset),
                                      saveat=diffrax.SaveAt(t1=True), max_steps=n + 1,
                                      stepsize_controller=diffrax.ConstantStepSize())
            return sol.ys[-1], sol.stats["num_steps"]

        # agreement: AGREE_STEPS plain RK4 steps from x0 (checked against heavyhaul outside)
        n, dt, om = cfg["agree"]
        fori = jax.jit(lambda: jax.lax.fori_loop(0, n, lambda i, y: rk4(i * dt, dt, y, om), x0))
        out["agree"][gear] = {"fori": np.asarray(fori()).tolist(),
                              "diffrax": np.asarray(jax.jit(
                                  lambda: dfx(x0, om, n * dt, n, 0.0)[0])()).tolist()}

        nper, ntot = od["nper"], od["trans"] + od["rec"]

        def sweep_fori(om):  # t = (k nper + s) h, as orbit_paper.c
            h = 2 * jnp.pi / om / nper

            def period(y, k):
                y = jax.lax.fori_loop(0, nper, lambda s, y: rk4((k * nper + s) * h, h, y, om), y)
                return y, y
            return jax.lax.scan(period, x0, jnp.arange(ntot))[1][od["trans"]:], jnp.int32(nper)

        def sweep_diffrax(om):  # each period on [0, T] (on [kT, (k+1)T] diffrax may take 2001)
            T = 2 * jnp.pi / om

            def period(y, k):
                y, steps = dfx(y, om, T, nper, k * T)
                return y, (y, steps)
            ys, steps = jax.lax.scan(period, x0, jnp.arange(ntot))[1]
            return ys[od["trans"]:], steps

        oms = jnp.linspace(od["lo"], od["hi"], od["n"])
        for method, f in (("fori", sweep_fori), ("diffrax", sweep_diffrax)):
            t = time.perf_counter()
            run = jax.jit(jax.vmap(f)).lower(oms).compile()
            compile_s = time.perf_counter() - t
            best = (np.inf, np.inf)
            for _ in range(repeat):
                c, t = time.process_time(), time.perf_counter()
                strobe, steps = jax.block_until_ready(run(oms))
                best = min(best, (time.process_time() - c, time.perf_counter() - t))
            steps = np.asarray(steps)
            out["rows"].append(dict(gear=gear, method=method, time=best, compile=compile_s,
                                    steps=[int(steps.min()), int(steps.max())],
                                    finite=bool(np.isfinite(np.asarray(strobe)).all())))
    return out


def jax_model(jnp, P):
    """The paper model's right-hand side in jax.numpy: the force laws of
    heavyhaul.models.elements (eq8_force, contact_force_natural, harmonic_force) as
    benchmarks/paper_model.h writes them. Numbers are run-time arguments (``pars``), as in
    heavyhaul and the C baseline; the structure (switch, r = 1) is fixed at trace time."""
    unsupported = {k: P[k] for k, ok in (("gear_model", "eq8"), ("drive", "right"),
                                         ("friction", "printed"), ("no_adhesion", False))
                   if P[k] != ok}
    if unsupported:
        raise ValueError(f"the JAX model is the paper preset's defaults only, not {unsupported}")
    sharp, r_is_one = P["branch_switch"] == "sharp", P["r"] == 1.0
    cos = P["cospsi"]
    keys = ("F0", "F1", "F2", "F3", "F4", "g1", "g2", "xmax", "p")  # as eq8_block packs them
    pars = {k: jnp.float64(v) for k, v in dict(
        ML=P["M_L"], MR=P["M_R"], Kn=P["Kc"] / cos, Cc=P["Cc"], d=P["d"],
        cm=cos + P["mu"] * np.sqrt(max(0.0, 1.0 - cos * cos)), Ft=P["Ft"], phi=P["phi"],
        g3=P["g3"], vmax=P["vmax"], r=P["r"], veps=P["v_eps"]).items()}
    for name, side in (("ld", "loading"), ("ul", "unloading")):
        pars[name] = jnp.array([P[f"buffer.{side}.{k}"] for k in keys])

    def branch(b, s, dyn):
        F0, F1, F2, F3, F4, g1, g2, xm, p = (b[..., i] for i in range(9))
        return F0 + F1 * jnp.exp(g1 * s) + F2 * jnp.exp(g2 * s) + F3 + F4 * (s / xm) ** p * dyn

    def gear(q, X, V):
        sx, sv = jnp.where(X >= 0, 1.0, -1.0), jnp.where(V >= 0, 1.0, -1.0)
        s, z = sx * X, sv * V / q["vmax"]
        dyn = jnp.exp(-q["g3"] * (z if r_is_one else z ** q["r"]))
        if sharp:  # one branch, its constants selected
            return sx * branch(jnp.where((sx == sv)[..., None], q["ld"], q["ul"]), s, dyn)
        bl, bu = branch(q["ld"], s, dyn), branch(q["ul"], s, dyn)
        return sx * (bu + (bl - bu) * (0.5 * (1.0 + jnp.tanh(sx * V / q["veps"]))))

    def rhs(q, t, y, om):
        Y, Yd = y[0] - y[1], y[2] - y[3]
        n = jnp.where(Y >= q["d"], q["Kn"] * (Y - q["d"]) + q["Cc"] * Yd,
                      jnp.where(Y <= -q["d"], q["Kn"] * (Y + q["d"]) + q["Cc"] * Yd, 0.0))
        feq = q["cm"] * n
        fp = q["Ft"] * jnp.sin(om * t + q["phi"])
        return jnp.stack([y[2], y[3], (-feq - gear(q, y[0], y[2])) / q["ML"],
                          (feq - gear(q, y[1], y[3]) + fp) / q["MR"]])
    return rhs, pars


def run_jax(params, x0, repeat):
    """The JAX part in a subprocess on one core; None (and why) where jax is missing."""
    exe = os.environ.get("HEAVYHAUL_JAX_PYTHON")
    if exe is None:
        import importlib.util
        if importlib.util.find_spec("jax") is None or importlib.util.find_spec("diffrax") is None:
            return None, ("jax and diffrax are not importable here and HEAVYHAUL_JAX_PYTHON is "
                          "not set (make bench installs them in .venv-jax and sets it)")
        exe = sys.executable
    cfg = dict(od=OD, repeat=repeat, x0=list(x0), agree=[AGREE_STEPS, AGREE_DT, AGREE_OMEGA],
               params={g: dict(P.items()) for g, P in params.items()})
    env = dict(os.environ, XLA_FLAGS="--xla_cpu_multi_thread_eigen=false "
               "intra_op_parallelism_threads=1", JAX_PLATFORMS="cpu")
    try:
        r = subprocess.run([exe, __file__, "--jax-worker"], input=json.dumps(cfg), env=env,
                           capture_output=True, text=True)
    except OSError as e:
        return None, f"HEAVYHAUL_JAX_PYTHON={exe} does not run: {e}"
    if r.returncode != 0:
        return None, f"the JAX run failed ({exe}):\n{r.stderr[-2000:]}"
    return json.loads(r.stdout.strip().splitlines()[-1]), None


# ------------------------------------------------------------------- heavyhaul, C, scipy

def child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def c_sweep(exe, gear):
    """(CPU s, wall s) of the C sweep: the child's CPU time, the wall time of its loop."""
    c = child_cpu()
    r = subprocess.run([str(exe), str(GEARS[gear]), str(OD["lo"]), str(OD["hi"]), str(OD["n"]),
                        str(OD["nper"]), str(OD["trans"]), str(OD["rec"])],
                       capture_output=True, text=True, check=True)
    return child_cpu() - c, float(r.stdout.split()[0])


@contextlib.contextmanager
def one_thread():
    """Numba on one thread inside the block, its thread count restored after it."""
    import numba
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(threads)


def hh_sweep(P, integrator, vals, *, trans, rec, nper=None, **_):
    """heavyhaul's omega sweep (``nper`` steps per period, None: each point's default
    step), Lyapunov exponent off: ((CPU s, wall s), its Dataset)."""
    from heavyhaul.analysis.orbit import orbit_diagram
    c, t = time.process_time(), time.perf_counter()
    ds = orbit_diagram(P, "omega", vals, transient=trans, record=rec, integrator=integrator,
                       steps_per_period=nper, lyapunov=False)
    return (time.process_time() - c, time.perf_counter() - t), ds


def sweeps(params, repeat, sharp_event):
    """Best-of-``repeat`` times of the C sweep and heavyhaul's rk4 / rk4_event sweeps per
    gear, alternated, on one core / one Numba thread: (CPU s, wall s), the best by CPU."""
    from bench import build_c
    exe = build_c("orbit_paper")
    vals = np.linspace(OD["lo"], OD["hi"], OD["n"])
    warm = dict(OD, trans=1, rec=2)  # 64 points (lanes as in the sweep), 3 periods
    res = {}
    with one_thread():
        for gear, P in params.items():
            for integ in ("rk4", "rk4_event"):
                if gear == "sharp" and integ == "rk4_event" and not sharp_event:
                    continue
                hh_sweep(P, integ, vals, **warm)  # compile or load from the disk cache
                n = 1 if (gear, integ) == ("sharp", "rk4_event") else repeat
                for _ in range(n):
                    if integ == "rk4":
                        res["C", gear] = min(res.get(("C", gear), INF), c_sweep(exe, gear))
                    res[integ, gear] = min(res.get((integ, gear), INF),
                                           hh_sweep(P, integ, vals, **OD)[0])
                print(f"  {gear}/{integ}: {res[integ, gear][0]:.2f} s CPU", flush=True)
    return res


STABLE = (3, 3)  # transient, recorded periods of the sweep at each point's default step


def stable_sweep(P, repeat):
    """heavyhaul's rk4_event sweep of the 64 omega at each point's default step (inside
    RK4's stability: 2000 steps per period is 13x beyond it for the smooth blend, and
    there the event method meets the switches of a state the step has already spoilt)
    on one thread, best of ``repeat`` by CPU: ((CPU s, wall s), steps, each point's
    steps per period, labels)."""
    vals = np.linspace(OD["lo"], OD["hi"], OD["n"])
    with one_thread():
        hh_sweep(P, "rk4_event", vals, trans=STABLE[0], rec=STABLE[1])  # compile or load
        best, ds = min((hh_sweep(P, "rk4_event", vals, trans=STABLE[0], rec=STABLE[1])
                        for _ in range(repeat)), key=lambda r: r[0][0])
    from bench import labels
    steps = int(ds["steps_per_period"].values.sum()) * sum(STABLE)
    return best, steps, ds["steps_per_period"].values, labels(ds)


def hh_final(P, t_end, n, integrator="rk4"):
    import heavyhaul as hh
    ds = hh.simulate(P, t_end=t_end, dt=t_end / n, integrator=integrator, save_every=n)
    return np.asarray(ds.attrs["x_end"], dtype=float)


def agreement(params, jax_out):
    """max |x_peer - x_hh| / max |x_hh| after AGREE_STEPS plain RK4 steps from x0 (as
    bench.c_agreement), C and JAX against heavyhaul's simulate(integrator="rk4")."""
    import warnings

    import heavyhaul as hh
    from bench import build_c
    exe = build_c("rk4_paper")
    warnings.simplefilter("ignore")  # the sharp switch's ModelWarning
    rows = []
    for gear, code in GEARS.items():
        xh = hh_final(hh.preset("paper", omega=AGREE_OMEGA, branch_switch=gear),
                      AGREE_STEPS * AGREE_DT, AGREE_STEPS)
        r = subprocess.run([str(exe), str(code), repr(AGREE_OMEGA), repr(AGREE_DT),
                            str(AGREE_STEPS)], capture_output=True, text=True, check=True)
        peers = {"C": np.array(r.stdout.split()[1:], dtype=float)}
        if jax_out:
            peers.update({f"JAX {m}": np.array(x) for m, x in jax_out["agree"][gear].items()})
        rows += [(gear, name, float(np.abs(x - xh).max() / np.abs(xh).max()))
                 for name, x in peers.items()]
    return rows


def dop853(P, t_end, rtol, atol):
    """heavyhaul's reference (DOP853 + events) to t_end: final state, CPU s, DOP853 steps,
    right-hand-side evaluations (dense output included), restarts at events."""
    import heavyhaul.integrate.reference as R
    segs = []
    solve_ivp = R.solve_ivp

    def counting(*a, **k):  # one call per smooth piece: counts, no cost per step
        sol = solve_ivp(*a, **k)
        segs.append((len(sol.t) - 1, sol.nfev))
        return sol
    R.solve_ivp = counting
    try:
        t = time.process_time()
        x = R.reference(P, np.array([0.0, t_end]), rtol=rtol, atol=atol)[-1]
        el = time.process_time() - t
    finally:
        R.solve_ivp = solve_ivp
    steps, nfev = np.sum(segs, axis=0)
    return x, el, int(steps), int(nfev), len(segs)


def scipy_runs(repeat):
    """solve_ivp on the short horizons; heavyhaul's rk4_event at the steps per period that
    matches the loose solve_ivp's accuracy, on the same horizons."""
    import warnings

    import heavyhaul as hh
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for gear in GEARS:  # compile or load the reference's compiled pieces, untimed
            dop853(hh.preset("paper", branch_switch=gear), 1e-3, REF_RTOL, REF_ATOL)
        for gear in GEARS:
            tot = dict(time=0.0, steps=0, nfev=0, segs=0, sim=0.0)
            for om in REF_OMEGAS:
                P = hh.preset("paper", branch_switch=gear, omega=om)
                t_end = 2 * np.pi / om if gear == "smooth" else SHARP_HORIZON
                x, el, steps, nfev, segs = dop853(P, t_end, REF_RTOL, REF_ATOL)
                for k, v in dict(time=el, steps=steps, nfev=nfev, segs=segs, sim=t_end).items():
                    tot[k] += v
                if gear == "smooth":
                    out.setdefault("truth", []).append((P, t_end, x))
            out[gear] = tot
        # matched accuracy, the smooth blend (the sharp switch slides: no reference there)
        loose = dict(time=0.0, steps=0, nfev=0, segs=0, sim=0.0, err=0.0)
        errs = {n: 0.0 for n in MATCH_NPER}
        for P, t_end, xr in out["truth"]:
            x, el, steps, nfev, segs = dop853(P, t_end, LOOSE_RTOL, LOOSE_ATOL)
            for k, v in dict(time=el, steps=steps, nfev=nfev, segs=segs, sim=t_end).items():
                loose[k] += v
            loose["err"] = max(loose["err"], np.abs(x - xr).max() / np.abs(xr).max())
            for n in MATCH_NPER:
                errs[n] = max(errs[n], np.abs(hh_final(P, t_end, n, "rk4_event") - xr).max()
                              / np.abs(xr).max())
        out["loose"] = loose
        nm = next((n for n in MATCH_NPER if errs[n] <= loose["err"]), MATCH_NPER[-1])
        best = np.inf
        for _ in range(repeat):  # (the kernels were compiled or loaded above)
            t = time.process_time()
            for P, t_end, _ in out["truth"]:
                hh_final(P, t_end, nm, "rk4_event")
            best = min(best, time.process_time() - t)
        out["match"] = dict(nper=nm, err=errs[nm], errs=errs, time=best, sim=loose["sim"])
    return out


# ------------------------------------------------------------------------------- report

def machine():
    import numba
    import scipy
    model = next((ln.split(":", 1)[1].strip() for ln in subprocess.run(
        ["lscpu"], capture_output=True, text=True).stdout.splitlines()
        if ln.startswith("Model name")), "?")
    return (f"{model}, {os.cpu_count()} cores; Python {sys.version.split()[0]}, numba "
            f"{numba.__version__}, numpy {np.__version__}, scipy {scipy.__version__}")


def main(argv):
    import warnings

    import heavyhaul as hh
    warnings.simplefilter("ignore")  # the sharp switch's ModelWarning, coarse-step notes
    repeat = int(argv[argv.index("--repeat") + 1]) if "--repeat" in argv else 3
    sharp_event = "--no-sharp-event" not in argv
    params = {g: hh.preset("paper", branch_switch=g) for g in GEARS}
    x0 = params["sharp"].preset.x0
    print(f"peers: {machine()}")
    od = OD
    steps = od["n"] * (od["trans"] + od["rec"]) * od["nper"]
    print(f"orbit diagram: {od['n']} omega in [{od['lo']}, {od['hi']}], {od['nper']} RK4 steps per "
          f"period, {od['trans']} + {od['rec']} periods ({steps:,} steps), lyapunov off, one "
          f"core, best of {repeat} (sharp/rk4_event: one run)")
    print("JAX (subprocess) ...", flush=True)
    jax_out, why = run_jax(params, x0, repeat)
    print("heavyhaul and C sweeps ...", flush=True)
    res = sweeps(params, repeat, sharp_event)
    stable = stable_sweep(params["smooth"], repeat)
    print("solve_ivp on short horizons ...", flush=True)
    sp = scipy_runs(repeat)

    print("\nagreement, final state after "
          f"{AGREE_STEPS} plain RK4 steps of {AGREE_DT} s at omega = {AGREE_OMEGA} from x0, "
          "max |x - x_heavyhaul| / max |x_heavyhaul|:")
    for gear, name, d in agreement(params, jax_out):
        print(f"  {gear:7s} {name:12s} {d:.1e}")

    print("\nthe sweep, CPU seconds (the machine is shared: wall seconds beside them); "
          "'/ heavyhaul rk4' = CPU time over heavyhaul's rk4 CPU time of the same gear (for a "
          "peer: how many times faster heavyhaul is), 'speed vs C' = C's CPU time / CPU time")
    print(f"{'peer':34s} {'configuration':18s} {'CPU (s)':>8s} {'wall (s)':>9s} "
          f"{'/ heavyhaul rk4':>16s} {'speed vs C':>11s}")
    rows = []
    for gear in GEARS:
        rows.append(("plain C -O3 -march=native", f"{gear}/rk4", res["C", gear]))
        for integ in ("rk4", "rk4_event"):
            if (integ, gear) in res:
                rows.append(("heavyhaul orbit_diagram, 1 thread", f"{gear}/{integ}",
                             res[integ, gear]))
        for r in (jax_out or {}).get("rows", []):
            if r["gear"] == gear:
                name = ("JAX vmap, RK4 in lax.fori_loop" if r["method"] == "fori"
                        else "JAX vmap, diffrax RK4 tableau")
                rows.append((name, f"{gear}/rk4", tuple(r["time"])))
    for name, conf, (cpu, wall) in rows:
        gear = conf.split("/")[0]
        print(f"{name:34s} {conf:18s} {cpu:8.2f} {wall:9.2f} {cpu / res['rk4', gear][0]:15.2f}x "
              f"{res['C', gear][0] / cpu:10.2f}x")
    if jax_out:
        print(f"JAX {jax_out['jax']}, diffrax {jax_out['diffrax']}, on {jax_out['cores']} "
              "core(s); compile times (not in the "
              "times above): " + ", ".join(f"{r['gear']}/{r['method']} {r['compile']:.1f} s"
                                           for r in jax_out["rows"]))
        print("diffrax steps per period (min, max): " + ", ".join(
            f"{r['gear']} {r['steps']}" for r in jax_out["rows"] if r["method"] == "diffrax")
            + "; all strobe points finite: " + str(all(r["finite"] for r in jax_out["rows"])))
    else:
        print(f"JAX skipped: {why}")

    print(f"\nscipy solve_ivp DOP853 + events (heavyhaul.integrate.reference), CPU time, one "
          f"period at "
          f"omega = {REF_OMEGAS} (smooth), 0 to {SHARP_HORIZON} s there (sharp: it refuses the "
          "sliding that follows)")
    print(f"{'comparison':44s} {'solve_ivp':>12s} {'heavyhaul':>12s} {'heavyhaul faster':>17s}")
    for gear in GEARS:
        s, us = sp[gear], 1e6 * res["rk4", gear][0] / steps
        per_step, per_f = 1e6 * s["time"] / s["steps"], 1e6 * s["time"] / s["nfev"]
        print(f"{gear + ': us per step (rtol 1e-11 / sweep rk4)':44s} {per_step:12.1f} "
              f"{us:12.4f} {per_step / us:16.0f}x")
        print(f"{gear + ': us per f evaluation (RK4: 4 per step)':44s} {per_f:12.2f} "
              f"{us / 4:12.4f} {per_f / (us / 4):16.0f}x")
        if ("rk4_event", gear) in res:
            ue = 1e6 * res["rk4_event", gear][0] / steps
            print(f"{gear + ': us per step (sweep rk4_event)':44s} {per_step:12.1f} "
                  f"{ue:12.4f} {per_step / ue:16.0f}x")
        if gear == "smooth":
            (cpu, _w), n, nper, labels = stable
            ue = 1e6 * cpu / n
            print(f"{gear + ': us per step (rk4_event, default step)':44s} {per_step:12.1f} "
                  f"{ue:12.4f} {per_step / ue:16.0f}x")
            print(f"  (the 64 omega at each point's default step, {nper.min()}-{nper.max()} "
                  f"steps per period, {STABLE[0]} + {STABLE[1]} periods, {n:,} steps in "
                  f"{cpu:.2f} CPU s; labels {labels})")
        print(f"  ({gear}: {s['steps']} DOP853 steps, {s['nfev']} evaluations, {s['segs']} "
              f"restarts at events, {s['sim']:.3f} simulated s in {s['time']:.1f} s)")
    lo, m = sp["loose"], sp["match"]
    a, b = lo["time"] / lo["sim"], m["time"] / m["sim"]
    print(f"{'smooth: s per simulated s, matched accuracy':44s} {a:12.3f} {b:12.5f} "
          f"{a / b:16.0f}x")
    print(f"  (solve_ivp rtol {LOOSE_RTOL:g}, atol {LOOSE_ATOL:g}: error {lo['err']:.1e}, "
          f"{lo['steps']} steps; heavyhaul simulate rk4_event, {m['nper']} steps per period: "
          f"error {m['err']:.1e}; errors at one period against rtol 1e-11, relative to max "
          f"|x|; heavyhaul at " + ", ".join(f"{n}: {e:.1e}" for n, e in m["errs"].items())
          + " steps per period)")
    sim = (od["trans"] + od["rec"]) * float(np.sum(2 * np.pi / np.linspace(od["lo"], od["hi"],
                                                                            od["n"])))
    ref = sp["smooth"]["time"] / sp["smooth"]["sim"]
    print(f"the sweep simulates {sim:.0f} s; at the rates above solve_ivp would take about "
          f"{sim * ref / 60:.0f} min (rtol {REF_RTOL:g}) or {sim * a / 60:.0f} min (rtol "
          f"{LOOSE_RTOL:g}) of CPU for the smooth blend, heavyhaul's sweep took "
          f"{res['rk4', 'smooth'][0]:.1f} s (rk4, {res['rk4', 'smooth'][0] / sim:.4f} s per "
          f"simulated s, at a step beyond RK4's stability for this blend)")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--jax-worker"]:
        print(json.dumps(jax_worker(json.loads(sys.stdin.read()))))
    else:
        sys.path.insert(0, str(HERE))
        main(sys.argv[1:])

"""Per-step time of ``simulate`` under two source trees, alternating, each call in a
process of its own: did a change of the kernels make them faster or slower?

    git worktree add /tmp/old <commit>            # or: git archive <commit> src | tar -x -C /tmp/old
    python benchmarks/ab.py /tmp/old/src src      # old, then new, ROUNDS times

Each process runs the configurations below (300,000 steps of ``simulate``, and a small
orbit sweep on one thread; best of 5 after a warm call) with ``PYTHONPATH`` set to its tree, so both use this environment's packages; the
old tree's Numba cache goes beside its sources. The table gives the best over the rounds
and the new tree's time over the old's. The final states are printed as well: a change
that should keep every number must show the same ones.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

ROUNDS = 3
N_STEPS, DT, REPEAT = 300_000, 1e-4, 5
E = {"gear_model": "envelope", "buffer.travel": 1.0, "Cc": 2000.0, "omega": 5.536}
CONFIGS = [("envelope", E, "rk4_event"), ("envelope", E, "rk4"),
           ("smooth", {"omega": 5.0}, "rk4"),
           ("sharp", {"branch_switch": "sharp", "omega": 5.0}, "rk4"),
           ("envelope sweep", E, "rk4_event")]
# the last: an orbit sweep as the report runs one (two points on one thread, the core's
# scalar section kernel, with the exponent's twin): its time per step of one trajectory
SWEEP = dict(values=[5.0, 5.536], transient=4, record=4, steps_per_period=15000)

CHILD = """
import json, sys, time, warnings
import numba
import heavyhaul as hh
N, DT, REPEAT, configs, sw = json.loads(sys.argv[1])
out = []
warnings.simplefilter("ignore")
numba.set_num_threads(1)
for name, kw, integ in configs:
    P = hh.preset("paper", **kw)
    if name.endswith("sweep"):
        vals = sw["values"]
        opts = {k: v for k, v in sw.items() if k != "values"}
        call = lambda: hh.orbit_diagram(P, "omega", vals, integrator=integ, kernel="core", **opts)
        steps = len(vals) * (sw["transient"] + sw["record"]) * sw["steps_per_period"]
    else:
        hh.simulate(P, t_end=0.01, dt=DT, integrator=integ)
        call = lambda: hh.simulate(P, t_end=N * DT, dt=DT, integrator=integ, save_every=N)
        steps = N
    call()
    best = 1e9
    for _ in range(REPEAT):
        t = time.perf_counter()
        r = call()
        best = min(best, time.perf_counter() - t)
    last = (r["strobe"].values.ravel()[-4:] if "strobe" in r else
            [r[v].values[-1] for v in list(r.data_vars)[:2]])
    out.append([best / steps, [float(v) for v in last]])
print(json.dumps(out))
"""


def run(src: str) -> list:
    env = dict(os.environ, PYTHONPATH=os.path.abspath(src))
    arg = json.dumps([N_STEPS, DT, REPEAT, CONFIGS, SWEEP])
    r = subprocess.run([sys.executable, "-c", CHILD, arg], env=env, capture_output=True,
                       text=True, check=True)
    return json.loads(r.stdout.splitlines()[-1])


def main(old: str, new: str) -> None:
    best = {old: None, new: None}
    for _ in range(ROUNDS):
        for src in (old, new):
            got = run(src)
            best[src] = got if best[src] is None else [
                [min(a[0], b[0]), b[1]] for a, b in zip(best[src], got)]
    print(f"best of {ROUNDS} rounds x {REPEAT} calls, {N_STEPS} steps of {DT} s, one process "
          f"per call, alternating")
    print(f"{'configuration':22s} {'old (us/step)':>14s} {'new (us/step)':>14s} {'new / old':>10s}"
          "  same final state")
    for (name, _, integ), (to, so), (tn, sn) in zip(CONFIGS, best[old], best[new]):
        print(f"{name + '/' + integ:22s} {to * 1e6:14.3f} {tn * 1e6:14.3f} {tn / to:10.3f}"
              f"  {so == sn}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python benchmarks/ab.py OLD_SRC NEW_SRC")
    main(sys.argv[1], sys.argv[2])

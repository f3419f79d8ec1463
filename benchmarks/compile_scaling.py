"""First-call compile time and per-step cost as the chain grows (issue 11's measurement).

A train of N masses (N = 2, 10, 50, 200): neighbours joined by an Eq. 8 gear and a
slack contact, the first held by a spring to ground, the last driven by F_p. For each N,
in a fresh process (the package's kernels as cached by earlier runs; the per-structure
generated module in an empty temporary folder):

* the first call of the core's ``kernels.integrate`` on the new structure, and its
  per-step time (best of 3),
* for N <= ``codegen.MAX_MASSES`` also the first call of the generated plain-RK4
  accelerator (source written, imported, compiled) and its per-step time.

The core compiles once for every structure (run the suite or ``make bench`` first so
that its cache is warm); the generator unrolls the state into scalars, so its compile
time grows with N. Usage: ``python benchmarks/compile_scaling.py [N ...]``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

CHILD = r"""
import json, sys, time
import numpy as np
import heavyhaul as hh
from heavyhaul.integrate import kernels as K
from heavyhaul.integrate import codegen
from heavyhaul.models import elements as el
from heavyhaul.models.chain import Chain, Element, contact_block, eq8_block

N = int(sys.argv[1])
P = hh.preset("paper")
gear, contact = eq8_block(P), contact_block(P)
elements = [Element("hold", el.SPRING, 0, -1, (5e6, 1.4e5, 0.0))]
for i in range(N - 1):
    elements += [Element(f"gear{i}", el.EQ8, i, i + 1, gear),
                 Element(f"contact{i}", el.CONTACT, i, i + 1, contact)]
elements.append(Element("drive", el.HARMONIC, -1, N - 1, (5e5, 5.0, 0.0)))
chain = Chain(tuple([415.0] * N), tuple(f"m{i}" for i in range(N)), tuple(elements))
pk = chain.pack()
y0 = np.zeros(2 * N)
y0[N:] = 0.01 * np.sin(np.arange(N))
out, ylast, stat = np.empty((1, 2 * N)), np.empty(2 * N), np.zeros(5, dtype=np.int64)
steps = max(2000, 400_000 // N)
def best(call):
    call()
    b = 1e9
    for _ in range(3):
        t = time.perf_counter(); call(); b = min(b, time.perf_counter() - t)
    return b

ch = pk.kernel()
plan = lambda n: K.plan(0, 1e-5, 0, 1, 1, n, K.RK4, 10.0)
t = time.perf_counter()
K.integrate(y0, pk.state0(), plan(1), ch, out, ylast, stat)
core_first = time.perf_counter() - t
core = best(lambda: K.integrate(y0, pk.state0(), plan(steps), ch, out, ylast, stat))
gen_first = gen = float("nan")
if N <= codegen.MAX_MASSES:
    t = time.perf_counter()
    kern = codegen.plain_kernel(pk)
    kern(y0, pk.state0(), plan(1), ch, out, ylast, stat)
    gen_first = time.perf_counter() - t
    gen = best(lambda: kern(y0, pk.state0(), plan(steps), ch, out, ylast, stat))
print(json.dumps(dict(N=N, elements=len(elements), core_first_s=core_first,
                      core_us_per_step=1e6 * core / steps, generated_first_s=gen_first,
                      generated_us_per_step=1e6 * gen / steps)))
"""


def main(sizes):
    print(f"{'masses':>6s} {'elements':>8s} {'core first call (s)':>19s} {'core us/step':>12s} "
          f"{'generated first call (s)':>24s} {'generated us/step':>17s}")
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            env = {**os.environ, "HEAVYHAUL_CACHE_DIR": tmp}
            r = subprocess.run([sys.executable, "-c", CHILD, str(n)], env=env,
                               capture_output=True, text=True, timeout=1800)
            if r.returncode != 0:
                print(f"{n:6d} failed: {r.stderr.strip().splitlines()[-1]}", flush=True)
                continue
            d = json.loads(r.stdout.strip().splitlines()[-1])
            print(f"{d['N']:6d} {d['elements']:8d} {d['core_first_s']:19.2f} "
                  f"{d['core_us_per_step']:12.3f} {d['generated_first_s']:24.1f} "
                  f"{d['generated_us_per_step']:17.3f}", flush=True)


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [2, 10, 50, 200])

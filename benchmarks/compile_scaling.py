"""First-call compile time and per-step cost as the chain grows (issue 11's measurement).

A train of N masses (N = 2, 10, 50, 200): neighbours joined by an Eq. 8 gear and a
slack contact, the first held by a spring to ground, the last driven by F_p. For each N,
in a fresh process with empty caches (the per-structure generated module and Numba's
cache in a temporary folder):

* the first call of the generated plain-RK4 kernel (source written, imported, compiled),
* the per-step time of the generated kernel and of the generic kernel (run-time switch
  on element kinds, array state), best of 3.

The generator unrolls the state into scalars, so its source and compile time grow with
N; the generic kernel compiles once for every structure. This says which form a train of
hundreds of vehicles can use. Usage: ``python benchmarks/compile_scaling.py [N ...]``.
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
t = time.perf_counter()
kern = codegen.plain_kernel(pk)
kern(y0, 0, 1e-5, 0, 1, 1, 1, 10.0, pk.minv, pk.p, out, ylast, stat)
compile_s = time.perf_counter() - t

def best(call):
    call()
    b = 1e9
    for _ in range(3):
        t = time.perf_counter(); call(); b = min(b, time.perf_counter() - t)
    return b

gen = best(lambda: kern(y0, 0, 1e-5, 0, 1, 1, steps, 10.0, pk.minv, pk.p, out, ylast, stat))
generic = best(lambda: K.integrate(y0, 0, 1e-5, 0, 1, 1, steps, K.RK4, 10.0, *pk.args(), out,
                                   ylast, stat))
src = len(codegen._source(codegen.structure(pk)))
print(json.dumps(dict(N=N, elements=len(elements), source_chars=src, compile_s=compile_s,
                      generated_us_per_step=1e6 * gen / steps,
                      generic_us_per_step=1e6 * generic / steps)))
"""


def main(sizes):
    print(f"{'masses':>6s} {'elements':>8s} {'source (chars)':>14s} {'first call (s)':>14s} "
          f"{'generated us/step':>17s} {'generic us/step':>15s}")
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            env = {**os.environ, "HEAVYHAUL_CACHE_DIR": tmp}
            t = time.perf_counter()
            try:
                r = subprocess.run([sys.executable, "-c", CHILD, str(n)], env=env,
                                   capture_output=True, text=True, timeout=900)
            except subprocess.TimeoutExpired:
                print(f"{n:6d} {'':8s} {'':14s} {'> 900 (stopped)':>14s}")
                continue
            if r.returncode != 0:
                lines = r.stderr.strip().splitlines()
                why = next((ln for ln in reversed(lines) if "Error" in ln or "unsupported" in ln),
                           lines[-1] if lines else "")
                print(f"{n:6d} generated kernel failed to compile after "
                      f"{time.perf_counter() - t:.0f} s: {why.strip()}", flush=True)
                continue
            d = json.loads(r.stdout.strip().splitlines()[-1])
            print(f"{d['N']:6d} {d['elements']:8d} {d['source_chars']:14d} {d['compile_s']:14.1f} "
                  f"{d['generated_us_per_step']:17.3f} {d['generic_us_per_step']:15.3f}",
                  flush=True)


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [2, 10, 50, 200])

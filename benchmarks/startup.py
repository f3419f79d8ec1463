"""The CLI's fixed cost (issue 13, goal 6): time from the interpreter's start to the
sweep's first step, with a warm cache.

Each run is a fresh process of ``heavyhaul orbit-diagram`` on a small sweep (the
command below). It starts the clock, imports the CLI, wraps ``run_points`` (the
sweep's first call into the kernels) to read the clock there, and runs the command
in-process, so the figure holds everything before the first step: imports, parsing,
model building, the time estimate's calibration run and loading the compiled kernels
from the disk cache. The interpreter's own start (``python -c pass``) is measured apart
and added. Best of REPEAT, wall and CPU time; a first run fills the cache.

    python benchmarks/startup.py

Then the CPU time of the phases before the first step, in one fresh process: imports
(the CLI, numpy, numba, xarray, the analysis modules), the first sweep call (loading the
compiled kernels from the cache) and a calibration-sized call at the default step.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

REPEAT = 5
ARGS = ["orbit-diagram", "--range", "4:6", "--n", "16", "--transient", "2", "--record", "2",
        "--out", "/tmp/heavyhaul-startup.nc"]
CHILD = r"""
import json, sys, time
t0, c0 = time.perf_counter(), time.process_time()
from heavyhaul.cli import main
from heavyhaul.sweep import local
calls = []  # the estimate's calibration calls come first; the sweep's is the last
inner = local.run_points
def run_points(*a, **k):
    calls.append(dict(wall=time.perf_counter() - t0, cpu=time.process_time() - c0))
    return inner(*a, **k)
local.run_points = run_points
import heavyhaul.analysis.orbit as O
O.run_points = run_points
sys.argv = ["heavyhaul", *sys.argv[1:]]
try:
    main()
except SystemExit:
    pass
sys.stderr.write("\nSTARTUP " + json.dumps(dict(calls[-1], n=len(calls))) + "\n")
"""


PHASES = r"""
import json, time
c = time.process_time()
out = {}
def lap(name):
    global c
    n = time.process_time(); out[name] = n - c; c = n
import heavyhaul.cli; lap("import heavyhaul.cli")
import numpy; lap("import numpy")
import numba; lap("import numba")
import xarray; lap("import xarray")
from heavyhaul.analysis.orbit import orbit_diagram; lap("import heavyhaul.analysis.orbit")
import warnings; warnings.simplefilter("ignore")
v = [5.0] * 16
orbit_diagram("paper", "omega", v, transient=0, record=2, steps_per_period=64)
lap("first sweep call (kernels from the cache)")
orbit_diagram("paper", "omega", v, transient=0, record=2); lap("a calibration run (2 periods)")
print("PHASES " + json.dumps(out))
"""


def phases():
    r = subprocess.run([sys.executable, "-c", PHASES], capture_output=True, text=True)
    line = [x for x in r.stdout.splitlines() if x.startswith("PHASES ")]
    if r.returncode or not line:
        sys.exit(f"startup: the phases failed:\n{r.stderr[-2000:]}")
    return json.loads(line[-1][7:])


def once(args):
    r = subprocess.run([sys.executable, "-c", CHILD, *args], capture_output=True, text=True)
    line = [x for x in r.stderr.splitlines() if x.startswith("STARTUP ")]
    if r.returncode or not line:
        sys.exit(f"startup: the command failed:\n{r.stderr[-2000:]}")
    return json.loads(line[-1][8:])


def interpreter():
    best = float("inf")
    for _ in range(REPEAT):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        best = min(best, time.perf_counter() - t)
    return best


def main():
    once(ARGS)  # fill the cache
    runs = [once(ARGS) for _ in range(REPEAT)]
    py = interpreter()
    wall = min(r["wall"] for r in runs)
    cpu = min(r["cpu"] for r in runs)
    print(f"\nCLI fixed cost, warm cache: heavyhaul {' '.join(ARGS)}")
    print(f"{'python -c pass':44s} {py:7.3f} s")
    print(f"{'start to the first step, wall (best of %d)' % REPEAT:44s} {wall + py:7.3f} s   "
          f"(target < 0.5 s)")
    print(f"{'start to the first step, CPU (best of %d)' % REPEAT:44s} {cpu + py:7.3f} s")
    print("of which, CPU in one process:")
    for name, t in phases().items():
        print(f"  {name:42s} {t:7.3f} s")
    return wall + py


if __name__ == "__main__":
    main()

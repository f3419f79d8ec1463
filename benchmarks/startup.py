"""The CLI's fixed cost (issue 13, goal 6): time from the interpreter's start to the
sweep's first step, with a warm cache, and from its last step to the end of the command.

Each run is a fresh process of ``heavyhaul orbit-diagram`` on a small sweep (the
command below). It starts the clock, imports the CLI, wraps ``sweep_batch`` (the
sweep's calls into the kernels) and runs the command in-process. The wrapper reads the
clock when each call returns; after the command it runs every call again on copies of
its arguments, now with every kernel loaded, which is the sweep's own time. So:

* **before the first step** = the first call's return - its rerun's time: imports,
  parsing, model building, the time estimate, and loading the compiled kernels from the
  disk cache (which happens inside the call);
* **the whole call less the sweep** = the command's end - the reruns' time: the above,
  and the checkpoints, building the result and writing the NetCDF file.

The interpreter's own start (``python -c pass``) is measured apart and added. Best of
REPEAT, wall and CPU time; a first run fills the caches (the kernels and the estimate's
calibration, which is remembered).

    python benchmarks/startup.py
    python benchmarks/startup.py blas [N]   # heavyhaul's BLAS probe against Numba's
    python benchmarks/startup.py bytecode [N]   # the imports with and without byte code
    python benchmarks/startup.py registry [N]   # heavyhaul's cache load against Numba's
    python benchmarks/startup.py scheduler [N]   # xarray's dask-scheduler question, both ways

Then the CPU time of the phases, in one fresh process, and three floors: a fresh process
that imports numpy and numba and calls one trivial ``@njit(cache=True)`` function from
the cache, as Numba does it (its first cache load builds Numba's registries, and its
BLAS probe imports ``scipy.linalg`` where scipy is installed); the same after ``import
heavyhaul``, which installs heavyhaul's probe (``heavyhaul._lazyblas``); and the same
function loaded as one of heavyhaul's generated modules, which heavyhaul's cache load
(``heavyhaul._lazyregistry``) loads without the registries: the floor of any heavyhaul
command that calls a cached kernel. Last, with dask installed, xarray's
import and first Dataset in fresh processes, with heavyhaul's lazy record of dask
(``heavyhaul._lazydask``) and with xarray's own, which imports ``dask.array``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPEAT = 5
ARGS = ["orbit-diagram", "--range", "4:6", "--n", "16", "--transient", "2", "--record", "2",
        "--out", "/tmp/heavyhaul-startup.nc"]
CHILD = r"""
import copy, json, sys, time
t0, c0 = time.perf_counter(), time.process_time()
from heavyhaul.cli import main
from heavyhaul.sweep import local
calls = []
def registries():  # Numba's registries built (its target context refreshed)
    from numba.core.registry import cpu_target
    return bool(cpu_target.target_context._registries)
inner = local.sweep_batch
def sweep_batch(*a, **k):
    saved = copy.deepcopy((a, k))
    r = inner(*a, **k)
    calls.append(dict(wall=time.perf_counter() - t0, cpu=time.process_time() - c0, args=saved,
                      linalg="scipy.linalg" in sys.modules,
                      registries=registries()))
    return r
local.sweep_batch = sweep_batch
sys.argv = ["heavyhaul", *sys.argv[1:]]
try:
    main()
except SystemExit:
    pass
out = dict(exit_wall=time.perf_counter() - t0, exit_cpu=time.process_time() - c0,
           end_wall=calls[0]["wall"], end_cpu=calls[0]["cpu"], n=len(calls),
           linalg=calls[0]["linalg"], registries=calls[0]["registries"],
           distributed="distributed" in sys.modules)
for i, call in enumerate(calls):  # again, every kernel loaded: the batches' own time
    a, k = call.pop("args")
    w, c = time.perf_counter(), time.process_time()
    inner(*a, **k)
    w, c = time.perf_counter() - w, time.process_time() - c
    if i == 0:
        out.update(first_wall=w, first_cpu=c)
    out["sweep_wall"] = out.get("sweep_wall", 0.0) + w
    out["sweep_cpu"] = out.get("sweep_cpu", 0.0) + c
sys.stderr.write("\nSTARTUP " + json.dumps(out) + "\n")
"""

FLOOR = r"""
from numba import njit
@njit(cache=True)
def f(x):
    return x + 1.0
"""
FLOOR_CALL = ("import time; t = time.perf_counter(); import numpy, numba; {before}"
              "from floor_f import f; f(1.0); print(time.perf_counter() - t)")
# the same file loaded as a module of heavyhaul's generated kernels
FLOOR_OURS = ("import time; t = time.perf_counter(); import numpy, numba; import heavyhaul; "
              "import importlib.util, sys; "
              "s = importlib.util.spec_from_file_location('heavyhaul_kernels.floor_f', "
              "'floor_f.py'); m = importlib.util.module_from_spec(s); sys.modules[s.name] = m; "
              "s.loader.exec_module(m); m.f(1.0); t = time.perf_counter() - t; "
              "from numba.core.registry import cpu_target; "
              "assert not cpu_target.target_context._registries, 'registries built'; print(t)")
# heavyhaul's import, which installs the probe; floor() runs the floors with
# HEAVYHAUL_VECTOR_BITS=256, so that the first two load the same cache entry (which also skips
# heavyhaul._simd's read of the host's features: this floor is a little below a command's)
LAZY_BLAS = "import heavyhaul; "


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
from heavyhaul.analysis.orbit import orbit_diagram; lap("import heavyhaul.analysis.orbit")
import warnings; warnings.simplefilter("ignore")
v = [5.0] * 16
orbit_diagram("paper", "omega", v, transient=0, record=2, steps_per_period=64)
lap("a first tiny sweep (kernels, xarray)")
ds = orbit_diagram("paper", "omega", v, transient=0, record=2, steps_per_period=64)
lap("the same sweep again")
from heavyhaul.results import save
save(ds, "/tmp/heavyhaul-startup-phases.nc"); lap("its first NetCDF file (netCDF4)")
print("PHASES " + json.dumps(out))
"""


def phases():
    r = subprocess.run([sys.executable, "-c", PHASES], capture_output=True, text=True)
    line = [x for x in r.stdout.splitlines() if x.startswith("PHASES ")]
    if r.returncode or not line:
        sys.exit(f"startup: the phases failed:\n{r.stderr[-2000:]}")
    return json.loads(line[-1][7:])


def once(args, before=""):
    r = subprocess.run([sys.executable, "-c", before + CHILD, *args], capture_output=True,
                       text=True)
    line = [x for x in r.stderr.splitlines() if x.startswith("STARTUP ")]
    if r.returncode or not line:
        sys.exit(f"startup: the command failed:\n{r.stderr[-2000:]}")
    return json.loads(line[-1][8:])


def best_time(argv, cwd=None):
    best = float("inf")
    for _ in range(REPEAT):
        t = time.perf_counter()
        subprocess.run(argv, check=True, cwd=cwd)
        best = min(best, time.perf_counter() - t)
    return best


def floor():
    """Fresh processes: numpy, numba and one trivial cached function's first call, timed
    in the process as the command is (so without the interpreter's exit), as Numba does
    it, after ``import heavyhaul`` (its BLAS probe) and as heavyhaul's (its cache load),
    alternated; best of REPEAT each. All with 256-bit vectors, so that the first two load
    the same cache entry."""
    calls = {"numba": FLOOR_CALL.format(before=""), "lazy": FLOOR_CALL.format(before=LAZY_BLAS),
             "ours": FLOOR_OURS}
    best = dict.fromkeys(calls, float("inf"))
    with tempfile.TemporaryDirectory() as d:
        Path(d, "floor_f.py").write_text(FLOOR)
        env = {**os.environ, "HEAVYHAUL_VECTOR_BITS": "256"}
        env.pop("NUMBA_CPU_FEATURES", None)
        for code in calls.values():  # fill the cache
            subprocess.run([sys.executable, "-c", code], check=True, cwd=d, env=env,
                           capture_output=True)
        for _ in range(REPEAT):
            for name, code in calls.items():
                r = subprocess.run([sys.executable, "-c", code], check=True, cwd=d, env=env,
                                   capture_output=True, text=True)
                best[name] = min(best[name], float(r.stdout))
    return best


FIRST_DATASET = ("import time; t = time.perf_counter(); import xarray as xr; {before}"
                 "import heavyhaul; xr.Dataset({{'a': ('x', [1.0])}}); "
                 "print(time.perf_counter() - t)")
# xarray's own record of dask made before heavyhaul's import: its first Dataset imports
# dask.array, as before heavyhaul._lazydask
EAGER = "from xarray.namedarray import pycompat; pycompat.array_type('dask'); "


def lazy_dask():
    """A fresh process's xarray import and first Dataset, with heavyhaul's lazy record of
    dask and with xarray's own (which imports dask.array), alternated; best of REPEAT
    each, timed in the process. None without dask."""
    import importlib.util

    if importlib.util.find_spec("dask") is None:
        return None
    best = {"lazy": float("inf"), "eager": float("inf")}
    for _ in range(REPEAT):
        for name, before in (("lazy", ""), ("eager", EAGER)):
            r = subprocess.run([sys.executable, "-c", FIRST_DATASET.format(before=before)],
                               check=True, capture_output=True, text=True)
            best[name] = min(best[name], float(r.stdout))
    return best


def main():
    once(ARGS)  # fill the caches
    runs = [once(ARGS) for _ in range(REPEAT)]
    py = best_time([sys.executable, "-c", "pass"])
    before = {x: min(r[f"end_{x}"] - r[f"first_{x}"] for r in runs) + py for x in ("wall", "cpu")}
    total = {x: min(r[f"exit_{x}"] - r[f"sweep_{x}"] for r in runs) + py for x in ("wall", "cpu")}
    base = {name: t + py for name, t in floor().items()}
    print(f"\nCLI fixed cost, warm caches: heavyhaul {' '.join(ARGS)}")
    rows = [("python -c pass", py),
            ("Numba floor (numpy, numba, one cached call)", base["numba"]),
            ("  the same after import heavyhaul (its BLAS probe)", base["lazy"]),
            ("  the same as heavyhaul's kernel (no registries)", base["ours"]),
            (f"start to the first step, wall (best of {REPEAT})", before["wall"]),
            (f"start to the first step, CPU (best of {REPEAT})", before["cpu"]),
            (f"the whole call less the sweep, wall (best of {REPEAT})", total["wall"]),
            (f"the whole call less the sweep, CPU (best of {REPEAT})", total["cpu"])]
    for name, t in rows:
        print(f"{name:52s} {t:7.3f} s" + ("   (target < 0.5 s)" if "first step, wall" in name
                                          else ""))
    print("of which, CPU in one process:")
    for name, t in phases().items():
        print(f"  {name:48s} {t:7.3f} s")
    ab = lazy_dask()
    if ab is not None:
        print(f"import xarray and its first Dataset, wall (best of {REPEAT}, alternated): "
              f"{ab['lazy']:.3f} s; with xarray's own record of dask (it imports dask.array): "
              f"{ab['eager']:.3f} s")
    return before["wall"]


# both arms import heavyhaul before the clock starts (so neither times the package's own
# import); then each takes out heavyhaul's watchers for the imports named, and so keeps
# Numba's own behaviour there
HEAVYHAUL_FIRST = "import sys, heavyhaul\n"


def without(*watched):
    """Code for before the clock: heavyhaul imported, its watchers of ``watched`` out."""
    return HEAVYHAUL_FIRST + "".join(
        "from heavyhaul._onimport import _Watch\n"
        f"kept = [f for f in sys.meta_path if not (isinstance(f, _Watch) and f.name == {w!r})]\n"
        f"assert len(kept) == len(sys.meta_path) - 1, 'no watcher for {w} to take out'\n"
        "sys.meta_path = kept\n" for w in watched)


SPANS = {"first": ("end", "first", "start to the first step"),
         "whole": ("exit", "sweep", "the whole call less the sweep")}


def alternated(mode, arms, n, span="first"):
    """Each arm's start to the first step (``span="whole"``: the whole call less the
    sweep), alternated n times after a run each that fills the caches; every run's
    check (a key of its result, expected value) holds."""
    import statistics

    end, start, what = SPANS[span]
    for before, _ in arms.values():
        once(ARGS, before)
    runs = {name: [] for name in arms}
    for _ in range(n):
        for name, (before, (key, expected)) in arms.items():
            r = once(ARGS, before)
            if r[key] != expected:
                sys.exit(f"startup {mode}: {name}: {key} is {r[key]}, expected {expected}")
            runs[name].append((r[f"{end}_wall"] - r[f"{start}_wall"],
                               r[f"{end}_cpu"] - r[f"{start}_cpu"]))
    print(f"{what} (without the interpreter's start and heavyhaul's import), {n} runs "
          f"each, alternated: heavyhaul {' '.join(ARGS)}")
    for name, v in runs.items():
        wall, cpu = [w for w, _ in v], [c for _, c in v]
        print(f"  {name:18s} wall best {min(wall):.3f} s, median {statistics.median(wall):.3f} s;"
              f" CPU best {min(cpu):.3f} s, median {statistics.median(cpu):.3f} s")


def blas(n=15):
    """The start to the first step with heavyhaul's BLAS probe and with Numba's own
    (which imports scipy.linalg), alternated n times: best and median, wall and CPU.
    Both arms build Numba's registries (Numba's cache load), where the probe is made;
    each run's scipy.linalg at the first step is checked (not imported with heavyhaul's
    probe, imported with Numba's)."""
    load = "numba.core.caching"
    alternated("blas", {"heavyhaul's probe": (without(load), ("linalg", False)),
                        "Numba's probe": (without(load, "numba.np.arraymath"),
                                          ("linalg", True))}, n)


def registry(n=15):
    """The start to the first step with heavyhaul's cache load (no registries) and with
    Numba's (which builds them), alternated n times: best and median, wall and CPU.
    Each run is checked for the registries at the first step."""
    alternated("registry", {"heavyhaul's load": (without(), ("registries", False)),
                            "Numba's load": (without("numba.core.caching"),
                                             ("registries", True))}, n)


def scheduler(n=15):
    """The whole call less the sweep with heavyhaul's answer to xarray's question for
    the dask scheduler and with xarray's own (which imports distributed), alternated n
    times: best and median, wall and CPU. Each run is checked for distributed at its
    end."""
    xarrays = (HEAVYHAUL_FIRST + "import heavyhaul._lazydask as L\n"
               "L.install_scheduler = lambda: False\n")
    alternated("scheduler", {"heavyhaul's answer": (without(), ("distributed", False)),
                             "xarray's own": (xarrays, ("distributed", True))}, n, "whole")


IMPORTS = ("import time; t = time.perf_counter(); "
           "import heavyhaul.cli, heavyhaul.analysis.orbit, heavyhaul.sweep.local; "
           "print(time.perf_counter() - t)")


def bytecode(n=10):
    """The import of the modules a sweep needs, with the sources' byte code (as
    ``make setup`` writes it) and from a copy of the sources without any (as an editable
    install leaves it where ``PYTHONDONTWRITEBYTECODE`` is set), alternated n times:
    best and median, wall."""
    import shutil
    import statistics

    import compileall

    import heavyhaul

    package = Path(heavyhaul.__file__).parent
    compileall.compile_dir(package, quiet=1)  # the byte code as the sources are now
    with tempfile.TemporaryDirectory() as d:
        shutil.copytree(package, Path(d, "src", "heavyhaul"),
                        ignore=shutil.ignore_patterns("__pycache__"))
        bare = {**os.environ, "PYTHONPATH": str(Path(d, "src")), "PYTHONDONTWRITEBYTECODE": "1"}
        arms = {"with byte code": None, "without": bare}
        runs = {name: [] for name in arms}
        for _ in range(n):
            for name, env in arms.items():
                r = subprocess.run([sys.executable, "-c", IMPORTS], env=env, check=True,
                                   capture_output=True, text=True)
                runs[name].append(float(r.stdout))
        if any(Path(d, "src").rglob("*.pyc")):
            sys.exit("startup bytecode: the copy without byte code got some")
    print(f"{IMPORTS.split('; ')[2]}, wall, {n} runs each, alternated:")
    for name, v in runs.items():
        print(f"  {name:15s} best {min(v):.3f} s, median {statistics.median(v):.3f} s")


if __name__ == "__main__":
    if sys.argv[1:2] == ["blas"]:
        blas(*map(int, sys.argv[2:3]))
    elif sys.argv[1:2] == ["scheduler"]:
        scheduler(*map(int, sys.argv[2:3]))
    elif sys.argv[1:2] == ["registry"]:
        registry(*map(int, sys.argv[2:3]))
    elif sys.argv[1:2] == ["bytecode"]:
        bytecode(*map(int, sys.argv[2:3]))
    else:
        main()

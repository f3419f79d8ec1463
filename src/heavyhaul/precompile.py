"""Compile the integration kernels into Numba's cache before the first run.

``heavyhaul compile`` (which ``make setup`` runs once the package is installed) does
what a first run would otherwise do on its way: Numba compiles the core kernels
(:mod:`heavyhaul.integrate.kernels`) and the orbit sweeps' section kernels
(:mod:`heavyhaul.integrate.sections`) once per installation and keeps their machine code
in its cache, from where every later run loads it. Each kernel takes the chain, its
parameters and its laws as run-time arrays, so one compile serves every preset, gear and
parameter value. The SIMD lane modules are one per chain, law form and method: it
compiles two of them with ``rk4_event`` (:data:`LANE_MODELS`: the paper preset's gear,
which a default orbit diagram of 16 points or more runs on, and the envelope gear with
the report's settings), each in a process of its own beside the core kernels' compile.
Other lane modules and the plain-RK4 accelerators of small
chains compile on their first use. Kernels already cached are loaded, not compiled again.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Callable

from .report.runs import ENVELOPE


def sweep_kernels() -> None:
    """One tiny orbit sweep: ``sections.sweep`` with the Lyapunov twin, the steps it
    calls, and ``kernels.element_kinematics``."""
    from .analysis.orbit import orbit_diagram

    orbit_diagram("paper", "omega", [5.0], transient=0, record=2, steps_per_period=400,
                  integrator="rk4_event", kernel="core")


def _trajectory_kernel() -> None:
    """One short time history: ``kernels.integrate``, which ``simulate`` and the
    impact test run."""
    from .simulation import simulate

    simulate("paper", t_end=0.01)


# (what, how, the module and the function whose cache entry tells whether it is cached)
STEPS: tuple[tuple[str, Callable[[], None], str, str], ...] = (
    ("the orbit sweeps' kernels (integrate/sections.py and the steps of integrate/kernels.py)",
     sweep_kernels, "sections", "sweep"),
    ("the time histories' kernel (integrate/kernels.py, integrate)", _trajectory_kernel,
     "kernels", "integrate"),
)


# (what, the paper preset's parameters set) of each lane module compiled beside the core:
# the quick report's two omega sweeps and the full report's omega_default run on them
# (heavyhaul.report.items; tests/test_precompile.py checks every run given lane_min)
LANE_MODELS: tuple[tuple[str, dict], ...] = (
    ("the paper preset's gear", {}),
    ("the envelope gear with the report's settings", ENVELOPE),
)
LANES_WHAT = ("the SIMD lane modules of " + " and of ".join(w for w, _ in LANE_MODELS)
              + " (rk4_event, integrate/lanes.py), a process each")


def _lane_model(params: dict):
    from .model import as_model
    from .params import Params

    return as_model(Params("paper", {k: str(v) for k, v in params.items()}))


def lane_kernel(i: int) -> None:
    """A one-point sweep on the lanes (``lane_min`` 1) of model ``i`` of
    :data:`LANE_MODELS`: its lane module compiles (or loads)."""
    from .analysis.orbit import orbit_diagram

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the coarse step's warning
        orbit_diagram(_lane_model(LANE_MODELS[i][1]), "omega", [5.0], transient=0, record=2,
                      steps_per_period=400, integrator="rk4_event", kernel="lanes",
                      lane_min=1, device="cpu")


def lane_module_cold(i: int) -> bool:
    """Whether Numba's cache lacks the lane module of model ``i`` of :data:`LANE_MODELS`."""
    from .integrate import kernels as K
    from .integrate import lanes

    pk = _lane_model(LANE_MODELS[i][1]).chain.pack()
    mod = lanes.module(pk, dict(lanes.form(pk, pk.p)), K.RK4_EVENT, note=False)
    return lanes.cold(mod.__file__)


def lanes_cached() -> bool:
    """Whether Numba's cache holds the lane module of every model of :data:`LANE_MODELS`."""
    return not any(lane_module_cold(i) for i in range(len(LANE_MODELS)))


def cached(module: str, function: str) -> bool:
    """Whether Numba's cache holds an entry of ``module.function`` (of heavyhaul.integrate)."""
    import importlib

    from .integrate import _cache

    # importing the module drops its entries compiled against other force laws (guard)
    path = Path(importlib.import_module(f"heavyhaul.integrate.{module}").__file__)
    return any(_cache._cache_folder(path).glob(f"{path.stem}.{function}-*.nbi"))


def compile_kernels(say: Callable[[str], None] = print) -> list[tuple[str, float]]:
    """Compile (or load) every kernel of :data:`STEPS`; ``say`` gets a line before and
    after each. Returns ``(what, seconds)`` for each."""
    from .integrate import _cache

    said, _cache._said = _cache._said, True  # its lines say what compiles: no logger note
    done = []
    t_lanes, beside = time.perf_counter(), []
    try:
        cold = [i for i in range(len(LANE_MODELS)) if lane_module_cold(i)]
        say(f"compiling {LANES_WHAT}" if cold else f"loading {LANES_WHAT} (cached)")
        for i in cold:  # beside this process, which compiles the core meanwhile
            err = tempfile.TemporaryFile()  # (a file: a full pipe would block the child)
            beside.append((subprocess.Popen(
                [sys.executable, "-c", f"from heavyhaul.precompile import lane_kernel; "
                 f"lane_kernel({i})"], stdout=subprocess.DEVNULL, stderr=err), err))
        for what, step, module, function in STEPS:
            say(f"loading {what} (cached)" if cached(module, function) else f"compiling {what}")
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # Numba's own, e.g. a cache it cannot write
                step()
            done.append((what, time.perf_counter() - t0))
            say(f"  {done[-1][1]:.1f} s")
            if not cached(module, function):
                say(f"  not cached: Numba could not write its cache beside {module}.py; set "
                    "NUMBA_CACHE_DIR to a writable folder, or each run compiles again")
        if beside:
            say(f"waiting for {LANES_WHAT}")
            failed = []
            for p, err in beside:
                if p.wait() != 0:
                    err.seek(0)
                    lines = err.read().decode(errors="replace").strip().splitlines()
                    failed.append(lines[-1] if lines else "no error printed")
                err.close()
            beside = []
            if failed:
                say("  not compiled (they compile on their first use instead): "
                    + "; ".join(failed))
            elif not lanes_cached():
                say("  not cached: Numba could not write their cache; set NUMBA_CACHE_DIR to "
                    "a writable folder, or each first use compiles them again")
        done.append((LANES_WHAT, time.perf_counter() - t_lanes))
        say(f"  {done[-1][1]:.1f} s")
    finally:
        for p, err in beside:  # Ctrl-C here: the other processes go too
            p.kill()
            p.wait()
            err.close()
        _cache._said = said
    return done

"""Compile the integration kernels into Numba's cache before the first run.

``heavyhaul compile`` (which ``make setup`` runs once the package is installed) does
what a first run would otherwise do on its way: Numba compiles the core kernels
(:mod:`heavyhaul.integrate.kernels`) and the orbit sweeps' section kernels
(:mod:`heavyhaul.integrate.sections`) once per installation and keeps their machine code
in its cache, from where every later run loads it. Each kernel takes the chain, its
parameters and its laws as run-time arrays, so one compile serves every preset, gear and
parameter value; only the SIMD lane modules (one per chain, law form and method, used by
sweeps of 16 points or more) and the plain-RK4 accelerators of small chains compile on
their first use. Kernels already cached are loaded, not compiled again.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Callable


def sweep_kernels() -> None:
    """One tiny orbit sweep: ``sections.sweep`` with the Lyapunov twin, the steps it
    calls, and ``kernels.element_outputs``."""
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
    try:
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
    finally:
        _cache._said = said
    return done

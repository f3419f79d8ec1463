"""First calls from empty caches, and the per-step cost of what they compiled.

In a fresh process with empty Numba and heavyhaul caches (temporary folders):
the first ``simulate`` of the paper preset with ``integrator="rk4"`` (the generated
accelerator, with the laws it calls) and then with ``"rk4_event"`` (the core kernels),
each 0.01 s of simulated time, so the time is compiling. Then, with everything
compiled, nanoseconds per RK4 step of the accelerator and of the core for both
switches (``bench.time_kernel``, 300,000 steps, best of 9).

Run it in two checkouts to compare them (each with its own ``PYTHONPATH``):

    python benchmarks/first_call.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import sys, time, warnings
warnings.simplefilter("ignore")
sys.path.insert(0, sys.argv[1])
t0 = time.perf_counter()
import heavyhaul as hh
import bench
print(f"import heavyhaul: {time.perf_counter() - t0:.1f} s")
for integ in ("rk4", "rk4_event"):
    t0 = time.perf_counter()
    hh.simulate(hh.preset("paper"), t_end=0.01, integrator=integ)
    print(f"first simulate(integrator={integ!r}): {time.perf_counter() - t0:.1f} s")
bench.REPEAT = 9
for switch in ("sharp", "smooth"):
    P = hh.preset("paper", branch_switch=switch, omega=bench.OMEGA)
    tg, _ = bench.time_kernel(P, True)
    tk, _ = bench.time_kernel(P, False)
    n = bench.N_STEPS
    print(f"{switch}: accelerator {tg * 1e9 / n:.0f} ns/step, core {tk * 1e9 / n:.0f} ns/step")
"""


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "HEAVYHAUL_CACHE_DIR": tmp, "NUMBA_CACHE_DIR": str(Path(tmp) / "nb")}
        subprocess.run([sys.executable, "-c", CHILD, str(Path(__file__).parent)], env=env,
                       check=True)


if __name__ == "__main__":
    main()

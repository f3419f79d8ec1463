"""The width of the SIMD vectors Numba compiles for.

On CPUs with AVX-512, LLVM's tuning for Intel cores prefers 256-bit vectors (a
frequency concern of early AVX-512 chips), so the lane kernels
(:mod:`heavyhaul.integrate.lanes`), whose loops over 16 lanes vectorise, ran 4 doubles
wide where the CPU takes 8. Measured on the development machine (Rocket Lake, 2 cores;
``python benchmarks/lanes.py steps``), one vector RK4 step of the paper chain at its
x0, ns per lane, 4 wide -> 8 wide: sharp switch 156.0 -> 115.3, smooth blend
178.9 -> 142.1, envelope gear 191.6 -> 149.0. The arithmetic of each lane is the same either way (no sums across lanes, no
reassociation), so the results are the same bits.

:func:`prefer_wide_vectors` asks for them through ``NUMBA_CPU_FEATURES`` (the host's own
features with LLVM's ``prefer-256-bit`` tuning off) when ``heavyhaul`` is imported:
Numba reads it when its code generator is built, at the first ``@njit`` of the
process, which is why it is done in the package's ``__init__``. It leaves
alone a ``NUMBA_CPU_FEATURES`` set by the user, a CPU without AVX-512, and
``HEAVYHAUL_VECTOR_BITS=256``, which keeps LLVM's choice. The setting is in the
environment, so child processes (Dask workers on this machine) compile the same way;
Numba keys its disk cache by the features, so the two settings do not mix.
"""

from __future__ import annotations

import os
import sys

TUNING = "-prefer-256-bit"


def prefer_wide_vectors(environ=None, features=None) -> bool:
    """Ask Numba for 512-bit vectors where the CPU has AVX-512; True if it was asked
    (here or by a parent process). ``environ`` (default ``os.environ``, which numba's
    config is then told of too) and ``features`` (default the host's, from llvmlite):
    given, for the tests, so that a fake host's features never reach the process's
    environment (a child process would inherit them and compile for a CPU it is not on)."""
    real = environ is None
    environ = os.environ if real else environ
    have = environ.get("NUMBA_CPU_FEATURES")
    if have is not None:
        return have.endswith("," + TUNING)
    if environ.get("HEAVYHAUL_VECTOR_BITS", "").strip() == "256":
        return False
    if features is None:
        from llvmlite import binding

        features = binding.get_host_cpu_features()
    if not features.get("avx512f", False):
        return False
    environ["NUMBA_CPU_FEATURES"] = features.flatten() + "," + TUNING
    config = sys.modules.get("numba.core.config")
    if real and config is not None:  # numba came first: its config read the environment
        config.CPU_FEATURES = environ["NUMBA_CPU_FEATURES"]
    return True

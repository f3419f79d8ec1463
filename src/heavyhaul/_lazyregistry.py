"""heavyhaul's kernels loaded from Numba's disk cache without building Numba's registries.

Before it loads a cached function, Numba's ``Cache.load_overload`` calls the target
context's ``refresh()``: the import of every implementation module of Numba (arrays,
``np.linalg``, random, typed containers and more: about 17 registries holding hundreds
of implementations), the scan of third-party extensions and the start of Numba's
runtime (NRT). Loading machine code needs the runtime and the symbols its code links
to, not the registries: a cached function is its object code, its environment and the
parallel backend's start (``reload_init``), and it calls no registry when it runs. Of
the modules the refresh imports, one adds symbols that compiled code links to: the
string-hash secrets of ``numba.cpython.hashing``. A kernel that hashes a string (as a
dict with string keys does) gets them all the same: its environment names
``numba.cpython.unicode``, which Numba's load imports, and that imports the hashing
module (``tests/test_lazyregistry.py`` loads such a kernel). The registries
are for compiling, and Numba's compiler builds them itself before any compile
(``CompilerBase`` refreshes both contexts), so nothing is lost by leaving them to it.
One thing differs until then: ``numba.experimental.function_type``, which types a
``cfunc`` passed as an argument, is not imported (heavyhaul passes none).

:func:`watch` (called when heavyhaul is imported) replaces ``Cache.load_overload``, once
``numba.core.caching`` is imported, by one that, for heavyhaul's own functions (module
``heavyhaul.*`` or the generated ``heavyhaul_kernels.*``) on the CPU target, starts the
NRT instead of the refresh, and is Numba's own for every other function. Where
Numba's ``load_overload`` is not the one this knows (the names its code refers to
differ), nothing is changed.

On the 2-core AVX-512 EPYC, a warm ``heavyhaul orbit-diagram --range 4:6 --n 16
--transient 2 --record 2`` reached its first step in 0.297 s at best (median 0.374 s)
with this against 0.460 s (0.556 s) with Numba's load, alternated ten times
(``python benchmarks/startup.py registry 10``; ``docs/speed.md``).
"""

from __future__ import annotations

import contextlib
import sys

from ._onimport import around

TARGET = "numba.core.caching"
#: the names Numba's own ``Cache.load_overload`` refers to (read from numba 0.68.1, the
#: version tested; another version whose load refers to other names keeps its own)
KNOWN = ("refresh", "_guard_against_spurious_io_errors", "_load_overload")
OURS = ("heavyhaul", "heavyhaul_kernels")


def ours(py_func) -> bool:
    """Whether ``py_func`` is heavyhaul's: defined in ``heavyhaul`` or in a module it
    generated (``heavyhaul_kernels``)."""
    return str(getattr(py_func, "__module__", "")).split(".")[0] in OURS


def _load_with_runtime(numba_load):
    """``Cache.load_overload``: heavyhaul's functions on the CPU target with the NRT
    started instead of the registries built; every other one by ``numba_load``."""
    from numba.core.cpu import CPUContext
    from numba.core.runtime import rtsys

    def load_overload(self, sig, target_context):
        if not (isinstance(target_context, CPUContext) and ours(self._py_func)):
            return numba_load(self, sig, target_context)
        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)
        # None where the ``with`` block swallowed an error, as in Numba's

    load_overload.numba_load = numba_load
    return load_overload


def install(caching) -> bool:
    """Replace ``caching.Cache.load_overload`` (True), where it is Numba's that this knows."""
    numba_load = caching.Cache.load_overload
    if getattr(numba_load, "numba_load", None) is not None:
        return True  # installed already
    if numba_load.__code__.co_names != KNOWN:
        return False
    caching.Cache.load_overload = _load_with_runtime(numba_load)
    return True


@contextlib.contextmanager
def _after(module):
    yield
    install(module)


def watch() -> None:
    """Load heavyhaul's cached kernels without Numba's registries, once Numba is imported."""
    if TARGET in sys.modules:
        install(sys.modules[TARGET])
    else:
        around(TARGET, _after)

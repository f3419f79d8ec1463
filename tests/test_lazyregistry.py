"""heavyhaul's cached kernels load without Numba's registries
(``heavyhaul._lazyregistry``): the same results, Numba's runtime started, the registries
built by the first compile, and every other function loaded as Numba does."""

import subprocess
import sys
import types

import heavyhaul._lazyregistry as R

# a kernel that allocates (so it needs Numba's runtime, NRT, when it runs), one that
# runs in parallel (the parallel backend started at its load) and one that hashes
# strings (it links to symbols that numba.cpython.hashing adds)
KERNEL = """
import numpy as np
from numba import njit, prange

@njit(cache=True)
def ramp(n):
    a = np.empty(n)
    for i in range(n):
        a[i] = 0.5 * i
    return a

@njit(cache=True, parallel=True)
def total(a):
    s = 0.0
    for i in prange(a.shape[0]):
        s += a[i]
    return s

@njit(cache=True)
def keyed(n):
    d = {"a": 1.0, "b": 2.0}
    return d["b"] * n + hash("a") * 0
"""
# Numba's refresh of its target context (the registries built), counted
COUNT_REFRESH = """
import numba.core.base
refreshed = []
_refresh = numba.core.base.BaseContext.refresh
def refresh(self):
    refreshed.append(self)
    return _refresh(self)
numba.core.base.BaseContext.refresh = refresh
"""
# load KERNEL's file as module NAME in a fresh process after ``import heavyhaul``
LOAD = """
import importlib.util, sys
import heavyhaul
{before}
""" + COUNT_REFRESH + """
spec = importlib.util.spec_from_file_location({name!r}, {path!r})
mod = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = mod
spec.loader.exec_module(mod)
from numba.core.runtime import rtsys
a = mod.ramp(4)
print(a.tolist(), mod.total(a), mod.keyed(3.0), bool(refreshed), rtsys._init,
      "numba.np.arraymath" in sys.modules)
"""
# take out heavyhaul's watcher: Numba's own cache load for everything
NUMBA_LOAD = """
from heavyhaul._onimport import _Watch
sys.meta_path = [f for f in sys.meta_path
                 if not (isinstance(f, _Watch) and f.name == "numba.core.caching")]
"""


def _fresh(code: str, cwd=None) -> str:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd)
    assert r.returncode == 0, f"exit {r.returncode}: {r.stderr[-2000:]}"
    return r.stdout.strip()


def _loaded_twice(tmp_path, name, before=""):
    """The second of two fresh processes that load the kernel as module ``name``: the
    first fills Numba's cache, the second loads from it."""
    path = tmp_path / "kernel.py"
    path.write_text(KERNEL)
    code = LOAD.format(before=before, name=name, path=str(path))
    _fresh(code, cwd=tmp_path)
    return _fresh(code, cwd=tmp_path)


ANSWER = "[0.0, 0.5, 1.0, 1.5] 3.0 6.0"


def test_heavyhauls_cached_kernel_runs_without_the_registries(tmp_path):
    """Cached kernels of a generated heavyhaul module load without Numba's refresh of
    its context (its implementation modules, arraymath among them, not imported), with
    the runtime started, and give their values: one that allocates (without the
    runtime it crashes), one in parallel and one that hashes strings (it links to the
    symbols numba.cpython.hashing adds, which Numba's load imports with the module its
    environment names)."""
    assert _loaded_twice(tmp_path, "heavyhaul_kernels.test_ramp") == \
        f"{ANSWER} False True False"


def test_every_other_function_loads_as_numba_does(tmp_path):
    """A function not heavyhaul's gets Numba's own load: the registries are built."""
    assert _loaded_twice(tmp_path, "somebody_elses") == f"{ANSWER} True True True"


def test_a_compile_after_the_load_builds_the_registries(tmp_path):
    """After a deferred load, compiling a new function (with array and linalg
    implementations, and one that calls the loaded kernel) works as ever: Numba's
    compiler builds the registries."""
    path = tmp_path / "kernel.py"
    path.write_text(KERNEL)
    code = LOAD.format(before="", name="heavyhaul_kernels.test_ramp2", path=str(path)) + """
import numpy as np, numba
print(numba.njit(lambda a: np.sum(a) + np.dot(a, a) + np.max(a))(a), bool(refreshed),
      numba.njit(lambda n: mod.total(mod.ramp(n)))(5))
"""
    _fresh(code, cwd=tmp_path)
    out = _fresh(code, cwd=tmp_path).splitlines()
    assert out == [f"{ANSWER} False True False", f"{3.0 + 3.5 + 1.5} True 5.0"]


def test_a_run_gives_the_same_numbers_as_with_numbas_load():
    """A warm heavyhaul run with the deferred load and with Numba's own gives the same
    time history, bit for bit; only the first leaves the registries unbuilt."""
    run = """
import sys
import heavyhaul
{before}
""" + COUNT_REFRESH + """
import numpy as np
r = heavyhaul.simulate("paper", t_end=0.5)
print(np.asarray(r["X1"]).tobytes().hex(), bool(refreshed))
"""
    _fresh(run.format(before=""))  # fill the caches
    ours = _fresh(run.format(before="")).split()
    numbas = _fresh(run.format(before=NUMBA_LOAD)).split()
    assert ours[0] == numbas[0]
    assert (ours[1], numbas[1]) == ("False", "True")


def test_installed_when_numba_was_imported_first():
    """``import numba`` before ``import heavyhaul``: the load is replaced at once."""
    out = _fresh("""
import numba, heavyhaul
from numba.core import caching
print(caching.Cache.load_overload.numba_load.__qualname__)
""")
    assert out == "Cache.load_overload"


def test_ours():
    assert R.ours(types.SimpleNamespace(__module__="heavyhaul.integrate.kernels"))
    assert R.ours(types.SimpleNamespace(__module__="heavyhaul_kernels.lanes_0123"))
    assert R.ours(types.SimpleNamespace(__module__="heavyhaul"))
    assert not R.ours(types.SimpleNamespace(__module__="heavyhaulish"))
    assert not R.ours(types.SimpleNamespace(__module__="numba.np.arraymath"))
    assert not R.ours(object())


def test_an_unknown_load_is_left_alone_and_a_known_one_replaced_once():
    """A Numba whose load refers to other names keeps it; a known one is replaced by
    one wrapper however often install runs."""

    class Unknown:
        def load_overload(self, sig, target_context):
            return self._something_else(sig, target_context)

    fake = types.SimpleNamespace(Cache=Unknown)
    assert R.install(fake) is False
    assert fake.Cache.load_overload is Unknown.__dict__["load_overload"]

    class Known:
        def load_overload(self, sig, target_context):
            target_context.refresh()
            with self._guard_against_spurious_io_errors():
                return self._load_overload(sig, target_context)

    original = Known.__dict__["load_overload"]
    fake = types.SimpleNamespace(Cache=Known)
    assert R.install(fake) and R.install(fake)
    assert Known.load_overload.numba_load is original


def test_another_target_loads_as_numba_does():
    """heavyhaul's function on a target other than the CPU (a CUDA context): Numba's load."""
    calls = []

    def numba_load(self, sig, target_context):
        calls.append(target_context)
        return "numba's"

    load = R._load_with_runtime(numba_load)
    cache = types.SimpleNamespace(_py_func=types.SimpleNamespace(__module__="heavyhaul.x"))
    other = object()
    assert load(cache, (), other) == "numba's" and calls == [other]

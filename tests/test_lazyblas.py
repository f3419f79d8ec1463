"""Numba's first call without importing scipy.linalg (``heavyhaul._lazyblas``), with the
same answer to its BLAS probe and BLAS still there for a kernel that calls it."""

import importlib.machinery
import subprocess
import sys

import pytest

pytest.importorskip("scipy")

import heavyhaul._lazyblas as L

# a fresh process's first Numba call after ``import heavyhaul``
FIRST_CALL = """
import sys
import heavyhaul
import numba
numba.njit(lambda x: x + 1.0)(1.0)
import numba.np.arraymath as am, numba.np.linalg as linalg
"""


def _fresh(code: str) -> str:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout.strip()


def test_the_first_call_does_not_import_scipy_linalg_and_numba_is_its_own_after():
    """The probe answered without scipy.linalg (BLAS there, as Numba's own probe says),
    Numba's ensure_blas and arraymath's loader their own again; then a kernel with
    np.dot agrees with numpy and scipy.linalg imports whole."""
    out = _fresh(FIRST_CALL + """
print("scipy.linalg" in sys.modules, am._HAVE_BLAS, linalg.ensure_blas.__module__,
      am.ensure_blas is linalg.ensure_blas, type(am.__loader__).__name__)
import numpy as np
a = np.arange(5.0)
print(numba.njit(lambda a: np.dot(a, a))(a) == np.dot(a, a))
import scipy.linalg
print(scipy.linalg.cython_blas.__name__)
""")
    assert out.splitlines() == ["False True numba.np.linalg True SourceFileLoader", "True",
                                "scipy.linalg.cython_blas"]


def test_without_the_extension_file_numba_probes_itself():
    """Where scipy's cython_blas file is not found (an unusual layout), Numba's own
    probe decides: it imports scipy.linalg and finds the BLAS that is there."""
    out = _fresh("""
import heavyhaul._lazyblas as L
L.cython_blas_present = lambda locations=None: False
""" + FIRST_CALL + """
print("scipy.linalg" in sys.modules, am._HAVE_BLAS, linalg.ensure_blas.__module__)
""")
    assert out == "True True numba.np.linalg"


def test_numbas_check_of_the_blas_integer_width_still_runs():
    """The probe runs Numba's check of the BLAS integer width: a mismatch (faked here)
    fails the first call as Numba's own probe would, and ensure_blas is Numba's again."""
    out = _fresh("""
import sys
import heavyhaul
import numba, numba.np.linalg as linalg
def mismatch():
    raise RuntimeError("faked width mismatch")
linalg._check_lapack_int_width = mismatch
try:
    numba.njit(lambda x: x + 1.0)(1.0)
except RuntimeError as e:
    print(e, "scipy.linalg" in sys.modules, linalg.ensure_blas.__module__)
""")
    assert out == "faked width mismatch False numba.np.linalg"


def test_a_watched_import_runs_in_its_context_even_when_it_fails(tmp_path, monkeypatch):
    """heavyhaul._onimport: the context is entered and left around the module's run,
    also when the module raises; a second, different context is refused."""
    import contextlib

    from heavyhaul._onimport import around

    (tmp_path / "hh_watched_ok.py").write_text("import sys\nINSIDE = sys._hh_inside\n")
    (tmp_path / "hh_watched_bad.py").write_text("raise ValueError('at import')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    seen = []

    @contextlib.contextmanager
    def context(module):
        sys._hh_inside = module.__name__
        seen.append("in " + module.__name__)
        try:
            yield
        finally:
            del sys._hh_inside
            seen.append("out " + module.__name__)

    @contextlib.contextmanager
    def other(module):
        yield

    try:
        assert around("hh_watched_ok", context) and around("hh_watched_bad", context)
        assert around("hh_watched_ok", context)  # the same again: nothing more
        again = contextlib.contextmanager(context.__wrapped__)  # as a reload makes it
        assert again is not context and around("hh_watched_ok", again)
        refused = r"already watched with .*<locals>\.context, not .*<locals>\.other"
        with pytest.raises(ValueError, match=refused):
            around("hh_watched_ok", other)
        import hh_watched_ok
        with pytest.raises(ValueError, match="at import"):
            import hh_watched_bad  # noqa: F401
    finally:
        sys.meta_path = [f for f in sys.meta_path if type(f).__module__ != "heavyhaul._onimport"
                         or f.name not in ("hh_watched_ok", "hh_watched_bad")]
        for name in ("hh_watched_ok", "hh_watched_bad"):
            sys.modules.pop(name, None)
    assert hh_watched_ok.INSIDE == "hh_watched_ok"
    assert type(hh_watched_ok.__loader__).__name__ == "SourceFileLoader"
    assert seen == ["in hh_watched_ok", "out hh_watched_ok", "in hh_watched_bad",
                    "out hh_watched_bad"]


def test_the_blas_extension_is_found_by_its_file(tmp_path):
    """The probe reads scipy's folder: no ``linalg/cython_blas`` extension file, no BLAS
    (its Cython declarations alone are not one); the installed scipy has it."""
    linalg = tmp_path / "linalg"
    linalg.mkdir()
    (linalg / "cython_blas.pxd").write_text("")
    assert not L.cython_blas_present([str(tmp_path)])
    (linalg / f"cython_blas{importlib.machinery.EXTENSION_SUFFIXES[0]}").write_bytes(b"")
    assert L.cython_blas_present([str(tmp_path)])
    assert L.cython_blas_present()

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


def test_without_the_blas_extension_the_probe_says_no_blas():
    """Where scipy's cython_blas is not there, Numba is told what its own probe would
    find: no BLAS (``_HAVE_BLAS`` False), and still no scipy.linalg imported."""
    out = _fresh("""
import heavyhaul._lazyblas as L
L.cython_blas_present = lambda locations=None: False
""" + FIRST_CALL + """
print("scipy.linalg" in sys.modules, am._HAVE_BLAS)
""")
    assert out == "False False"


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

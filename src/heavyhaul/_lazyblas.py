"""Numba's first call without the import of ``scipy.linalg`` that its BLAS probe costs.

The first compile or cache load of a process builds Numba's registries, and with them
imports ``numba.np.arraymath``, which asks once whether a BLAS is there
(``_HAVE_BLAS``) by importing ``scipy.linalg.cython_blas``, that is all of
``scipy.linalg`` and scipy's array-API layer. With scipy installed (heavyhaul needs it
for the DOP853 reference and the gear fit) that import was 0.16 s of every command's
0.7 s before the first step, for a module no kernel of heavyhaul calls. Measured with
``python -X importtime`` around a warm ``heavyhaul orbit-diagram`` on the 2-core
AVX-512 EPYC: ``scipy.linalg`` 156 ms of ``numba.np.arraymath``'s 169 ms.

:func:`watch` (called when heavyhaul is imported) waits for the import of
``numba.np.arraymath`` and, while that module runs, answers the probe from the file
system: a BLAS is there when scipy's ``linalg/cython_blas`` extension file is, and then
Numba's own check of the BLAS integer width runs as it would. ``numba.np.linalg``'s
``ensure_blas`` is Numba's own again afterwards, so a kernel that does call BLAS
imports ``scipy.linalg`` when it is compiled, as before. Where Numba's layout is not
the one this knows (no ``ensure_blas``, or arraymath already imported), nothing is
changed.
"""

from __future__ import annotations

import contextlib
import importlib.machinery
import importlib.util
import sys
from pathlib import Path

from ._onimport import around

TARGET = "numba.np.arraymath"


def cython_blas_present(locations=None) -> bool:
    """Whether scipy's ``linalg/cython_blas`` extension is installed, without importing
    scipy. ``locations``: scipy's package folders (default: found by the import system)."""
    if locations is None:
        spec = importlib.util.find_spec("scipy")
        if spec is None or spec.submodule_search_locations is None:
            return False
        locations = spec.submodule_search_locations
    for folder in locations:
        linalg = Path(folder, "linalg")
        if any((linalg / f"cython_blas{suffix}").is_file()
               for suffix in importlib.machinery.EXTENSION_SUFFIXES):
            return True
    return False


def _probe():
    """``ensure_blas`` as arraymath's probe calls it: ImportError where there is no BLAS."""
    if not cython_blas_present():
        raise ImportError("scipy 0.16+ is required for linear algebra")
    check = getattr(sys.modules["numba.np.linalg"], "_check_lapack_int_width", None)
    if check is not None:
        check()


@contextlib.contextmanager
def _probe_from_files(module):
    """arraymath's import with :func:`_probe` as Numba's ``ensure_blas``, Numba's own
    again afterwards."""
    import numba.np.linalg as linalg

    real = getattr(linalg, "ensure_blas", None)
    if real is None:
        yield
        return
    linalg.ensure_blas = _probe
    try:
        yield
    finally:
        linalg.ensure_blas = real
        if getattr(module, "ensure_blas", None) is _probe:
            module.ensure_blas = real


def watch() -> None:
    """Answer arraymath's BLAS probe without scipy.linalg, once it is imported."""
    around(TARGET, _probe_from_files)

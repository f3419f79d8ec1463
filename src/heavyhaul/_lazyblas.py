"""Numba's first call without the import of ``scipy.linalg`` that its BLAS probe costs.

The first compile of a process builds Numba's registries (so does a cache load, except
of heavyhaul's own kernels: :mod:`heavyhaul._lazyregistry`), and with them imports
``numba.np.arraymath``, which asks once whether a BLAS is there
(``_HAVE_BLAS``) by importing ``scipy.linalg.cython_blas``, that is all of
``scipy.linalg`` and scipy's array-API layer. With scipy installed (heavyhaul needs it
for the DOP853 reference and the gear fit) that import is most of arraymath's: on the
2-core AVX-512 EPYC, a warm ``heavyhaul orbit-diagram --range 4:6 --n 16 --transient 2
--record 2`` under ``python -X importtime`` with Numba's own probe (the command is in
``docs/speed.md``) gave ``scipy.linalg`` 140 ms of ``numba.np.arraymath``'s 156 ms, for
a module no kernel of heavyhaul calls; with this probe arraymath took 10-11 ms.

:func:`watch` (called when heavyhaul is imported) waits for the import of
``numba.np.arraymath`` and, while that module runs, answers the probe from the file
system: where scipy's ``linalg/cython_blas`` extension file is there, a BLAS is, and
Numba's own check of the BLAS integer width runs as it would; where the file is not
found (an unusual layout), Numba's own probe runs and decides. The one answer that can
differ from Numba's: an extension file that is there but does not import (a broken
scipy) counts as a BLAS. ``numba.np.linalg``'s ``ensure_blas`` is Numba's own again
afterwards: a kernel that calls BLAS imports ``scipy.linalg`` when it is compiled, and
one loaded from Numba's cache at its first BLAS call (before, at the first call of any
kernel). Where Numba's layout is not the one this knows (no ``ensure_blas``, or
arraymath already imported), nothing is changed.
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


def _probe_with(real):
    """``ensure_blas`` as arraymath's probe calls it: where scipy's extension file is
    there, Numba's check of the BLAS integer width (which raises on a mismatch); where
    it is not found, Numba's own ``real`` probe, which imports and decides."""

    def probe():
        if not cython_blas_present():
            return real()
        check = getattr(sys.modules["numba.np.linalg"], "_check_lapack_int_width", None)
        if check is not None:
            check()

    return probe


@contextlib.contextmanager
def _probe_from_files(module):
    """arraymath's import with the file-system probe as Numba's ``ensure_blas``,
    Numba's own again afterwards."""
    import numba.np.linalg as linalg

    real = getattr(linalg, "ensure_blas", None)
    if real is None:
        yield
        return
    probe = linalg.ensure_blas = _probe_with(real)
    try:
        yield
    finally:
        linalg.ensure_blas = real
        if getattr(module, "ensure_blas", None) is probe:
            module.ensure_blas = real


def watch() -> None:
    """Answer arraymath's BLAS probe without scipy.linalg, once it is imported."""
    around(TARGET, _probe_from_files)

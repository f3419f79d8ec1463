"""xarray without the imports of ``dask.array`` and ``distributed`` that every first
Dataset and the first NetCDF file of a process cost.

With dask installed (the ``dask`` extra, which ``make setup`` installs for
``--dask``), xarray imports ``dask.array`` the first time it makes a Variable: it
asks whether the data is a dask array (``array_type("dask")`` in
``as_compatible_data``), and its record of the module imports it to learn the type.
That import took 0.5 s of every command (1.1-1.7 s on a busy machine) although no
dask array exists until something imports ``dask.array``: heavyhaul's results are
numpy arrays, and its Dask sweeps hand numpy arrays back.

:func:`install` gives xarray a record of dask that answers that question without the
import: no type while ``dask.array`` is not imported, its ``Array`` once it is (by a
user, by xarray's chunk manager, by anything). Whatever else xarray asks of the record
(its module, version, availability) it reads from xarray's own record, built then,
which imports dask as before. The record lives in a private table of xarray
(``xarray.namedarray.pycompat._cached_duck_array_modules``); where that table or its
class is not there, or dask is already recorded, nothing is changed. :func:`watch`
(called when heavyhaul is imported) installs it as soon as xarray is imported, by
whatever imports it.

Writing a NetCDF file, xarray asks which dask scheduler is active
(``xarray.backends.locks.get_dask_scheduler``, for its file lock and whether to close
the file after each write), and to answer it
imports ``dask.distributed`` to compare the scheduler with a ``Client``, and dask's own
``get_scheduler`` imports ``distributed`` to look for a default client: 0.17-0.18 s of
the first NetCDF file of every process (``python -c "import time, xarray, dask; t =
time.perf_counter(); import distributed; print(time.perf_counter() - t)"``, three runs,
on the 2-core AVX-512 EPYC). No client can exist while ``distributed`` is not imported.
:func:`install_scheduler` gives xarray's writers a ``get_dask_scheduler`` that, asked
without arguments while ``distributed`` is not imported and dask's configuration names
no scheduler, answers as xarray does when no client is found (``"threaded"``; ``None``
without dask), and otherwise asks xarray's own.
"""

from __future__ import annotations

import contextlib
import sys

from ._onimport import around


def install() -> bool:
    """Put the lazy record in place if xarray has none for dask yet; True if it did."""
    if "xarray" not in sys.modules:
        return False
    try:
        from xarray.namedarray import pycompat
    except ImportError:
        return False
    table = getattr(pycompat, "_cached_duck_array_modules", None)
    base = getattr(pycompat, "DuckArrayModule", None)
    if not isinstance(table, dict) or base is None or "dask" in table:
        return False

    class LazyDask(base):
        """xarray's record of dask, the type read from ``sys.modules`` when asked."""

        def __init__(self):  # noqa: D107 (no import here: that is the point)
            self._full = None

        @property
        def type(self):
            m = sys.modules.get("dask.array")
            return (m.Array,) if m is not None and hasattr(m, "Array") else ()

        @type.setter
        def type(self, value):  # the base class's __init__ would set it; never called
            pass

        def __getattr__(self, name):  # module, version, available: xarray's own record
            if name.startswith("__") or name == "_full":
                raise AttributeError(name)
            if self._full is None:
                self._full = base("dask")
            return getattr(self._full, name)

    table["dask"] = LazyDask()
    return True


def _scheduler_without_distributed(xarrays):
    """xarray's ``get_dask_scheduler``, answered without importing ``distributed``
    where no client can exist; ``xarrays`` (xarray's own) answers the rest."""

    def get_dask_scheduler(get=None, collection=None):
        if get is None and collection is None and "distributed" not in sys.modules:
            try:
                import dask
            except ImportError:
                return None
            if dask.config.get("scheduler", None) is None and dask.config.get("get", None) is None:
                return "threaded"  # xarray's answer when dask finds no client
        return xarrays(get, collection)

    get_dask_scheduler.xarrays = xarrays
    return get_dask_scheduler


def install_scheduler() -> bool:
    """Put :func:`_scheduler_without_distributed` in xarray's lock and writer modules, where
    both have xarray's own ``get_dask_scheduler``; True if it did."""
    if "xarray" not in sys.modules:
        return False
    try:
        from xarray.backends import locks, writers
    except ImportError:
        return False
    xarrays = getattr(locks, "get_dask_scheduler", None)
    if xarrays is None or hasattr(xarrays, "xarrays") or \
            getattr(writers, "get_dask_scheduler", None) is not xarrays:
        return False
    locks.get_dask_scheduler = writers.get_dask_scheduler = \
        _scheduler_without_distributed(xarrays)
    return True


@contextlib.contextmanager
def _installed_after(module):
    """xarray's import, then :func:`install` and :func:`install_scheduler` (once the
    module has run without error)."""
    yield
    install()
    install_scheduler()


def watch() -> None:
    """:func:`install` and :func:`install_scheduler` now if xarray is imported, else once
    it is."""
    if not around("xarray", _installed_after):
        install()
        install_scheduler()

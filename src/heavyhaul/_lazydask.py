"""xarray without the import of ``dask.array`` that every first Dataset costs.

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


@contextlib.contextmanager
def _installed_after(module):
    """xarray's import, then :func:`install` (once the module has run without error)."""
    yield
    install()


def watch() -> None:
    """:func:`install` now if xarray is imported, else once it is."""
    if not around("xarray", _installed_after):
        install()

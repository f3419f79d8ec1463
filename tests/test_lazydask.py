"""xarray's first Dataset without importing dask.array (``heavyhaul._lazydask``), and
dask arrays still known to xarray once something imports it."""

import subprocess
import sys

import pytest

pytest.importorskip("dask")


def _fresh(code: str) -> str:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout.strip()


def test_a_result_is_made_and_written_without_importing_dask_array(tmp_path):
    """A sweep's result built and saved in a fresh process: dask.array never imported,
    xarray's loader its own again."""
    out = _fresh(f"""
import sys
import heavyhaul as hh
import xarray as xr
ds = xr.Dataset({{"a": ("x", [1.0, 2.0])}}, coords={{"x": [0.0, 1.0]}})
hh.save(ds, {str(tmp_path / "a.nc")!r})
back = hh.load({str(tmp_path / "a.nc")!r})
print("dask.array" in sys.modules, type(xr.__loader__).__name__, float(back["a"].sum()))
""")
    assert out == "False SourceFileLoader 3.0"


def test_xarray_knows_dask_arrays_once_dask_array_is_imported():
    """After ``import dask.array`` xarray's record gives its Array type, version and
    module, whichever came first, heavyhaul or xarray."""
    for first in ("import heavyhaul, xarray", "import xarray, heavyhaul"):
        out = _fresh(f"""
{first}
import xarray as xr
from xarray.namedarray import pycompat
assert pycompat.array_type("dask") == ()
import dask, dask.array as da
assert pycompat.array_type("dask") == (da.Array,)
assert str(pycompat.mod_version("dask")) == dask.__version__
a = xr.DataArray(da.ones(4, chunks=2))
print(type(pycompat._cached_duck_array_modules["dask"]).__name__, a.chunks,
      float(a.sum().compute()))
""")
        assert out == "LazyDask ((2, 2),) 4.0", first


def test_a_dask_record_already_there_is_left_alone():
    """Where xarray recorded dask before heavyhaul was imported, install changes nothing."""
    out = _fresh("""
from xarray.namedarray import pycompat
pycompat.array_type("dask")
import heavyhaul._lazydask as L
print(L.install(), type(pycompat._cached_duck_array_modules["dask"]).__name__)
""")
    assert out == "False DuckArrayModule"

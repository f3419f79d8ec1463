"""xarray's first Dataset without importing dask.array and its NetCDF files without
importing distributed (``heavyhaul._lazydask``); dask arrays still known to xarray once
something imports dask.array, and a distributed client or a configured scheduler still
seen."""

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


def test_a_netcdf_file_is_written_without_importing_distributed(tmp_path):
    """Saving a result in a fresh process leaves distributed unimported (xarray asks for
    the dask scheduler, for its file lock), and the answer is xarray's own; whichever
    of heavyhaul and xarray came first."""
    for first in ("import heavyhaul, xarray", "import xarray, heavyhaul"):
        out = _fresh(f"""
import sys
{first}
import heavyhaul as hh
import xarray as xr
from xarray.backends import locks, writers
ds = xr.Dataset({{"a": ("x", [1.0, 2.0])}})
hh.save(ds, {str(tmp_path / "a.nc")!r})
print("distributed" in sys.modules, locks.get_dask_scheduler(),
      writers.get_dask_scheduler is locks.get_dask_scheduler)
print(locks.get_dask_scheduler.xarrays(), "distributed" in sys.modules,
      float(hh.load({str(tmp_path / "a.nc")!r})["a"].sum()))
""")
        assert out.splitlines() == ["False threaded True", "threaded True 3.0"], first


def test_an_active_client_and_a_configured_scheduler_are_seen():
    """A distributed Client (the default one and one made current, which name themselves
    in dask's configuration, and a worker's, which does not), or a scheduler named in
    dask's configuration (as a scheduler, or as the old ``get``, which dask refuses):
    xarray's own answer, as without heavyhaul."""
    pytest.importorskip("distributed")
    out = _fresh("""
import heavyhaul, xarray, dask
from xarray.backends import locks
import sys
with dask.config.set(get=dask.get):  # first: xarray's own answer imports distributed
    try:
        locks.get_dask_scheduler()
    except ValueError:
        print("refused", "distributed" in sys.modules)
with dask.config.set(scheduler="processes"):
    print(locks.get_dask_scheduler())
from distributed import Client
kw = dict(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None)
with Client(**kw):
    print(locks.get_dask_scheduler())
def in_a_task(_):
    import dask
    from xarray.backends import locks
    return dask.config.get("scheduler", None), locks.get_dask_scheduler()
with Client(set_as_default=False, **kw) as c:
    print(dask.config.get("scheduler", None), locks.get_dask_scheduler())
    with c.as_current():
        print(locks.get_dask_scheduler())
    print(*c.submit(in_a_task, 1).result())
print(locks.get_dask_scheduler())
""")
    assert out.splitlines()[-7:] == ["refused False", "multiprocessing", "distributed",
                                     "None threaded", "distributed", "None distributed",
                                     "threaded"]


def test_without_dask_the_scheduler_is_none_and_install_runs_once():
    """dask not importable: no scheduler, as xarray says; a second install changes nothing."""
    out = _fresh("""
import sys
import heavyhaul, xarray
import heavyhaul._lazydask as L
from xarray.backends import locks
sys.modules["dask"] = None
print(locks.get_dask_scheduler(), locks.get_dask_scheduler.xarrays(), L.install_scheduler(),
      hasattr(locks.get_dask_scheduler.xarrays, "xarrays"))
""")
    assert out == "None None False False"

"""Sweeps: where and how the points of an orbit diagram run.

* :mod:`.local`: the default, embedded and without a server: the points of a
  fixed-seed sweep in batches on Numba threads; a continued sweep
  (``seed="continue"``) point after point, each from the last one's final state;
* :mod:`.dask`: the points as tasks on a ``distributed`` cluster (``--dask``);
* :mod:`.resume`: a partial result of the same sweep, its finished points kept;
* :mod:`.grid`: two parameters, one orbit diagram per value of the second.

A checkpoint (the partial result) is handed back after every batch or task, and
an interrupted sweep returns what it has, so a killed run loses nothing already
computed.
"""

from .dask import dask_client as dask_client
from .grid import orbit_stack as orbit_stack
from .local import run_points as run_points, sweep_batch as sweep_batch

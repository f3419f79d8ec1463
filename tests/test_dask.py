"""Sweeps on a Dask cluster give what the local run gives."""

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.analysis.orbit import orbit_diagram

distributed = pytest.importorskip("distributed")


def test_sweep_on_a_dask_cluster_equals_the_local_run(quiet):
    P = hh.preset("paper")
    kw = dict(transient=3, record=4)
    values = np.linspace(4.0, 6.0, 5)
    local = orbit_diagram(P, "omega", values, **kw)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        seen = []
        remote = orbit_diagram(P, "omega", values, client=client, progress=lambda d, n: seen.append(d),
                               checkpoint=lambda ds: seen.append(-1), **kw)
    for k in ("strobe", "lyapunov", "impact_t", "kernel_result"):
        np.testing.assert_array_equal(remote[k].values, local[k].values)
    assert list(remote["label"].values) == list(local["label"].values)
    assert remote.attrs["complete"] == 1 and max(seen) == len(values) and -1 in seen

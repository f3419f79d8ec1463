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


def test_basins_on_a_dask_cluster_equal_the_local_run(quiet):
    """A start per point travels to the workers: the basins equal the local run's,
    with the grid's rows in groups (checkpointed after each)."""
    from heavyhaul.analysis.basins import basins

    M = hh.Model.build({"m": 1.0}, [
        ("k", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
        ("f", "harmonic", None, "m", dict(Ft=0.2, omega=1.2, phi=1.5707963267948966))],
        x0=[1.0, 0.0])
    kw = dict(x_range=(-2.0, 2.0), y_range=(-2.0, 2.0), n=(3, 5), transient=40, record=16,
              steps_per_period=100, u_bound=10.0)
    local = basins(M, "q_0", "qdot_0", **kw)
    saved = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = basins(M, "q_0", "qdot_0", client=client,
                        checkpoint=lambda d: saved.append(int(d["row_done"].sum())), **kw)
    for k in ("attractor", "strobe", "lyapunov", "attractor_fraction"):
        np.testing.assert_array_equal(remote[k].values, local[k].values)
    assert len(set(local["attractor"].values.ravel())) == 2  # both wells are in the grid
    # 2 workers x 4 tasks over rows of 3: groups of 3 rows, so two checkpoints
    assert saved == [3, 5]


def test_a_regime_map_survives_a_worker_killed_mid_map(quiet):
    """A worker process killed while the map runs: Dask reruns its tasks on the other
    worker, and the map equals the local run."""
    import os
    import signal

    from heavyhaul.analysis.regime import regime_map

    M = hh.Model.build({"m": 1.0}, [
        ("k", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
        ("f", "harmonic", None, "m", dict(Ft=0.2, omega=1.2, phi=1.5707963267948966))],
        x0=[1.0, 0.0])
    kw = dict(transient=200, record=16, steps_per_period=1500, u_bound=10.0, peak_periods=0)
    xs, ys = np.linspace(1.0, 1.4, 8), [0.2, 0.3]
    local = regime_map(M, "f.omega", xs, "f.Ft", ys, **kw)
    killed = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        pids = client.run(os.getpid)

        def kill_one(done, total):
            if not killed:
                addr, pid = sorted(pids.items())[0]
                os.kill(pid, signal.SIGKILL)
                killed.append(addr)

        remote = regime_map(M, "f.omega", xs, "f.Ft", ys, client=client, progress=kill_one,
                            **kw)
    assert killed
    for k in ("label", "lyapunov", "strobe"):
        np.testing.assert_array_equal(remote[k].values, local[k].values)
    assert remote.attrs["complete"] == 1


def test_a_sweep_survives_its_only_worker_killed(quiet):
    """The one worker killed after the first task: the nanny starts another, which
    reruns the rest from the tasks alone (nothing of the sweep was kept only on the
    dead worker), and the sweep equals the local run."""
    import os
    import signal

    M = hh.Model.build({"m": 1.0}, [
        ("k", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
        ("f", "harmonic", None, "m", dict(Ft=0.2, omega=1.2, phi=1.5707963267948966))],
        x0=[1.0, 0.0])
    kw = dict(transient=20, record=8, steps_per_period=200, u_bound=10.0)
    values = np.linspace(1.0, 1.4, 8)
    local = orbit_diagram(M, "f.omega", values, **kw)
    killed = []
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        (pid,) = client.run(os.getpid).values()

        def kill_it(done, total):
            if not killed:
                os.kill(pid, signal.SIGKILL)
                killed.append(done)

        remote = orbit_diagram(M, "f.omega", values, client=client, progress=kill_it, **kw)
        assert client.run(os.getpid).popitem()[1] != pid  # a new worker ran the rest
    assert killed == [2]  # 4 tasks of 2 points; killed after the first
    for k in ("strobe", "lyapunov", "label"):
        np.testing.assert_array_equal(remote[k].values, local[k].values)
    assert remote.attrs["complete"] == 1

"""Regime maps: every cell is its row's orbit diagram at that point, resumable, with the
peak force of the trajectory's next periods."""

import math

import numpy as np
import pytest

import heavyhaul as hh
from conftest import drop_last_row
from heavyhaul.analysis.regime import regime_map
from heavyhaul.errors import ParameterError


def duffing():
    return hh.Model.build({"m": 1.0}, [
        ("k", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
        ("f", "harmonic", None, "m", dict(Ft=0.2, omega=1.2, phi=math.pi / 2))],
        x0=[1.0, 0.0])


XS = np.array([1.0, 1.2, 1.4])
YS = np.array([0.2, 0.3, 0.5])  # the Duffing chain: 1P, 2P-4P and chaos along Ft
KW = dict(transient=80, record=32, steps_per_period=200, u_bound=10.0)


@pytest.fixture(scope="module")
def dmap():
    return regime_map(duffing(), "f.omega", XS, "f.Ft", YS, **KW)


def test_every_cell_is_the_orbit_diagram_of_its_row(dmap):
    assert dmap.sizes["x"] == 3 and dmap.sizes["y"] == 3 and dmap.attrs["complete"] == 1
    for j, ft in enumerate(YS):
        od = hh.orbit_diagram(duffing().at("f.Ft", ft), "f.omega", XS, **KW)
        assert list(dmap["label"].values[j]) == list(od["label"].values)
        np.testing.assert_array_equal(dmap["lyapunov"].values[j], od["lyapunov"].values)
        np.testing.assert_array_equal(dmap["strobe"].values[j], od["strobe"].values)
    assert len(set(dmap["label"].values.ravel())) >= 2  # the map is not one colour


def test_peak_force_is_that_of_the_trajectory_going_on(dmap):
    """The second run goes on from the end state: its peak |F| equals that of one long
    run from x0 over the same periods."""
    j, i = 0, 1
    M = duffing().at("f.Ft", YS[j]).at("f.omega", XS[i])
    T = 2 * math.pi / XS[i]
    n0 = KW["transient"] + KW["record"]
    run = hh.simulate(M, t_end=(n0 + 2) * T, dt=T / 200, t_save_from=n0 * T, save_every=1,
                      u_bound=10.0)
    assert dmap["peak_force"].values[j, i] == pytest.approx(float(np.abs(run["F_k"]).max()),
                                                           rel=1e-9)
    assert np.isfinite(dmap["view_state"].values[j, i]).all()


def test_an_interrupted_map_resumes_to_the_same_result(dmap):
    saved = []

    def stop_after_one_row(ds):
        saved.append(ds)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        regime_map(duffing(), "f.omega", XS, "f.Ft", YS, checkpoint=stop_after_one_row, **KW)
    partial = saved[-1]
    assert list(partial["row_done"].values) == [True, False, False]
    assert partial.attrs["complete"] == 0
    assert set(partial["label"].values[1:].ravel()) == {"not computed"}
    rows_run = []
    full = regime_map(duffing(), "f.omega", XS, "f.Ft", YS, resume=partial,
                      checkpoint=lambda d: rows_run.append(int(d["row_done"].sum())), **KW)
    assert rows_run == [2, 3]  # the finished row is not rerun
    for k in ("label", "lyapunov", "strobe", "peak_force"):
        np.testing.assert_array_equal(full[k].values, dmap[k].values)
    with pytest.raises(ParameterError, match="record"):
        regime_map(duffing(), "f.omega", XS, "f.Ft", YS, resume=partial,
                   **{**KW, "record": 16})


def test_regime_map_refuses_an_order_dependent_seed_and_a_repeated_axis():
    with pytest.raises(ParameterError, match="seed"):
        regime_map(duffing(), "f.omega", XS, "f.Ft", YS, seed="continue", **KW)
    with pytest.raises(ParameterError, match="must differ"):
        regime_map(duffing(), "f.omega", XS, "f.omega", YS, **KW)


def test_regime_map_cli_writes_draws_resumes_and_runs_on_dask(tmp_path):
    """The command writes the map and its four figures, resumes a partial file with the
    same command, and gives the same map on local Dask worker processes."""
    import subprocess
    import sys

    args = [sys.executable, "-m", "heavyhaul", "regime-map", "--set", "branch_switch=smooth",
            "--set", "v_eps=0.05", "--x", "omega=4:6:2", "--y", "Ft=4e5:5e5:2",
            "--transient", "6", "--record", "4", "--plot"]
    r = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    ds = hh.load(tmp_path / "regime.nc")
    assert ds.sizes["x"] == 2 and ds.sizes["y"] == 2 and ds.attrs["complete"] == 1
    assert "2 x 2 points over omega x Ft" in r.stdout and "labels:" in r.stdout
    for f in ("label", "lyapunov", "impacts_per_period", "peak_force"):
        assert (tmp_path / f"regime_{f}.png").stat().st_size > 10_000
    assert np.isfinite(ds["peak_force"].values).all() and (ds["peak_force"].values > 0).all()
    drop_last_row(ds, tmp_path / "regime.nc")
    r2 = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True)
    assert r2.returncode == 0 and "resuming" in r2.stderr and "1 of 2 rows done" in r2.stderr
    np.testing.assert_array_equal(hh.load(tmp_path / "regime.nc")["lyapunov"].values,
                                  ds["lyapunov"].values)
    pytest.importorskip("distributed")
    r3 = subprocess.run(args + ["--dask", "local", "--out", "dask.nc"], cwd=tmp_path,
                        capture_output=True, text=True)
    assert r3.returncode == 0, r3.stderr
    dk = hh.load(tmp_path / "dask.nc")
    for k in ("strobe", "lyapunov", "peak_force"):
        np.testing.assert_array_equal(dk[k].values, ds[k].values)
    bad = subprocess.run(args[:4] + ["--x", "omega=4:6", "--y", "Ft=4e5:5e5:2"],
                         cwd=tmp_path, capture_output=True, text=True)
    assert bad.returncode == 2 and "--x must be NAME=A:B:N" in bad.stderr


def test_ctrl_c_inside_a_row_ends_the_map_before_that_row():
    calls = []

    def stop_in_the_second_row(done, total):
        calls.append(done)
        if done > len(XS):  # a point of the second row
            raise KeyboardInterrupt

    m = regime_map(duffing(), "f.omega", XS, "f.Ft", YS, progress=stop_in_the_second_row,
                   **{**KW, "steps_per_period": 50})
    assert m.attrs["complete"] == 0 and list(m["row_done"].values) == [True, False, False]
    assert set(m["label"].values[1].ravel()) == {"not computed"}

"""Every preset passes one conformance test; the CLI round trip."""

import subprocess
import sys

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.results import load, save
from heavyhaul.simulation import VARIABLES, params_of


@pytest.mark.parametrize("name", list(hh.PRESETS))
@pytest.mark.parametrize("integrator", ["rk4", "rk4_event"])
def test_preset_conformance(name, integrator, tmp_path):
    ds = hh.simulate(name, t_end=0.5, integrator=integrator)
    n = len(hh.PRESETS[name].x0) // 2
    assert ds["q"].shape == (ds.sizes["t"], n) and ds.sizes["t"] > 100
    for k, (long_name, unit) in VARIABLES.items():
        assert ds[k].dims == ("t",) and ds[k].attrs["units"] == unit
        assert np.isfinite(ds[k].values).all()
    assert ds["t"].attrs["units"] == "s"
    assert ds.attrs["status"] == "ok" and ds.attrs["heavyhaul_version"]
    np.testing.assert_allclose(ds["Y"], ds["X1"] - ds["X2"] if name == "paper" else
                               ds["q"][:, 1] - ds["q"][:, 2])
    assert params_of(ds) == hh.Params(name)
    # NetCDF keeps everything, CSV the time history
    back = load(save(ds, tmp_path / "r.nc"))
    np.testing.assert_array_equal(back["X1"].values, ds["X1"].values)
    assert params_of(back) == hh.Params(name)
    save(ds, tmp_path / "r.csv")
    lines = (tmp_path / "r.csv").read_text().splitlines()
    body = [ln for ln in lines if not ln.startswith("#")]
    assert body[0].startswith("t [s],X1 [m]")
    table = np.loadtxt(body[1:], delimiter=",")
    np.testing.assert_allclose(table[:, 1], ds["X1"].values, rtol=1e-9)


def test_twocar_heavy_bodies_follow_the_coupler_model():
    # With rigidly held, very heavy bodies the couplers see only their gears and contact.
    ds = hh.simulate(hh.preset("twocar", Mv=1e12, K_train=1e16, Ft=0.0), t_end=0.3)
    pa = hh.simulate(hh.preset("paper", Ft=0.0), t_end=0.3)
    np.testing.assert_allclose(ds["X1"].values, pa["X1"].values, atol=1e-6)
    np.testing.assert_allclose(ds["Y"].values, pa["Y"].values, atol=1e-6)


def _accel(P, y):
    from heavyhaul.integrate import kernels as K
    from heavyhaul.models.chain import build_chain
    pk = build_chain(P).pack()
    y = np.asarray(y, float)
    ch, s = pk.kernel(), pk.state0()
    return K.rhs_frozen(0.0, y, s, ch, K.modes_of(y, s, ch))[len(y) // 2:]


@pytest.mark.parametrize("name,drive,pushed", [
    ("paper", "right", [1]), ("paper", "both", [0, 1]),   # F_p on the couplers
    ("twocar", "right", [3]), ("twocar", "both", [0, 3]),  # F_p on the car bodies
])
def test_excitation_acts_where_the_spec_says(name, drive, pushed):
    # phi = pi/2: F_p(0) = Ft; the difference to Ft = 0 is Ft/m on the driven masses only
    P = hh.preset(name, drive=drive, phi=np.pi / 2, Ft=4e5)
    y = np.array(P.preset.x0) * 0.01
    diff = _accel(P, y) - _accel(P.replace(Ft=0.0), y)
    masses = np.array([P["M_L"], P["M_R"]] if name == "paper" else
                      [P["Mv"], P["M_L"], P["M_R"], P["Mv"]])
    expected = np.zeros(len(masses))
    expected[pushed] = 4e5 / masses[pushed]
    np.testing.assert_allclose(diff, expected, rtol=1e-12, atol=1e-9)


def test_cli_simulate_params_plot(tmp_path):
    hh_cmd = [sys.executable, "-m", "heavyhaul"]
    r = subprocess.run(hh_cmd + ["simulate", "--t-end", "1", "--set", "omega=5.2",
                                 "--set", "Ft=4e5", "--out", "run.nc"],
                       cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(hh_cmd + ["plot", "run.nc"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "run_time.png").stat().st_size > 10000
    assert (tmp_path / "run_phase.png").stat().st_size > 10000
    r = subprocess.run(hh_cmd + ["params", "--preset", "twocar"], capture_output=True, text=True)
    assert r.returncode == 0 and "K_train" in r.stdout and "paper Table 1" in r.stdout

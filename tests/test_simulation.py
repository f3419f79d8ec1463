"""simulate (heavyhaul.simulation): every preset's outputs and files, faults, chunks, the
reached stroke."""

import warnings

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.results import load, save
from heavyhaul.simulation import VARIABLES, params_of


def test_divergence_is_reported_not_written(quiet):
    P = hh.preset("paper", Ft=5e9)
    with pytest.raises(hh.DivergenceError, match=r"diverged at t = .* s"):
        hh.simulate(P, t_end=2.0, dt=2e-5)
    ds = hh.simulate(P, t_end=2.0, dt=2e-5, throw=False)
    assert ds.attrs["status"] == "diverged"
    assert ds.sizes["t"] >= 1 and np.isfinite(ds["q"].values).all()


def test_run_checks_the_reached_stroke_against_the_step(monkeypatch):
    # drive = both pushes the gears to 0.22 m, deeper than the stroke the default step
    # assumes (docs/phenomena.md): at that step the run says so, with the time; by default
    # the step is refined instead; the default drive stays within RK4's stability.
    # The checks are simulate's, whatever runs the steps: here the core, since the
    # plain-RK4 accelerator of this chain (tests/test_codegen.py, slow) costs a minute of
    # compiling on 2 cores
    import heavyhaul.simulation as S
    monkeypatch.setattr(S.codegen, "usable", lambda pk, method: False)
    P = hh.preset("paper", drive="both", omega=5.9)
    dt = hh.simulate(P, t_end=0.01, integrator="rk4").attrs["dt_default"]
    with pytest.warns(hh.CoarseStepWarning, match=r"reaches a stroke of 0\.2\d* m at t = ") as rec:
        ds = hh.simulate(P, t_end=4.0, dt=dt, integrator="rk4")
    assert ds.attrs["step_stiffness"] > 2.78 and "h*lambda" in ds.attrs["notes"]
    msg = str(next(w.message for w in rec if "reaches a stroke" in str(w.message)))
    t = float(msg.split(" at t = ")[1].split(" s")[0])
    stroke = np.maximum(abs(ds["X1"]), abs(ds["X2"]))
    assert t == pytest.approx(float(ds.t[int(np.argmax(stroke.values))]), abs=1e-5)
    assert f"stroke of {float(stroke.max()):.3g} m" in msg
    # docs/phenomena.md: "0.219 m at t = 3.27 s, with h*lambda = 4.76"
    assert (f"{float(stroke.max()):.3g}", f"{t:.3g}", f"{ds.attrs['step_stiffness']:.2f}") == (
        "0.219", "3.27", "4.76")
    with warnings.catch_warnings():
        warnings.simplefilter("error", hh.CoarseStepWarning)
        refined = hh.simulate(P, t_end=4.0, integrator="rk4")
        ok = hh.simulate("paper", t_end=4.0, integrator="rk4")
    assert refined.attrs["dt"] < dt and refined.attrs["step_stiffness"] <= 2.78
    assert f"{ok.attrs['step_stiffness']:.2f}" == "2.51"  # "the default preset gives 2.51"
    assert ok.attrs["dt"] == ok.attrs["dt_default"]


def test_chunked_run_equals_single_call(monkeypatch):
    import heavyhaul.simulation as S
    a = hh.simulate("paper", t_end=0.4, dt=2e-5, save_every=7)
    monkeypatch.setattr(S, "CHUNK_STEPS", 500)
    b = hh.simulate("paper", t_end=0.4, dt=2e-5, save_every=7)
    np.testing.assert_array_equal(a["q"].values, b["q"].values)
    np.testing.assert_array_equal(a.attrs["x_end"], b.attrs["x_end"])
    assert a.attrs["n_events"] == b.attrs["n_events"]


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


def test_ctrl_c_keeps_the_rows_computed_and_exits_130(tmp_path):
    # a 5000 s run (minutes) interrupted after its first chunks: exit 130, one line, and
    # the file holds the rows before the interrupt, marked as such
    import signal
    import subprocess
    import sys
    import time
    # the same command briefly first: compiled and cached, so the long one is computing
    # (not compiling) when the interrupt comes
    subprocess.run([sys.executable, "-m", "heavyhaul", "simulate", "--t-end", "0.1",
                    "--integrator", "rk4", "--out", "warm.nc"], cwd=tmp_path, check=True,
                   capture_output=True)
    # SIGINT as a terminal gives it: a suite started in the background of a script
    # (``.ci/run &``) passes SIGINT on ignored, and Python then installs no handler
    proc = subprocess.Popen([sys.executable, "-m", "heavyhaul", "simulate", "--t-end", "5000",
                             "--integrator", "rk4", "--out", "r.nc"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(8)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (out, err)
    assert err.strip().splitlines()[-1].startswith("interrupted at t = ")
    ds = load(tmp_path / "r.nc")
    assert ds.attrs["status"] == "interrupted" and 0 < ds.attrs["t_last"] < 5000
    assert ds.sizes["t"] > 1 and np.isfinite(ds["X1"].values).all()
    assert ds["t"].values[-1] == pytest.approx(ds.attrs["t_last"])


def test_a_default_step_never_warns_about_itself():
    # simulate --preset twocar warned that its own default step was unstable (h*lambda
    # 2.99 > 2.78 at the stroke its transient reaches): the default is refined and rerun
    with warnings.catch_warnings():
        warnings.simplefilter("error", hh.CoarseStepWarning)
        ds = hh.simulate("twocar")
    assert ds.attrs["dt"] < ds.attrs["dt_default"] and ds.attrs["step_stiffness"] <= 2.78
    assert ds.attrs["notes"].startswith("default step refined from")
    T = 2 * np.pi / ds.attrs["param_omega"]
    assert T / ds.attrs["dt"] == pytest.approx(round(T / ds.attrs["dt"]), abs=1e-6)
    # a given step still warns where it is beyond RK4's stability
    with pytest.warns(hh.CoarseStepWarning, match="beyond RK4's stability"):
        hh.simulate("twocar", dt=ds.attrs["dt_default"], t_end=1.0)


def test_a_run_from_an_orbit_points_end_state_goes_on():
    """``s0`` carries the envelope gear's force: a run from an orbit point's end state
    and element state is the same trajectory as one long run from x0."""
    import math

    P = hh.preset("paper", gear_model="envelope", omega=5.0)
    od = hh.orbit_diagram(P, "omega", [5.0], transient=6, record=4, kernel="scalar")
    T = 2 * math.pi / 5.0
    dt = float(od["dt"].values[0])
    long = hh.simulate(P, t_end=12 * T, dt=dt, t_save_from=10 * T, save_every=1)
    on = hh.simulate(P, t_end=2 * T, dt=dt, x0=od["state_end"].values[0],
                     s0=od["element_state_end"].values[0], save_every=1)
    np.testing.assert_allclose(on["X1"].values[-1], long["X1"].values[-1], rtol=1e-6)
    np.testing.assert_allclose(on["F_DGL"].values[::50], long["F_DGL"].values[::50],
                               rtol=1e-6, atol=1.0)
    with pytest.raises(hh.ParameterError, match="s0"):
        hh.simulate(P, t_end=T, s0=[1.0])

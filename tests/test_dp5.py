"""The adaptive DP5 prototype (heavyhaul.integrate.dp5; benchmarks/results/dp5.md)."""

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.integrate import dp5
from heavyhaul.integrate.reference import reference


def test_dp5_against_reference_error_follows_rtol():
    P = hh.preset("paper", omega=5.0)
    tt = np.linspace(0, 0.3, 31)
    log = []
    ref = reference(P, tt, log=log)
    errs = []
    for rtol in (1e-6, 1e-8):
        out, cnt, st = dp5.integrate_model(P, tt, dp5.tolerances(rtol))
        assert st == dp5.OK
        assert cnt[dp5.C_EVENTS] == len(log)  # every switch of the reference, no more
        errs.append(np.abs(out - ref).max() / np.abs(ref).max())
    # benchmarks/results/dp5.md: 10-30 x rtol over these 67 switches
    assert errs[0] < 50e-6 and errs[1] < 50e-8


def test_dp5_orbit_point_matches_rk4_event():
    kw = dict(transient=20, record=10)
    ds = hh.orbit_diagram("paper", "omega", [5.0], **kw)
    d = dp5.orbit_sweep("paper", "omega", [5.0], rtol=1e-7, **kw)
    assert d["label"] == list(ds["label"].values) == ["1P"]
    s = ds["strobe"].values[0, -1]
    assert np.abs(d["strobe"][0, -1] - s).max() < 1e-6 * np.abs(s).max()
    assert d["impacts_per_period"][0] == ds["impacts_per_period"].values[0]
    assert d["lyapunov"][0] == pytest.approx(ds["lyapunov"].values[0], rel=1e-3)


def test_dp5_exponent_does_not_depend_on_the_twin_distance():
    # a switch placed on the dense output (not on the step's own solution) kicked the
    # twin: -0.93 at d0 = 1e-10 against -2.285 (rk4_event) before the refinement
    lam = [dp5.orbit_sweep("paper", "omega", [4.5], rtol=1e-7, d0=d0, transient=10,
                           record=10)["lyapunov"][0] for d0 in (1e-6, 1e-10)]
    assert lam[0] == pytest.approx(lam[1], rel=1e-3)


def test_dp5_stops_on_sharp_switch_sliding_and_refuses_the_envelope_gear():
    d = dp5.orbit_sweep(hh.preset("paper", branch_switch="sharp"), "omega", [5.0], transient=2,
                        record=3, rtol=1e-7)
    assert d["status"] == ["chatter"] and d["label"] == ["diverged"]
    with pytest.raises(hh.ParameterError, match="envelope"):
        dp5.orbit_sweep(hh.preset("paper", gear_model="envelope"), "omega", [5.0], transient=2,
                        record=3)


# orbit_diagram(integrator="dp5"): the wiring (tiny sweeps: a few periods, two points)
KW = dict(transient=3, record=3)
V = [4.8, 5.2]


def test_orbit_diagram_dp5_is_orbit_sweep():
    ds = hh.orbit_diagram("paper", "omega", V, integrator="dp5", rtol=1e-6, **KW)
    d = dp5.orbit_sweep("paper", "omega", V, rtol=1e-6, **KW)
    assert list(ds["label"].values) == d["label"]
    assert np.array_equal(ds["strobe"].values, d["strobe"])
    assert np.array_equal(ds["lyapunov"].values, d["lyapunov"])
    counts = np.stack([ds[k].values for k in ("steps_accepted", "steps_rejected", "events",
                                              "rhs_evaluations")], axis=1)
    assert np.array_equal(counts, d["counts"])
    assert ds.attrs["integrator"] == "dp5" and ds.attrs["rtol"] == 1e-6
    assert list(ds["status"].values) == ["ok", "ok"]
    # the mean accepted step times the accepted steps per period is the period
    T = 2 * np.pi / np.asarray(V)
    assert np.allclose(ds["dt"].values * ds["steps_per_period"].values, T, rtol=1e-12)
    assert np.allclose(ds["steps_per_period"].values * (KW["transient"] + KW["record"]),
                       d["counts"][:, dp5.C_STEPS], rtol=1e-12)


def test_dp5_check_step_reruns_at_half_the_tolerance(monkeypatch):
    seen = []
    sweep = dp5.dp5_sweep

    def spy(pts, op, tol, ch, out):
        seen.append(tol.rtol)
        return sweep(pts, op, tol, ch, out)

    monkeypatch.setattr(dp5, "dp5_sweep", spy)
    ds = hh.orbit_diagram("paper", "omega", V, integrator="dp5", rtol=1e-6, check_step=True,
                          **KW)
    assert sorted(set(seen)) == [5e-7, 1e-6]
    assert ds.attrs["check"] == "half tolerance" and ds.attrs["check_step"] == 1
    fine = dp5.orbit_sweep("paper", "omega", V, rtol=5e-7, **KW)
    assert list(ds["label_half_step"].values) == fine["label"]
    assert list(ds["period_half_step"].values) == list(fine["period"])
    assert not ds["label_changed"].values.any()


@pytest.mark.parametrize("P,kw,needle", [
    (hh.preset("paper", gear_model="envelope"), {}, "gear_model 'envelope'"),
    (hh.preset("paper", branch_switch="sharp"), {}, "branch_switch 'sharp'"),
    ("paper", dict(steps_per_period=4000), "steps_per_period"),
    ("paper", dict(device="cuda"), "device 'cuda'"),
    ("paper", dict(client=object()), "client"),
])
def test_dp5_refuses_up_front_what_it_does_not_integrate(P, kw, needle):
    with pytest.raises(hh.ParameterError, match=needle) as e:
        hh.orbit_diagram(P, "omega", V, integrator="dp5", **KW, **kw)
    assert "rk4_event" in e.value.fix


def test_dp5_continue_seed_resume_and_status():
    ds = hh.orbit_diagram("paper", "omega", V, integrator="dp5", rtol=1e-6, seed="continue",
                          **KW)
    # the second point starts from the first one's final state
    d = dp5.orbit_sweep("paper", "omega", V[1:], rtol=1e-6, x0=ds["state_end"].values[0], **KW)
    assert np.array_equal(ds["strobe"].values[1], d["strobe"][0])
    # resume compares rtol as it compares the integrator
    with pytest.raises(hh.ParameterError, match="rtol=1e-06"):
        hh.orbit_diagram("paper", "omega", V, integrator="dp5", rtol=2e-6, seed="continue",
                         resume=ds, **KW)
    with pytest.raises(hh.ParameterError, match="integrator='dp5'"):
        hh.orbit_diagram("paper", "omega", V, seed="continue", resume=ds, **KW)
    again = hh.orbit_diagram("paper", "omega", V, integrator="dp5", rtol=1e-6, seed="continue",
                             resume=ds, **KW)
    assert np.array_equal(again["strobe"].values, ds["strobe"].values)
    assert np.array_equal(again["rhs_evaluations"].values, ds["rhs_evaluations"].values)
    # a stopped point says why and what to do
    from heavyhaul.analysis.orbit import _dp5_status
    res = np.zeros(6, dtype=np.int64)
    res[0], res[1] = dp5.CHATTER, 123
    msg = _dp5_status(res)
    assert "chatter" in msg and "123 accepted steps" in msg and "rk4_event" in msg
    with pytest.raises(hh.ParameterError, match="for a simulation"):
        hh.simulate("paper", t_end=0.1, integrator="dp5")


def test_cli_orbit_diagram_with_dp5(tmp_path):
    from typer.testing import CliRunner

    from heavyhaul.cli import app
    from heavyhaul.results import load
    out = tmp_path / "od.nc"
    r = CliRunner().invoke(app, ["orbit-diagram", "--values", "4.8,5.2", "--transient", "3",
                                 "--record", "3", "--integrator", "dp5", "--rtol", "1e-6",
                                 "--check-step", "--out", str(out)])
    assert r.exit_code == 0, r.output
    ds = load(out)
    assert ds.attrs["integrator"] == "dp5" and ds.attrs["rtol"] == 1e-6
    assert ds.attrs["check"] == "half tolerance"
    assert "label changed at half the tolerance at omega = none" in r.output
    ref = dp5.orbit_sweep("paper", "omega", V, rtol=1e-6, **KW)
    assert list(ds["label"].values) == ref["label"]
    assert np.array_equal(ds["strobe"].values, ref["strobe"])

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

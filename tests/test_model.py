"""heavyhaul.Model: chains built in Python run through simulate, sections and the reference."""

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.integrate.reference import reference
from conftest import run_chain

SPRING = dict(k=200.0, c=4.0, k3=0.0)


def forced(omega=7.0):
    return hh.Model.build({"m": 2.0},
                          [("k", "spring", "m", None, SPRING),
                           ("f", "harmonic", None, "m", dict(Ft=3.0, omega=omega, phi=0.0))],
                          x0=[0.1, 0.0], name="forced")


def three_masses():
    """Three masses, two couplings: a slack contact with an Eq.-8-free spring behind it."""
    contact = dict(Kn=2e4, Cc=20.0, d=0.01, cospsi=1.0, musin=0.0, no_adhesion=0.0,
                   friction_mode=0.0, friction_eps=1e-3)
    return hh.Model.build(
        {"a": 1.0, "b": 2.0, "c": 1.5},
        [("hold", "spring", "a", None, dict(k=300.0, c=5.0, k3=0.0)),
         ("slack", "contact", "a", "b", contact),
         ("coupling", "spring", "b", "c", dict(k=500.0, c=10.0, k3=1e5)),
         ("rest", "spring", "c", None, dict(k=100.0, c=2.0, k3=0.0)),
         ("drive", "harmonic", None, "c", dict(Ft=20.0, omega=9.0, phi=0.0))],
        x0=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], name="three")


def test_a_model_runs_in_the_same_kernels_as_a_hand_packed_chain():
    mdl = forced()
    ds = hh.simulate(mdl, t_end=1.0, dt=1e-3, integrator="rk4", save_every=1)
    # plain RK4 on one mass takes the accelerator, as a preset would: the same bits
    y = run_chain(mdl.chain, mdl.x0, 1e-3, 1000, path="generated")
    assert ds["x_m"].values[-1] == y[0] and ds["v_m"].values[-1] == y[1]
    np.testing.assert_allclose(y, run_chain(mdl.chain, mdl.x0, 1e-3, 1000), rtol=1e-13)
    ev = hh.simulate(mdl, t_end=1.0, dt=1e-3, save_every=1)  # rk4_event: the core
    y = run_chain(mdl.chain, mdl.x0, 1e-3, 1000, method="rk4_event")
    assert ev["x_m"].values[-1] == y[0] and ev["v_m"].values[-1] == y[1]
    # outputs are named after the model's masses and elements, in SI
    assert ds["F_k"].attrs["units"] == "N" and ds["u_f"].attrs["units"] == "m"
    np.testing.assert_allclose(ds["F_k"], 200.0 * ds["x_m"] + 4.0 * ds["v_m"], rtol=1e-12)


def test_a_model_orbit_diagram_labels_and_exponents():
    od = hh.model_orbit(forced(), "omega", [5.0, 7.0], transient=40, record=300,
                        steps_per_period=400)
    assert list(od["label"].values) == ["1P", "1P"]
    # the linear oscillator's exponent is its decay rate -c/(2m)
    np.testing.assert_allclose(od["lyapunov"].values, -1.0, atol=0.02)


def test_a_sweep_writes_the_value_into_its_slot():
    mdl = forced()
    assert mdl.with_value("k.k", 300.0).chain.elements[0].params == (300.0, 4.0, 0.0)
    assert mdl.with_value("omega", 5.0).omega == 5.0
    with pytest.raises(hh.ParameterError, match="element.field"):
        mdl.slots("stiffness")


def test_three_masses_with_slack_agree_with_the_reference():
    mdl = three_masses()
    ds = hh.simulate_model(mdl, t_end=1.5, dt=2e-4, integrator="rk4_event", save_every=250)
    assert ds.attrs["n_events"] > 10  # the slack closes and opens
    sim = np.column_stack([ds[f"x_{m}"] for m in "abc"] + [ds[f"v_{m}"] for m in "abc"])
    # At rtol = 1e-10 a restart's state lies on the surface it crossed by rounding on the
    # outside (at the default it happens to lie inside): there the reference must still
    # see the return across it within its first step (measured 2026-12-24: without that,
    # 24 slack switches instead of 21 and the end state far off)
    for tol in (dict(rtol=1e-10, atol=1e-12), {}):
        log = []
        ref = reference(mdl, ds["t"].values, log=log, **tol)
        np.testing.assert_allclose(sim, ref, atol=1e-7, err_msg=str(tol))  # measured 1e-8
    # the slack opens at 0.9632 s and closes again 4.7 ms later, within the reference's
    # first step after the restart: the reference must not miss that return
    opens = [t for t, name, old, new, _ in log if name == "slack" and new == 0]
    closes = [t for t, name, old, new, _ in log if name == "slack" and old == 0]
    assert any(0.96 < a < 0.964 and any(a < b < a + 0.006 for b in closes) for a in opens)


def test_three_masses_orbit_diagram_runs_with_labels_and_exponents():
    od = hh.model_orbit(three_masses(), "drive.Ft", [5.0, 20.0], transient=60, record=32,
                        steps_per_period=600)
    assert list(od["label"].values) == ["1P", "1P"]
    assert np.all(od["lyapunov"].values < -0.3)  # measured -0.60 and -0.74 1/s
    # the same sweep through orbit_diagram itself, as a preset's: impact section of the
    # model's contact, named section coordinates, the swept slot's description
    full = hh.orbit_diagram(three_masses(), "drive.Ft", [5.0, 20.0], transient=60, record=32,
                            steps_per_period=600, max_period=16, lyap_tol=0.01, u_bound=1e3)
    np.testing.assert_array_equal(full["strobe"].values, od["strobe"].values)
    assert full["impacts_per_period"].values[1] > 0  # the slack closes every period
    assert "strobe_u_slack" in full and "impact_x_a" in full
    assert full["drive.Ft"].attrs["long_name"] == "Ft of drive"
    assert full.attrs["preset"] == "three" and full.attrs["model"] == "three"


def test_a_preset_is_a_model():
    P = hh.preset("paper", omega=5.2)
    mdl = hh.Model.from_params(P)
    assert [o.name for o in mdl.observables][:2] == ["X1", "X2"] and mdl.omega == 5.2
    a, b = hh.simulate(mdl, t_end=0.3), hh.simulate(P, t_end=0.3)
    assert a["X1"].values.tobytes() == b["X1"].values.tobytes()
    assert a["a_car"].attrs["units"] == "m/s2" and a.attrs["param_omega"] == 5.2
    # a sweep of a preset model goes through its parameters (Kc packs as Kc/cos psi)
    assert mdl.at("Kc", 2e8).chain.elements[1].params[0] == pytest.approx(2e8 / P["cospsi"])
    with pytest.raises(hh.ParameterError, match="numeric"):
        mdl.check_param("gear")


@pytest.mark.parametrize("bad,match", [
    (dict(kind="sprung"), "kind"), (dict(fields=dict(k=1.0)), "takes the fields"),
    (dict(b="z"), "must name a mass")])
def test_a_model_built_wrong_says_what_and_how_to_fix(bad, match):
    spec = dict(name="k", kind="spring", a="m", b=None, fields=SPRING) | bad
    with pytest.raises(hh.ParameterError, match=match):
        hh.Model.build({"m": 1.0}, [tuple(spec.values())])


def test_the_readme_duffing_example():
    # README "Use": a user model through simulate and orbit_diagram, as printed there
    duffing = hh.Model.build(
        masses={"m": 1.0},
        elements=[("spring", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
                  ("drive", "harmonic", None, "m", dict(Ft=0.2, omega=1.2, phi=0.0))],
        x0=[1.0, 0.0], name="duffing")
    ds = hh.simulate(duffing, t_end=100.0, dt=0.01, u_bound=1e3)
    assert list(ds.data_vars)[:5] == ["x_m", "v_m", "u_spring", "w_spring", "F_spring"]
    # and through the reference: RK4 at 0.01 s is fourth order on this smooth system
    t = ds["t"].values[:1001:100]
    ref = reference(duffing, t)
    np.testing.assert_allclose(ds["x_m"].values[:1001:100], ref[:, 0], atol=1e-6)
    od = hh.orbit_diagram(duffing, "drive.Ft", [0.2, 0.3, 0.5], transient=100, record=64,
                          steps_per_period=400, u_bound=1e3)
    assert list(od["label"].values) == ["1P", "chaotic", "chaotic"]
    np.testing.assert_allclose(od["lyapunov"].values, [-0.151, 0.071, 0.105], atol=5e-4)

"""Orbit diagrams (heavyhaul.analysis.orbit): periods, labels, continuation, the flagged
step, bad input, accelerator and core alike."""

import warnings

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.analysis.orbit import find_period, orbit_diagram


def test_find_period_on_known_cycles():
    rng = np.random.default_rng(1)
    base = rng.normal(size=(3, 4))
    two = np.tile(base[:2], (20, 1))
    three = np.tile(base, (10, 1))
    assert find_period(two, 1e-9, 8) == 2
    assert find_period(three, 1e-9, 8) == 3
    assert find_period(three, 1e-9, 2) == 0
    assert find_period(rng.normal(size=(40, 4)), 1e-6, 16) == 0


def test_continuation_seeds_from_previous_point_and_diverged_points_are_labelled(quiet):
    vals = [4.0, 4.2]
    ds = orbit_diagram(hh.preset("paper", Ft=5e9), "omega", vals, transient=1, record=2,
                       steps_per_period=40000, seed="continue")
    assert list(ds["label"].values) == ["diverged", "diverged"]
    assert all(s.startswith("diverged at t =") for s in ds["status"].values)
    ds = orbit_diagram("paper", "omega", [5.0, 5.1], transient=2, record=2, seed="continue",
                       direction="down", lyapunov=False)
    assert ds.attrs["seed"] == "continue" and ds.attrs["complete"] == 1


def test_continuation_carries_the_envelope_gears_force_state(quiet):
    """A continued point starts where the previous one ended, gear force included:
    two continued runs of R periods equal one run of 2R periods (to rounding of the
    restarted clock); restarting from the mechanical state alone does not."""
    P = hh.preset("paper").replace(gear_model="envelope", **{"buffer.travel": 1.0})
    R = 3
    kw = dict(transient=0, record=R, lyapunov=False, steps_per_period=4000)
    two = orbit_diagram(P, "omega", [5.0, 5.0 + 1e-15], seed="continue", **kw)
    one = orbit_diagram(P, "omega", [5.0], **{**kw, "record": 2 * R})
    ref = one["strobe"].values[0, R:]
    scale = np.abs(ref).max()
    assert two["element_state_end"].shape == (2, 4)  # (F, u) of each of the two gears
    assert np.abs(two["strobe"].values[1] - ref).max() < 1e-9 * scale
    mech = orbit_diagram(P, "omega", [5.0], x0=two["state_end"].values[0], **kw)
    # README: "restarting from the mechanical state alone moved the first periods of a run
    # by 7 %" (measured 7.3 % of the state's scale; the carried state: 1.1e-12)
    assert f"{np.abs(mech['strobe'].values[0] - ref).max() / scale:.2f}" == "0.07"


def test_a_point_that_goes_deeper_than_the_step_assumes_is_flagged():
    """drive = both at omega = 6 reaches 0.217 m, where the blend's rate makes the
    rule's step unstable (its labels there are chaos at this step, 1P at half of it:
    docs/phenomena.md): a given step is flagged; the default step refines itself
    there and reruns the point, and never warns; the default drive on [4, 6] stays
    within the bound."""
    kw = dict(transient=20, record=5, lyapunov=False)
    P = hh.preset("paper", drive="both")
    from heavyhaul.integrate.step import default_step
    pts = [hh.Model.from_params(P.replace(omega=w)) for w in (5.0, 6.0)]
    rule = np.array([round(2 * np.pi / m.omega / default_step(m.chain, m.drive)) for m in pts])
    with pytest.warns(hh.CoarseStepWarning, match="beyond RK4's stability for the smooth blend"):
        ds = orbit_diagram(P, "omega", [5.0, 6.0], steps_per_period=rule, **kw)
    # docs/phenomena.md: "this run flags 5.0 and 6.0 with h*lambda = 3.9 and 4.6"
    assert [f"{v:.1f}" for v in ds["step_stiffness"].values] == ["3.9", "4.6"]
    assert "step beyond RK4 stability at the reached stroke 0.217 m" in ds["status"].values[1]
    with warnings.catch_warnings():
        warnings.simplefilter("error", hh.CoarseStepWarning)
        auto = orbit_diagram(P, "omega", [5.0, 6.0], **kw)
    assert (auto["steps_per_period"].values > rule).all()
    assert (auto["step_stiffness"].values <= 2.78).all()
    assert all("default step refined" in st for st in auto["status"].values)
    with warnings.catch_warnings():
        warnings.simplefilter("error", hh.CoarseStepWarning)
        ok = orbit_diagram("paper", "omega", [4.0, 5.0, 6.0], **kw)
    # "the default drive at 4-6 stays at 1.7-2.5"
    hl = ok["step_stiffness"].values
    assert 1.65 <= hl.min() and hl.max() < 2.55 and set(ok["status"].values) == {"ok"}


@pytest.mark.parametrize("kw,needle", [
    (dict(param="omgea", values=[1.0]), "param must be a parameter"),
    (dict(param="drive", values=[1.0]), "param must be a numeric parameter"),
    (dict(param="omega", values=[]), "values must hold at least one value"),
    (dict(param="omega", values=[-1.0]), "omega must be > 0"),
    (dict(param="omega", values=[5.0], record=1), "record must be an integer >= 2"),
    (dict(param="omega", values=[5.0], transient=True), "transient must be an integer >= 0"),
    (dict(param="omega", values=[5.0], tol=2.0), "tol must lie in (0, 1)"),
    (dict(param="omega", values=[5.0], seed="random"), "seed must be one of"),
    (dict(param="omega", values=[5.0], d0=0.0), "d0 must be a finite number > 0"),
    (dict(param="omega", values=[5.0], phi0=float("nan")), "phi0 must be a finite phase"),
    (dict(param="omega", values=[5.0], max_impacts_per_period=-1), "must be an integer >= 0"),
    (dict(param="omega", values=[5.0], u_bound=-1.0), "u_bound must be a finite number > 0"),
])
def test_bad_sweep_input(kw, needle):
    with pytest.raises(hh.ParameterError, match=None) as exc:
        orbit_diagram("paper", **kw)
    assert needle in str(exc.value)


def test_generated_plain_sweep_matches_generic_kernel(quiet):
    from heavyhaul.analysis import orbit as O
    kw = dict(transient=2, record=4, seed="fixed", direction="up", integrator="rk4", phi0=0.0,
              x0=None, lyapunov=True, d0=1e-8, tol=1e-6, max_period=32, lyap_tol=0.02,
              max_impacts_per_period=16, u_bound=1.0)
    a = O._orbit("paper", "omega", [4.5, 5.5], 40000, None, kernel="scalar", **kw)
    b = O._orbit("paper", "omega", [4.5, 5.5], 40000, None, kernel="core", **kw)
    np.testing.assert_allclose(a["strobe"].values, b["strobe"].values, atol=1e-9)
    np.testing.assert_allclose(a["impact_t"].values, b["impact_t"].values, atol=1e-9)
    np.testing.assert_allclose(a["lyapunov"].values, b["lyapunov"].values, rtol=1e-4)
    assert (a["impact_side"].values == b["impact_side"].values).all()


def test_without_lyapunov_aperiodic_points_are_not_called_quasi_periodic(quiet):
    # the chattering sharp switch at a coarse step: aperiodic strobe points (make bench)
    with pytest.warns(hh.ModelWarning, match="Filippov"):
        ds = orbit_diagram(hh.preset("paper", branch_switch="sharp"), "omega", [5.0],
                           transient=5, record=8, integrator="rk4", steps_per_period=2000,
                           lyapunov=False)
    assert ds["period"].values[0] == 0 or ds["label"].values[0] == "aperiodic"
    assert ds["label"].values[0] == "aperiodic"


def test_ctrl_c_in_the_step_check_leaves_the_sweep_unfinished(quiet):
    """A sweep interrupted in its half-step pass is not finished: it must not come back
    complete with half-step labels the check never computed (a cached report run would
    then say 'not converged' where nothing was checked)."""
    seen = {"first pass done": False}

    def progress(done, n):
        if seen["first pass done"]:
            raise KeyboardInterrupt  # the first call of the half-step pass
        seen["first pass done"] = done == n

    ds = hh.orbit_diagram("paper", "omega", [4.5, 5.0], transient=1, record=3,
                          steps_per_period=2000, kernel="core", lyapunov=False,
                          check_step=True, progress=progress)
    assert seen["first pass done"]
    assert ds.attrs["complete"] == 0 and "label_changed" not in ds
    again = hh.orbit_diagram("paper", "omega", [4.5, 5.0], transient=1, record=3,
                             steps_per_period=2000, kernel="core", lyapunov=False,
                             check_step=True, resume=ds)
    assert again.attrs["complete"] == 1 and "label_changed" in again


def test_named_section_coordinates_are_the_models_outputs_at_the_section_states():
    # strobe_X1, impact_Y ...: the model's kinematic outputs at each section state, with
    # their units, nan where no state was recorded (an impact slot left empty)
    from heavyhaul.model import as_model

    P = hh.preset("paper")
    ds = orbit_diagram(P, "omega", [4.0, 5.0], transient=1, record=3, lyapunov=False)
    model = as_model(P)
    obs = model.observables or model.default_observables()
    kin = [o for o in obs if o.kinematic]
    assert kin and all(f"strobe_{o.name}" in ds and f"impact_{o.name}" in ds for o in kin)
    assert not any(f"strobe_{o.name}" in ds for o in obs if not o.kinematic)
    for sec, var in (("strobe", "strobe"), ("impact", "impact_state")):
        arr = ds[var].values
        flat = arr.reshape(-1, arr.shape[-1])
        ref = model.outputs(np.zeros(len(flat)), np.nan_to_num(flat))
        empty = np.isnan(arr[..., 0])
        for o in kin:
            want = ref[o.name].values.reshape(arr.shape[:-1]).copy()
            want[empty] = np.nan
            got = ds[f"{sec}_{o.name}"]
            np.testing.assert_array_equal(got.values, want)
            assert got.attrs["units"] == o.units and got.dims == ds[var].dims[:-1]
    assert np.isnan(ds["impact_Y"].values[ds["impact_side"].values == 0]).all()
    assert np.isfinite(ds["impact_Y"].values[ds["impact_side"].values != 0]).all()


def test_section_coordinates_evaluate_no_force_law(monkeypatch):
    # the kinematic outputs need no force: building a sweep's result does not evaluate
    # the gears' laws at its section points (serial time two threads cannot share), and the
    # kinematics alone are those of the full evaluation
    from heavyhaul.integrate import kernels as K
    from heavyhaul.model import as_model

    model = as_model(hh.preset("paper", gear_model="envelope"))
    cols = 2 * model.chain.n + model.chain.pack().n_state
    ys = np.random.default_rng(1).normal(0.0, 0.01, (7, cols))
    t = np.linspace(0.0, 1.0, 7)
    U, W, F = model.element_outputs(t, ys)
    Uk, Wk, Fk = model.element_outputs(t, ys, forces=False)
    pk, n = model.chain.pack(), model.chain.n
    for e, (a, b) in enumerate(zip(pk.a, pk.b)):  # u = x_a - x_b, w = v_a - v_b (-1: none)
        for got, off in ((Uk, 0), (Wk, n)):
            want = ((ys[:, off + a] if a >= 0 else 0.0) - (ys[:, off + b] if b >= 0 else 0.0))
            np.testing.assert_allclose(got[:, e], want, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(Uk, U)
    np.testing.assert_array_equal(Wk, W)
    assert np.isfinite(F).all() and np.isnan(Fk).all()
    for forces in (True, False):  # too few columns: said, not read beyond the rows
        with pytest.raises(hh.ParameterError, match="ys"):
            model.element_outputs(t, ys[:, :3], forces=forces)

    def no_force(*a):
        raise AssertionError("a force law was evaluated")

    monkeypatch.setattr(K, "element_outputs", no_force)
    kin = model.output_values(t, ys, kinematic=True)
    assert kin and all(np.isfinite(v).all() for v, _ in kin.values())
    ds = orbit_diagram("paper", "omega", [4.0, 5.0], transient=1, record=3, lyapunov=False)
    assert np.isfinite(ds["strobe_X1"].values).all()

"""Draft-gear presets (MT-2, MT-3) and the three gear models."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import heavyhaul as hh
import laws
from heavyhaul.gears import RATED, characteristics
from heavyhaul.integrate.reference import reference
from heavyhaul.models.chain import gear_element


@pytest.mark.parametrize("gear", ["mt2", "mt3"])
def test_mt_gears_closed_to_rated_travel_meet_their_published_figures(gear):
    P = hh.preset("paper", gear=gear)
    assert P["gear_model"] == "eq8_solid" and P["buffer.travel"] == 0.083
    c = characteristics(P)  # closed quasi-statically to 83 mm and back
    r = RATED[gear]
    assert c.travel == pytest.approx(r["travel"])
    assert 0.8 * r["force"] < c.force <= r["force"]
    assert c.capacity >= r["capacity"]
    assert c.ratio >= r["ratio"]
    # beyond the travel the gear is solid: the slope jumps by K_solid
    x = np.array([0.082, 0.0829, 0.0831, 0.084])
    kind, block = gear_element(P, sharp=True)
    f = np.array([hh_force(kind, block, u) for u in x])
    before, after = (f[1] - f[0]) / 0.0009, (f[3] - f[2]) / 0.0009
    assert after - before == pytest.approx(P["buffer.K_solid"], rel=0.05)


def hh_force(kind, block, u, w=1e-9):
    from heavyhaul.integrate.kernels import drive_element

    f = np.empty(1)
    drive_element(kind, np.array(block), np.array([u]), np.array([w]), f)
    return f[0]


def test_printed_gear_has_no_stop_and_the_gear_preset_yields_to_explicit_values():
    P = hh.preset("paper")
    assert P["gear"] == "printed" and P["gear_model"] == "eq8"
    assert P["buffer.loading.F0"] == -3.6e4
    Q = hh.preset("paper", gear="mt2", **{"buffer.loading.F4": 2e5})
    assert Q["buffer.loading.F4"] == 2e5 and Q["buffer.loading.F1"] == 1.9e5
    # a copy keeps following the gear preset for what was not given
    R = Q.replace(gear="mt3")
    assert R["buffer.loading.F1"] == 1.7e5 and R["buffer.loading.F4"] == 2e5
    with pytest.raises(hh.ParameterError, match="gear_model"):
        hh.preset("paper", gear_model="wedge")


@pytest.mark.parametrize("k_lock", [1e12, 1e9])
def test_envelope_dissipates_the_area_between_its_envelopes(k_lock):
    P = hh.preset("paper", gear="mt2", gear_model="envelope", **{"buffer.K_lock": k_lock})
    c = characteristics(P, n=20001)
    x = P["buffer.travel"]
    between = laws.branch_work(P, "loading", x) - laws.branch_work(P, "unloading", x)
    # at the reversal the force state falls along the locked stiffness: a corner of
    # area about (F_load - F_unload)^2 / (2 K_lock) is cut from the loop
    jump = float(laws.bracket(P, "loading", x, 0.0) - laws.bracket(P, "unloading", x, 0.0))
    corner = jump**2 / (2 * k_lock)
    assert c.absorbed == pytest.approx(between - corner, rel=2e-3)
    assert (c.absorbed < between) and (between - c.absorbed) < 0.05 * between


def test_envelope_force_state_stays_between_its_envelopes_and_converges(quiet):
    P = hh.preset("paper", gear="mt2", gear_model="envelope", Ft=2e6, omega=3.0)
    runs = [hh.simulate(P, t_end=4.0, dt=h, save_every=int(round(2e-4 / h)))
            for h in (1e-5, 5e-6)]
    ds = runs[1]
    lo, hi = laws.envelope_bounds(P, ds.X1.values, ds.V1.values)  # Eq. 8, written apart
    F = ds.F_DGL.values
    assert np.isfinite(F).all() and np.abs(F).max() > 5e5
    assert np.all(F >= lo - 1e-6 * np.abs(lo).max()) and np.all(F <= hi + 1e-6 * np.abs(hi).max())
    assert np.any(F < hi - 1e4) and np.any(F > lo + 1e4)  # it does leave the envelopes
    assert ds.attrs["n_chatter_steps"] == 0
    err = np.abs(runs[0].X1.values - runs[1].X1.values).max()
    assert err < 1e-6  # m; measured 3.6e-7 m against a stroke of 0.05 m


@pytest.mark.parametrize("model", ["eq8", "eq8_solid", "envelope"])
def test_every_gear_model_runs_every_analysis(model, quiet):
    from heavyhaul.analysis.orbit import orbit_diagram

    P = hh.preset("paper", gear="mt2", gear_model=model)
    ds = hh.simulate(P, t_end=1.0)
    assert np.isfinite(ds.F_DGL.values).all()
    two = hh.simulate(hh.preset("twocar", gear="mt2", gear_model=model), t_end=0.5)
    assert np.isfinite(two.F_DGR.values).all() and np.abs(two.F_DGR.values).max() > 1e4
    od = orbit_diagram(P, "omega", [5.0, 5.5], transient=5, record=4)
    # mt2 at Ft = 5e5 stays inside its travel: the three models give the same 1P motion
    assert list(od.label.values) == ["1P", "1P"]
    assert np.all(od.lyapunov.values < -0.5)


def test_reference_refuses_the_envelope_gear():
    with pytest.raises(hh.ParameterError, match="envelope"):
        reference(hh.preset("paper", gear_model="envelope"), np.array([0.0, 0.1]))


def test_envelope_exponent_does_not_depend_on_the_strobe_phase(quiet):
    # the twin carries its own force state, rescaled with the rest of its separation:
    # on a 1P orbit the exponent is a property of the orbit, not of the phase it is read at
    from heavyhaul.analysis.orbit import orbit_diagram

    P = hh.preset("paper", gear="mt2", gear_model="envelope", omega=5.9)
    lam = [float(orbit_diagram(P, "omega", [5.9], transient=30, record=30, phi0=phi)
                 ["lyapunov"][0]) for phi in (0.0, 2.09)]
    assert lam[0] < -1 and lam[1] == pytest.approx(lam[0], rel=0.01)


def test_a_saved_run_restores_parameters_that_follow_their_gear_preset():
    from heavyhaul.simulation import params_of

    ds = hh.simulate(hh.preset("paper", gear="mt2", omega=5.0), t_end=0.05)
    P = params_of(ds)
    assert P["omega"] == 5.0 and P["buffer.loading.F1"] == 1.9e5
    assert P.replace(gear="mt3")["buffer.loading.F1"] == 1.7e5


# The gear table of the README and docs/model.md (gear-info), each figure from the closed-form integral of Eq. 8
# (tests/laws.py), not from the compiled element: force at 83 mm (MN), capacity (kJ),
# absorption ratio (%).
README_GEARS = [("mt2", "eq8_solid", "2.202", "58.4", "85.0"),
                ("mt3", "eq8_solid", "1.970", "52.3", "85.0"),
                ("mt2", "envelope", "2.202", "58.4", "82.0")]


def _closed_form_figures(P, x=0.083):
    from scipy.integrate import quad
    from scipy.optimize import brentq
    force = float(laws.bracket(P, "loading", x, 0.0))
    capacity = laws.branch_work(P, "loading", x)
    released = laws.branch_work(P, "unloading", x)
    absorbed = capacity - released
    if P["gear_model"] == "envelope":
        # at the reversal the force falls along K_lock until it meets the unloading branch:
        # that corner is cut from the loop
        k = P["buffer.K_lock"]
        line = lambda u: force - k * (x - u)  # noqa: E731
        gap = lambda u: line(u) - float(laws.bracket(P, "unloading", u, 0.0))  # noqa: E731
        u_meet = brentq(gap, x - 0.01, x)
        absorbed -= quad(gap, u_meet, x, epsabs=1e-9)[0]
    return force, capacity, absorbed / capacity


@pytest.mark.parametrize("gear,model,force,capacity,ratio", README_GEARS)
def test_gear_table_from_closed_forms(gear, model, force, capacity, ratio):
    P = hh.preset("paper", gear=gear, gear_model=model)
    f, w, r = _closed_form_figures(P)
    assert (f"{f / 1e6:.3f}", f"{w / 1e3:.1f}", f"{100 * r:.1f}") == (force, capacity, ratio)
    c = characteristics(P, n=20001)
    assert c.force == pytest.approx(f, rel=1e-9)
    assert c.capacity == pytest.approx(w, rel=1e-6)
    assert c.ratio == pytest.approx(r, rel=2e-4)  # measured: trapezoid rule on the corner
    for page in ("README.md", "docs/model.md"):  # both quote the table
        text = (Path(__file__).parents[1] / page).read_text()
        assert f"{force} MN | {capacity} kJ | {ratio} %" in text, page


def test_gear_info_prints_the_closed_form_figures():
    import subprocess
    import sys
    P = hh.preset("paper", gear="mt2")
    f, w, r = _closed_form_figures(P)
    out = subprocess.run([sys.executable, "-m", "heavyhaul", "gear-info", "--gear", "mt2"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    for text in (f"{f / 1e6:.3f}", f"{w / 1e3:.1f}", f"{100 * r:.1f}", "<= 2.27", ">= 50"):
        assert text in out.stdout, text


@pytest.mark.parametrize("travel", ["-1", "0", "nan"])
def test_gear_info_refuses_a_travel_that_is_no_stroke(travel):
    # --travel -1 printed an absorption ratio of -39223591.6 % with exit 0; 0 gave nan
    out = subprocess.run([sys.executable, "-m", "heavyhaul", "gear-info", "--gear", "mt2",
                          "--travel", travel], capture_output=True, text=True)
    assert out.returncode == 2 and out.stderr.startswith("error: --travel must be a finite stroke")

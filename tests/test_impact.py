"""The impact test: energies, loops and the command."""

import subprocess
import sys

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.analysis.impact import impact_test
import laws
from heavyhaul.results import load


def closed_form_impact(P, v_kmh, mu):
    """Maximum travel, peak force and absorption ratio of a quasi-static (g3 = 0) gear hit
    with the relative kinetic energy mu v^2/2: the travel where the closed-form loading
    work of Eq. 8 (solid stop included) equals that energy (tests/laws.py)."""
    from scipy.optimize import brentq
    E = 0.5 * mu * (v_kmh / 3.6) ** 2
    x = brentq(lambda s: laws.branch_work(P, "loading", s) - E, 1e-9, 1.0, xtol=1e-14)
    force = float(laws.bracket(P, "loading", x, 0.0) + laws.solid(P, x))
    ratio = 1 - laws.branch_work(P, "unloading", x) / laws.branch_work(P, "loading", x)
    return x, force, ratio, E


@pytest.mark.parametrize("target", ["barrier", "wagon"])
@pytest.mark.parametrize("model", ["eq8", "eq8_solid", "envelope"])
def test_impact_energy_goes_into_the_gear_and_the_loop_follows_the_characteristic(target, model):
    P = hh.preset("paper", gear="mt2", gear_model=model)
    ds = impact_test(P, [3.0, 9.0], target=target)
    assert list(ds["status"].values) == ["ok", "ok"]
    mu = P["Mv"] if target == "barrier" else P["Mv"] / 2
    # at maximum travel the relative motion has stopped: all its energy is in the gear
    E = 0.5 * mu * (np.array([3.0, 9.0]) / 3.6) ** 2
    np.testing.assert_allclose(ds["energy_in"], E, rtol=1e-12)
    np.testing.assert_allclose(ds["work_loading"], E, rtol=1e-6)  # measured <= 1.2e-7
    assert np.all(ds["peak_change_half_step"] < 1e-4)
    # the rate-independent MT-2 follows its quasi-static loading branch: travel and peak
    # force where the closed-form loading work equals the energy. Measured: travel within
    # 2.3e-5; peak force within 1e-7 for the envelope, and up to 2.1e-3 below it for the
    # Eq. 8 gears, whose smooth blend rounds the top of the loop (|V| < 2 v_eps)
    smooth = model != "envelope"
    for i, v in enumerate((3.0, 9.0)):
        x, force, ratio, _ = closed_form_impact(P, v, mu)
        assert float(ds["max_travel"][i]) == pytest.approx(x, rel=1e-4)
        assert float(ds["peak_force"][i]) == pytest.approx(force, rel=3e-3 if smooth else 1e-6)
        assert (float(ds["peak_force"][i]) <= force * (1 + 1e-6))
        if smooth:  # the loop of Eq. 8 at its travel, solid part included (measured 2e-4)
            assert float(ds["ratio"][i]) == pytest.approx(ratio, abs=5e-4)
        else:  # the corner at the reversal is cut from the envelope's loop
            assert ratio - 0.07 < float(ds["ratio"][i]) < ratio
    x3 = float(ds["max_travel"][0])
    assert x3 < P["buffer.travel"] and not ds["solid"].values[0]
    # 9 km/h brings more than the MT-2's capacity: it goes solid, except without a stop
    assert bool(ds["solid"].values[1]) == (model != "eq8")
    assert float(ds["max_travel"][1]) > P["buffer.travel"]


# The README's impact-test figures (mt2, 100 t into a standing 100 t wagon, default step):
# speed km/h, peak force MN, travel mm (None: not quoted), absorbed %.
README_IMPACTS = [(3, "0.84", "54", None), (5, "1.87", "78", "85"), (7, "6.8", None, "71"),
                  (9, "11.0", None, "55")]


def test_impact_figures_of_the_readme():
    P = hh.preset("paper", gear="mt2")
    ds = impact_test(P, [v for v, *_ in README_IMPACTS], target="wagon", check_step=False)
    for i, (v, force, travel, ratio) in enumerate(README_IMPACTS):
        x, f, r, _ = closed_form_impact(P, v, P["Mv"] / 2)
        # the quoted numbers are the run's, rounded ...
        assert f"{float(ds['peak_force'][i]) / 1e6:.{len(force.split('.')[1])}f}" == force
        assert travel is None or f"{float(ds['max_travel'][i]) * 1e3:.0f}" == travel
        # ... and the run is the closed form (the smooth blend rounds the peak, see above)
        assert float(ds["peak_force"][i]) == pytest.approx(f, rel=3e-3)
        assert float(ds["max_travel"][i]) == pytest.approx(x, rel=1e-4)
        if ratio is not None:
            assert f"{100 * float(ds['ratio'][i]):.0f}" == ratio
            assert float(ds["ratio"][i]) == pytest.approx(r, abs=5e-4)
    assert list(ds["solid"].values) == [False, False, True, True]


def test_impact_test_bad_input():
    with pytest.raises(hh.ParameterError, match="v0"):
        impact_test("paper", [])
    with pytest.raises(hh.ParameterError, match="target"):
        impact_test("paper", [3.0], target="wall")
    with pytest.raises(hh.ParameterError, match="dt"):
        impact_test("paper", [3.0], dt=-1.0)


def test_impact_test_and_gear_info_commands(tmp_path):
    exe = [sys.executable, "-m", "heavyhaul"]
    r = subprocess.run(exe + ["impact-test", "--gear", "mt2", "--v0", "3,5,7,9", "--out",
                              str(tmp_path / "imp.nc")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "E abs kJ" in r.stdout and (tmp_path / "imp.png").stat().st_size > 10_000
    ds = load(tmp_path / "imp.nc")
    assert list(ds["v0"].values) == [3, 5, 7, 9] and ds["v0"].attrs["units"] == "km/h"
    r = subprocess.run(exe + ["gear-info", "--gear", "mt2"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr  # its figures: test_gears.py, from closed forms
    r = subprocess.run(exe + ["impact-test", "--model", "wedge"], capture_output=True, text=True)
    assert r.returncode == 2 and "gear_model" in r.stderr and "Traceback" not in r.stderr


def test_a_user_models_gear_takes_the_same_impact_test():
    # a Model with a wagon on a gear element runs the impact test as the preset does
    from heavyhaul.models import elements as el
    from heavyhaul.models.chain import gear_element
    P = hh.preset("paper", gear="mt2", gear_model="eq8_solid")
    kind, block = gear_element(P)
    k = el.KINDS[kind]
    mdl = hh.Model.build({"car": P["Mv"]}, [("dg", k.name, "car", None, dict(zip(k.fields, block)))],
                         name="one car")
    a = impact_test(P, v0=(5, 9), check_step=False)
    b = impact_test(mdl, v0=(5, 9), check_step=False)
    for var in ("peak_force", "absorbed", "x", "F", "solid"):
        np.testing.assert_array_equal(a[var].values, b[var].values)
    assert b.attrs["preset"] == "one car"
    with pytest.raises(hh.ParameterError, match="draft-gear element"):
        impact_test(mdl, gear="buffer")

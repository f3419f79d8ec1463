"""The impact test: energies, loops and the command."""

import subprocess
import sys

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.analysis.impact import impact_test
from heavyhaul.gears import characteristics
from heavyhaul.results import load


@pytest.mark.parametrize("target", ["barrier", "wagon"])
@pytest.mark.parametrize("model", ["eq8", "eq8_solid", "envelope"])
def test_impact_energy_goes_into_the_gear_and_the_loop_follows_the_characteristic(target, model):
    P = hh.preset("paper", gear="mt2", gear_model=model)
    ds = impact_test(P, [3.0, 9.0], target=target)
    assert list(ds["status"].values) == ["ok", "ok"]
    # at maximum travel the relative motion has stopped: all its energy is in the gear
    np.testing.assert_allclose(ds["work_loading"], ds["energy_in"], rtol=2e-3)
    assert np.all(ds["peak_change_half_step"] < 1e-4)
    # 3 km/h stays inside the travel: the loop is the quasi-static one (rate-independent
    # MT-2), so its ratio is the characteristic's at that stroke
    x3 = float(ds["max_travel"][0])
    assert x3 < P["buffer.travel"] and not ds["solid"].values[0]
    c = characteristics(P, x3)
    assert float(ds["peak_force"][0]) == pytest.approx(c.force, rel=5e-3)
    assert float(ds["ratio"][0]) == pytest.approx(c.ratio, abs=0.02)
    # 9 km/h brings more than the MT-2's capacity: it goes solid, except without a stop
    assert bool(ds["solid"].values[1]) == (model != "eq8")
    assert float(ds["max_travel"][1]) > P["buffer.travel"]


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
    assert r.returncode == 0 and "2.202" in r.stdout and ">= 50" in r.stdout
    r = subprocess.run(exe + ["impact-test", "--model", "wedge"], capture_output=True, text=True)
    assert r.returncode == 2 and "gear_model" in r.stderr and "Traceback" not in r.stderr

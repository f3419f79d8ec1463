"""The presets' chains (heavyhaul.models.chain): where the excitation acts, the two-car
limit."""

import numpy as np
import pytest

import heavyhaul as hh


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

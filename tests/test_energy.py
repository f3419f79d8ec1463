"""Energy balance: work of F_p = kinetic + contact stored + dissipated + gear work.

Every force in the books is evaluated here from its law (``tests/laws.py``), not
read from the code's output columns, so a wrong force law in the code (a dropped
rate factor, a wrong branch, a wrong clip) shows as a gap in the books.
"""

import math

import numpy as np
import pytest
from scipy.integrate import trapezoid

import heavyhaul as hh
import laws


def balance(ds, P, t_from=1.0):
    cos = P["cospsi"]
    sin = math.sqrt(1 - cos**2)
    X1, X2, V1, V2, Y, Yd = (ds[k].values for k in ("X1", "X2", "V1", "V2", "Y", "Ydot"))
    t = ds["t"].values
    # the gear's own force along the whole path (the envelope needs its history) ...
    F1, F2 = laws.gear(P, X1, V1), laws.gear(P, X2, V2)
    # ... and the books from t_from on
    i = np.searchsorted(t, t_from)
    X1, X2, V1, V2, Y, Yd, t, F1, F2 = (a[i:] for a in (X1, X2, V1, V2, Y, Yd, t, F1, F2))
    ke = 0.5 * P["M_L"] * V1**2 + 0.5 * P["M_R"] * V2**2
    pen = np.where(Y >= P["d"], Y - P["d"], np.where(Y <= -P["d"], Y + P["d"], 0.0))
    k_eff = P["Kc"] * (1 + P["mu"] * sin / cos)  # printed friction: the stiff part is conservative
    stored = 0.5 * k_eff * pen**2
    c_eff = P["Cc"] * (cos + P["mu"] * sin)
    damping = c_eff * Yd**2 * (pen != 0)
    drive_power = P["Ft"] * np.sin(P["omega"] * t + P["phi"]) * V2
    W_p = trapezoid(drive_power, t)
    parts = dict(kinetic=ke[-1] - ke[0], stored=stored[-1] - stored[0],
                 contact_dissipated=trapezoid(damping, t),
                 gear=trapezoid(F1 * V1 + F2 * V2, t))
    return W_p, parts


CASES = [dict(), dict(omega=3.0, Ft=4e5), dict(gear="mt2"),
         dict(gear="mt2", gear_model="envelope", Ft=2e6)]


@pytest.fixture(scope="module", params=range(len(CASES)), ids=["printed", "Ft4e5", "mt2",
                                                                "mt2-envelope"])
def run(request):
    P = hh.preset("paper", **CASES[request.param])
    return P, hh.simulate(P, t_end=3.0, dt=5e-6, save_every=1)


def test_energy_balance(run):
    P, ds = run
    W_p, parts = balance(ds, P)
    scale = max(abs(v) for v in [W_p, *parts.values()])
    assert scale > 1e3  # the run does move energy around
    assert parts["gear"] > 0 and parts["contact_dissipated"] > 0
    # measured: 2e-6 to 2e-5 of the scale (the trapezoid rule on 5 us samples)
    assert abs(W_p - sum(parts.values())) < 1e-4 * scale, (W_p, parts)


def test_the_laws_here_are_the_laws_the_code_reports(run):
    # not the balance's evidence (that is the law above), but a direct check that
    # the output columns carry the force laws of the spec
    P, ds = run
    for X, V, col in (("X1", "V1", "F_DGL"), ("X2", "V2", "F_DGR")):
        F = laws.gear(P, ds[X].values, ds[V].values)
        np.testing.assert_allclose(ds[col].values, F, rtol=1e-9, atol=1e-6 * np.abs(F).max())
    np.testing.assert_allclose(ds["F_eq"].values, laws.contact(P, ds["Y"].values,
                                                              ds["Ydot"].values),
                               rtol=1e-9, atol=1e-3)
    # Eq. 9
    np.testing.assert_allclose(ds["a_car"].values, laws.gear(P, ds["X1"].values,
                                                            ds["V1"].values) / (2 * P["Mv"]),
                               rtol=1e-9, atol=1e-12)


def test_printed_friction_stiffens_the_contact_by_mu_tan_psi():
    # README "Notes on the model": mu tan(psi) = 4.3 %, the conservative part of the friction
    P = hh.preset("paper")
    tan = math.sqrt(1 - P["cospsi"] ** 2) / P["cospsi"]
    assert f"{100 * P['mu'] * tan:.1f}" == "4.3"
    Y, Yd = np.array([0.02]), np.array([0.0])
    assert laws.contact(P, Y, Yd)[0] == pytest.approx(P["Kc"] * 0.01 * (1 + P["mu"] * tan))


def test_energy_balance_detects_a_wrong_sign():
    # The same bookkeeping with the drive on the wrong mass must fail: the test can fail.
    P = hh.preset("paper")
    ds = hh.simulate(P, t_end=3.0, dt=5e-6, save_every=1)
    ds["V2"], ds["V1"] = ds["V1"].copy(), ds["V2"].copy()
    W_p, parts = balance(ds, P)
    scale = max(abs(v) for v in [W_p, *parts.values()])
    assert abs(W_p - sum(parts.values())) > 1e-2 * scale

"""Energy balance: work of F_p = kinetic + contact stored + dissipated + gear work."""

import math

import numpy as np
import pytest
from scipy.integrate import trapezoid

import heavyhaul as hh


def balance(ds, P):
    cos = P["cospsi"]
    sin = math.sqrt(1 - cos**2)
    V1, V2, Y, Yd = (ds[k].values for k in ("V1", "V2", "Y", "Ydot"))
    t = ds["t"].values
    ke = 0.5 * P["M_L"] * V1**2 + 0.5 * P["M_R"] * V2**2
    pen = np.where(Y >= P["d"], Y - P["d"], np.where(Y <= -P["d"], Y + P["d"], 0.0))
    k_eff = P["Kc"] * (1 + P["mu"] * sin / cos)  # printed friction: the stiff part is conservative
    stored = 0.5 * k_eff * pen**2
    c_eff = P["Cc"] * (cos + P["mu"] * sin)
    damping = c_eff * Yd**2 * (pen != 0)
    gear_power = ds["F_DGL"].values * V1 + ds["F_DGR"].values * V2
    drive_power = ds["F_p"].values * V2
    W_p = trapezoid(drive_power, t)
    parts = dict(kinetic=ke[-1] - ke[0], stored=stored[-1] - stored[0],
                 contact_dissipated=trapezoid(damping, t), gear=trapezoid(gear_power, t))
    return W_p, parts


@pytest.mark.parametrize("preset_kw", [dict(), dict(omega=3.0, Ft=4e5), dict(gear="mt2"),
                                       dict(gear="mt2", gear_model="envelope", Ft=2e6)])
def test_energy_balance(preset_kw):
    P = hh.preset("paper", **preset_kw)
    ds = hh.simulate(P, t_end=3.0, dt=5e-6, save_every=1, t_save_from=1.0)
    W_p, parts = balance(ds, P)
    scale = max(abs(v) for v in [W_p, *parts.values()])
    assert scale > 1e3  # the run does move energy around
    assert parts["gear"] > 0 and parts["contact_dissipated"] > 0
    assert abs(W_p - sum(parts.values())) < 1e-4 * scale, (W_p, parts)


def test_energy_balance_detects_a_wrong_sign():
    # The same bookkeeping with the drive on the wrong mass must fail: the test can fail.
    P = hh.preset("paper")
    ds = hh.simulate(P, t_end=3.0, dt=5e-6, save_every=1, t_save_from=1.0)
    ds["V2"], ds["V1"] = ds["V1"].copy(), ds["V2"].copy()
    W_p, parts = balance(ds, P)
    scale = max(abs(v) for v in [W_p, *parts.values()])
    assert abs(W_p - sum(parts.values())) > 1e-2 * scale

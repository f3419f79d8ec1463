"""The default step and its checks (heavyhaul.integrate.step)."""

import math

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.integrate.reference import reference


def test_default_step_agrees_with_reference():
    P = hh.preset("paper")
    T = 0.3
    ref = reference(P, np.array([0.0, T]))[-1]
    ds = hh.simulate(P, t_end=T, save_every=10**9)
    assert np.abs(ds.attrs["x_end"] - ref).max() < 8e-6  # m and m/s; measured 2.5e-6


def test_default_step_by_hand():
    # docs/integration.md, The step and heavyhaul.integrate.step: 50 steps per period of the
    # stiffest mode, h*lambda <= 2 for the smooth blend, an integer number of steps per
    # forcing period. By hand for the paper preset at omega = 5.654 rad/s:
    from scipy.optimize import brentq
    from heavyhaul.integrate.step import default_step, scales
    from heavyhaul.models.chain import build_chain
    import laws
    P = hh.preset("paper")
    s = brentq(lambda x: float(laws.bracket(P, "loading", x, 0.0)) - P["Ft"], 1e-6, 1.0,
               xtol=1e-15)  # the stroke where the loading branch carries Ft
    jump = float(laws.bracket(P, "loading", s, 0.0) - laws.bracket(P, "unloading", s, 0.0))
    rate = jump / (2 * P["v_eps"]) / P["M_L"]
    g = {k: P[f"buffer.loading.{k}"] for k in ("F1", "g1", "F4", "xmax", "p")}
    k_gear = (g["F1"] * g["g1"] * math.exp(g["g1"] * s)
              + g["F4"] * g["p"] * (s / g["xmax"]) ** (g["p"] - 1) / g["xmax"])
    cos = P["cospsi"]
    k_c = P["Kc"] / cos * (cos + P["mu"] * math.sqrt(1 - cos**2))
    m = P["M_L"]  # M_L = M_R: the stiffest mode has the couplers in opposition
    w_max = math.sqrt((k_gear + 2 * k_c) / m)
    sc = scales(build_chain(P), P)
    assert sc.stroke == pytest.approx(s, rel=1e-9)
    assert sc.stiff_rate == pytest.approx(rate, rel=1e-9)
    assert sc.mode_period == pytest.approx(2 * math.pi / w_max, rel=1e-9)
    T = 2 * math.pi / P["omega"]
    h = min(2 * math.pi / w_max / 50, 2.0 / rate)
    assert default_step(build_chain(P), P) == pytest.approx(T / math.ceil(T / h), rel=1e-12)
    # the README's numbers (and docs/phenomena.md's stroke)
    assert f"{T / math.ceil(T / h):.3g}" == "3.38e-05"
    assert f"{s:.3g}" == "0.167"
    assert f"{rate * 1e-5:.1f}" == "0.6"  # "h lambda about 0.6 at h = 1e-5"
    assert f"{2 * math.pi / w_max * 1e3:.2g}" == "8.7"  # ms


def test_runs_too_long_or_too_stiff_are_refused_before_they_start():
    with pytest.raises(hh.ParameterError, match="dt gives .* steps"):
        hh.simulate("paper", t_end=10.0, dt=1e-25)
    with pytest.raises(hh.ParameterError, match="dt has no usable default"):
        hh.simulate(hh.preset("paper", **{"buffer.unloading.g1": 400.0}), t_end=1.0)
    ds = hh.simulate("paper", t_end=0.00123456, t_save_from=0.00123456)
    assert ds.sizes["t"] == 1 and ds.attrs["t_last"] == pytest.approx(0.00123456, abs=4e-5)


def test_coarse_step_warns():
    with pytest.warns(hh.CoarseStepWarning, match="stiffest mode") as rec:
        hh.simulate("paper", t_end=0.05, dt=1e-3)
    assert any("beyond RK4's stability" in str(w.message) for w in rec)


def test_blend_rate_at_edge_cases():
    from heavyhaul.integrate.step import blend_rate_at
    from heavyhaul.models.chain import build_chain
    chain = build_chain(hh.preset("paper"))
    assert blend_rate_at(chain, np.empty((0, 4))) == (0.0, 0.0, -1)
    assert blend_rate_at(chain, np.full((3, 4), np.nan)) == (0.0, 0.0, -1)
    sharp = build_chain(hh.preset("paper", branch_switch="sharp"))
    assert blend_rate_at(sharp, np.array([[0.2, -0.1, 0.0, 0.0]])) == (0.0, 0.0, -1)
    rows = np.array([[0.05, 0.0, 0, 0], [np.nan] * 4, [0.1, -0.2, 0, 0], [0.0, 0.1, 0, 0]])
    rate, reach, row = blend_rate_at(chain, rows)  # the NaN row keeps the indices
    assert (reach, row) == (0.2, 2) and rate > blend_rate_at(chain, rows[:2])[0] > 0

"""The SIMD lane path of orbit sweeps against the scalar sweep (heavyhaul.integrate.lanes).

The lanes use their own exp/pow/tanh (a few ulp from libm's) and a tabled forcing,
so chaotic trajectories part after some periods: periodic points must agree to
1e-9, labels must be equal, chaotic exponents within 5 %. One sweep, compiled once
(about 1.5 minutes the first time)."""

import warnings

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.integrate import lanes


@pytest.fixture(scope="module")
def both():
    P = hh.preset("paper", Ft=1e5)  # periodic and chaotic points along omega
    kw = dict(transient=150, record=20, integrator="rk4", steps_per_period=1000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return [hh.orbit_diagram(P, "omega", np.linspace(4, 6, lanes.MIN_POINTS), kernel=k, **kw)
                for k in ("lanes", "scalar")]


def test_lanes_ran(both):
    a, b = both
    # the lane path computes the last bits differently: a fallback to the scalar sweep
    # would give the same bits
    assert not np.array_equal(a["strobe"].values, b["strobe"].values)


def test_labels_equal(both):
    a, b = both
    # a long period (18P against 19P at one point of this sweep) is where the motion is
    # all but aperiodic: labels are compared where both periods are short or none
    short = (a["period"].values <= 8) & (b["period"].values <= 8)
    assert short.sum() >= 12
    assert list(a["label"].values[short]) == list(b["label"].values[short])
    assert "1P" in list(b["label"].values) and "chaotic" in list(b["label"].values)


def test_periodic_points_agree(both):
    a, b = both
    per = b["period"].values > 0
    scale = np.abs(b["strobe"].values[per]).max()
    assert np.abs(a["strobe"].values[per] - b["strobe"].values[per]).max() <= 1e-9 * scale
    assert (a["impacts_per_period"].values[per] == b["impacts_per_period"].values[per]).all()
    np.testing.assert_allclose(a["impact_t"].values[per], b["impact_t"].values[per],
                               atol=1e-9, equal_nan=True)


def test_chaotic_exponents_agree(both):
    a, b = both
    chaos = b["label"].values == "chaotic"
    lam_a, lam_b = a["lyapunov"].values[chaos], b["lyapunov"].values[chaos]
    assert np.all(np.abs(lam_a - lam_b) <= 0.05 * np.abs(lam_b))

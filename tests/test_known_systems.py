"""The labels and the Lyapunov estimators against systems with documented answers."""

import math

import pytest
from numba import njit

from heavyhaul.analysis.orbit import LABEL_CHAOS, classify
from heavyhaul.analysis.lyapunov import lyapunov_spectrum
from heavyhaul.models import elements as el
from heavyhaul.models.chain import Chain, Element

from test_sections import run_point


# Duffing: x'' + 0.3 x' - x + x^3 = gamma cos(1.2 t), x(0) = 1, x'(0) = 0 (Wikipedia,
# "Duffing equation", and Thompson & Stewart: period 1, 2, 4 as gamma grows, a
# period-5 window at 0.37, chaos at 0.50, period 2 again at 0.65).
DELTA, OMEGA = 0.3, 1.2
T = 2 * math.pi / OMEGA
NPER = 400


def duffing(gamma):
    return Chain((1.0,), ("x",), (Element("k", el.SPRING, 0, -1, (-1.0, DELTA, 1.0)),
                                  Element("f", el.HARMONIC, -1, 0, (gamma, OMEGA, math.pi / 2))))


@njit(cache=True)
def duffing_rhs(t, y, args, dy):
    dy[0] = y[1]
    dy[1] = -DELTA * y[1] + y[0] - y[0] ** 3 + args[0] * math.cos(OMEGA * t)


@pytest.mark.parametrize("gamma, expected", [(0.20, 1), (0.28, 2), (0.29, 4), (0.37, 5),
                                             (0.50, LABEL_CHAOS), (0.65, 2)])
def test_duffing_period_doubling_sequence(gamma, expected):
    strobe, *_, res, lam = run_point(duffing(gamma), [1.0, 0.0], T / NPER, NPER, 200, 100,
                                     method="rk4", d0=1e-8)
    assert res[0] == 0
    assert classify(strobe, lam, T, 1e-6, 16, 0.02) == expected
    if expected != LABEL_CHAOS:
        assert lam < 0


def test_chain_exponent_of_chaotic_duffing_equals_the_general_estimator():
    gamma = 0.50
    *_, res, lam = run_point(duffing(gamma), [1.0, 0.0], T / NPER, NPER, 50, 1500,
                             method="rk4", d0=1e-8)
    general = lyapunov_spectrum(duffing_rhs, [1.0, 0.0], args=(gamma,), h=T / NPER,
                                transient=50 * T, record=1500 * T, renorm=T)
    assert general.sum() == pytest.approx(-DELTA, rel=1e-3)  # the divergence of the flow
    assert lam > 0.05
    # two finite-time estimates on different chaotic trajectories: statistical agreement
    assert lam == pytest.approx(general[0], rel=0.15)

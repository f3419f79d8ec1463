"""The branch-free exp, pow and tanh of the lane kernels against ``math``."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

import heavyhaul as hh
from heavyhaul.models import elements as el
from heavyhaul.models.chain import eq8_block
from heavyhaul.models.lanemath import LANE_STRIDE, Lane, vexp, vpow, vpowexp, vtanh


@njit  # not cached: the laws it inlines would not invalidate the test's cache
def _apply(which, x, e):
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        out[i] = vexp(x[i]) if which == 0 else (vpow(x[i], e[i]) if which == 1 else vtanh(x[i]))
    return out


def _ulps(got, ref):
    return np.abs(got - ref) / np.spacing(np.abs(ref))


RNG = np.random.default_rng(7)
CASES = [  # function, arguments, exponents, ulp bound, what the model visits there
    (0, RNG.uniform(-708, 708, 50000), None, 2, "the whole range"),
    (0, RNG.uniform(-30, 30, 50000), None, 2, "g1 s, -g3 |V/vmax|^r"),
    (1, RNG.uniform(0, 2, 50000), RNG.uniform(0.5, 3, 50000), 2, "(s/xmax)^p, |V/vmax|^r"),
    (1, np.exp(RNG.uniform(-40, 5, 50000)), RNG.uniform(0.3, 4, 50000), 2, "small strokes"),
    (2, RNG.uniform(-25, 25, 50000), None, 4, "w/eps, the blend"),
    (2, RNG.uniform(-0.6, 0.6, 50000), None, 4, "near zero rate"),
    (2, 10.0 ** RNG.uniform(-300, -1, 50000), None, 4, "tiny arguments"),
]


@pytest.mark.parametrize("which, x, e, bound, where", CASES, ids=[c[4] for c in CASES])
def test_within_a_few_ulp(which, x, e, bound, where):
    e = np.zeros_like(x) if e is None else e
    ref = (np.exp(x), x**e, np.tanh(x))[which]
    assert _ulps(_apply(which, x, e), ref).max() <= bound


@njit
def _powexp(x, e, y):
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        out[i] = vpowexp(x[i], e[i], y[i])
    return out


@pytest.mark.parametrize("x", [RNG.uniform(0, 2, 50000), np.exp(RNG.uniform(-40, 5, 50000))],
                         ids=["strokes", "small strokes"])
def test_power_times_exponential_within_a_few_ulp(x):
    # the Eq. 8 rate term (s/xmax)^p e^(-g3 |V/vmax|^r) as one exponential, against the
    # same in 80-bit long double
    e, y = RNG.uniform(0.5, 3, x.size), RNG.uniform(-30, 0, x.size)
    L = np.longdouble
    ref = np.exp(e.astype(L) * np.log(x.astype(L)) + y.astype(L)).astype(np.float64)
    assert _ulps(_powexp(x, e, y), ref).max() <= 2
    special = _powexp(np.array([0.0, math.inf, math.nan]), np.full(3, 1.5), np.full(3, -1.0))
    assert special[0] == 0.0 and special[1] == math.inf and math.isnan(special[2])


@settings(max_examples=300, deadline=None)
@given(x=st.floats(-745, 710, allow_nan=False))
def test_exp_anywhere(x):
    got = _apply(0, np.array([x]), np.zeros(1))[0]
    ref = math.exp(x) if x <= 709.782712893384 else math.inf
    assert got == ref or abs(got - ref) <= 2 * np.spacing(ref) or (x < -708.0 and got == 0.0)


def test_special_values():
    nan, inf = math.nan, math.inf
    e = np.array([1.5, 0.0, 1.5, -1.0, 1.5])
    assert list(_apply(1, np.array([0.0, 2.0, inf, 0.0, 1.0]), e)) == [0.0, 1.0, inf, inf, 1.0]
    assert math.isnan(_apply(1, np.array([-1.0]), np.array([1.5]))[0])
    assert math.isnan(_apply(0, np.array([nan]), np.zeros(1))[0])
    assert list(_apply(0, np.array([1000.0, -1000.0]), np.zeros(2))) == [inf, 0.0]
    assert list(_apply(2, np.array([inf, -inf, 0.0]), np.zeros(3))) == [1.0, -1.0, 0.0]
    assert math.isnan(_apply(2, np.array([nan]), np.zeros(1))[0])


@njit  # the gear law read through a lane of a block, and through a plain array
def _gear_both_ways(A, P, X, V, sx, sv):
    lane, scalar = np.empty_like(X), np.empty_like(X)
    for l in range(X.shape[0]):
        lane[l] = el._eq8(Lane(A, l), 0, X[l], V[l], sx[l], sv[l])
        scalar[l] = el._eq8(P[l], 0, X[l], V[l], sx[l], sv[l])
    return lane, scalar


@pytest.mark.parametrize("switch", ["sharp", "smooth"])
def test_the_gear_law_on_a_lane_is_the_scalar_law_within_a_few_ulp(switch):
    # every branch (buff/draft x loading/unloading) at strokes and rates the model
    # visits, in the 16 lanes of one block, each lane with a gear of its own (F4 of
    # both branches scaled) that it reads from its own column
    P = np.tile(np.array(eq8_block(hh.preset("paper", branch_switch=switch))), (LANE_STRIDE, 1))
    for q in (el.Q_LOAD, el.Q_UNLOAD):
        P[:, q + el.B_F4] *= 1.0 + 0.05 * np.arange(LANE_STRIDE)
    A = np.ascontiguousarray(P.T).ravel()  # row i of the block: quantity i of every lane
    X = np.array([0.003, 0.05, 0.12, 0.2] * 4) * np.repeat([1, -1, 1, -1], 4)
    V = np.array([0.01, 0.5, 1.5, 0.2] * 4) * np.repeat([1, -1, -1, 1], 4)
    lane, scalar = _gear_both_ways(A, P, X, V, np.sign(X), np.sign(V))
    assert len(set(np.sign(X * V))) == 2 and np.all(scalar != 0)
    np.testing.assert_allclose(lane, scalar, rtol=1e-13, atol=0)

"""Force laws against values worked out by hand from paper Table 1 and Eqs. 4-8."""

import math

import numpy as np
import pytest

import laws
from numba import njit

import heavyhaul as hh

from heavyhaul.integrate import kernels as K
from heavyhaul.models import elements as el
from heavyhaul.models.lanemath import fexp_rate0
from heavyhaul.models.chain import contact_block, eq8_block, gear_element

VMAX = 7 / 3.6
NO_STATE = np.full(1, np.nan)


def element_force(kind, p, u, w, t):
    """The branch read from the state, then its law (the event method's route)."""
    return K.element_force(kind, p, NO_STATE, u, w, t)


def natural_force(kind, p, u, w, t):
    """The one-pass law (plain RK4 in the core and the generated accelerator)."""
    return K.element_force_natural(kind, p, NO_STATE, u, w, t)


# Every force is checked by both routes into the laws.
ROUTES = pytest.mark.parametrize("force_of", [element_force, natural_force],
                                 ids=["branch-law", "one-pass"])


def bracket_load(s, v):
    # Table 1 loading column, g2 = F3 = 0, g3 = r = 1, vmax = 7 km/h.
    return -3.6e4 + 3.6e4 * math.exp(16.0 * s) + 0.0103 + 1.5e4 * (s / 0.2) ** 1.12 * math.exp(-abs(v) / VMAX)


def bracket_unload(s, v):
    return -2.699e4 + 2.699e4 * math.exp(0.03279 * s) - 0.2033 + 1.2e4 * (s / 0.2) ** 1.45 * math.exp(-abs(v) / VMAX)


def gear(switch="sharp", **kw):
    return np.array(eq8_block(hh.preset("paper", branch_switch=switch, **kw)))


@pytest.mark.parametrize("X,V,expected", [
    (0.05, 0.5, bracket_load(0.05, 0.5)),      # buff, compressing: loading
    (-0.05, -0.5, -bracket_load(0.05, 0.5)),   # draft, extending: loading, odd in X
    (0.05, -0.5, bracket_unload(0.05, 0.5)),   # buff, releasing: unloading
    (-0.05, 0.5, -bracket_unload(0.05, 0.5)),  # draft, releasing: unloading
    (0.12, 0.0, bracket_load(0.12, 0.0)),      # X*V = 0 counts as loading
    (-0.12, 0.0, -bracket_load(0.12, 0.0)),    # on either side
])


@ROUTES
def test_eq8_sharp_table1(force_of, X, V, expected):
    assert force_of(el.EQ8, gear(), X, V, 0.0) == pytest.approx(expected, rel=1e-12)


def test_eq8_values_by_hand():
    # s = 0.05, V = 0.5, by hand: e^0.8 = 2.225541, 0.25^1.12 = 0.211684, e^(-0.5/1.9444) = 0.773278:
    # -36000 + 80119.47 + 0.0103 + 15000 * 0.211684 * 0.773278 = 46574.8
    assert bracket_load(0.05, 0.5) == pytest.approx(46574.8, abs=0.1)
    # 26990 * (e^0.0016395 - 1) = 44.286, 0.25^1.45 = 0.133975: 44.286 - 0.2033 + 1243.20 = 1287.3
    assert bracket_unload(0.05, 0.5) == pytest.approx(1287.3, abs=0.1)


@ROUTES
def test_eq8_smooth_blend_is_the_spec_formula(force_of):
    p = gear("smooth", v_eps=0.02)
    for X, V in [(0.05, 0.01), (0.05, -0.003), (-0.08, 0.004), (-0.08, -0.05)]:
        s, sx = abs(X), math.copysign(1, X)
        w = (1 + math.tanh(sx * V / 0.02)) / 2
        bl, bu = bracket_load(s, V), bracket_unload(s, V)
        assert force_of(el.EQ8, p, X, V, 0.0) == pytest.approx(sx * (bu + (bl - bu) * w), rel=1e-12)


# a gear of its own with both brackets' second exponential (both presets' g2 is 0, where
# the laws skip the call: lanemath.fexp_rate0)
G2 = {"buffer.loading.F2": 2e3, "buffer.loading.g2": 5.0,
      "buffer.unloading.F2": -1e3, "buffer.unloading.g2": -3.0}


@ROUTES
@pytest.mark.parametrize("switch", ["sharp", "smooth"])
def test_a_nonzero_second_exponential_is_read(force_of, switch):
    P = hh.preset("paper", branch_switch=switch, **G2)
    for X, V in [(0.05, 0.5), (0.05, -0.5), (-0.08, 0.004), (-0.12, -0.3)]:
        assert force_of(el.EQ8, gear(switch, **G2), X, V, 0.0) == pytest.approx(
            float(laws.eq8(P, X, V)), rel=1e-12)


def test_a_nonzero_second_exponential_bounds_the_envelope():
    P = hh.preset("paper", gear_model="envelope", **G2)
    p = np.array(gear_element(P)[1])
    for u, w in [(0.05, 0.5), (-0.07, 0.2)]:
        lo, hi = laws.envelope_bounds(P, u, w)
        assert el.envelope_bounds(p, 0, u, w) == pytest.approx((float(lo), float(hi)), rel=1e-12)


def contact(**kw):
    return np.array(contact_block(hh.preset("paper", **kw)))


COS = 0.9775
SIN = math.sqrt(1 - COS**2)


@pytest.mark.parametrize("Y,Yd,N", [
    (0.005, 0.3, 0.0),                               # free slack
    (-0.0099, -2.0, 0.0),
    (0.015, 0.2, 1e8 * 0.005 / COS + 2e4 * 0.2),     # buff contact
    (-0.015, -0.2, 1e8 * -0.005 / COS - 2e4 * 0.2),  # draft contact
])


@ROUTES
def test_contact_three_zones(force_of, Y, Yd, N):
    assert force_of(el.CONTACT, contact(), Y, Yd, 0.0) == pytest.approx(
        COS * N + 0.2 * SIN * N, rel=1e-12, abs=1e-9)


@ROUTES
def test_contact_no_adhesion_clips_pull(force_of):
    sticky = force_of(el.CONTACT, contact(), 0.011, -10.0, 0.0)
    assert sticky < 0  # printed law pulls at separation
    assert force_of(el.CONTACT, contact(no_adhesion=True), 0.011, -10.0, 0.0) == 0.0
    assert force_of(el.CONTACT, contact(no_adhesion=True), -0.011, 10.0, 0.0) == 0.0
    push = force_of(el.CONTACT, contact(no_adhesion=True), 0.011, -1.0, 0.0)
    assert push == pytest.approx(force_of(el.CONTACT, contact(), 0.011, -1.0, 0.0))


@ROUTES
def test_contact_coulomb_opposes_sliding(force_of):
    p = contact(friction="coulomb", friction_eps=1e-3)
    N = 1e8 * 0.005 / COS + 2e4 * 0.5
    F = force_of(el.CONTACT, p, 0.015, 0.5, 0.0)
    assert F == pytest.approx(COS * N + 0.2 * SIN * abs(N) * math.tanh(0.5 / 1e-3), rel=1e-12)
    N2 = 1e8 * 0.005 / COS - 2e4 * 0.5
    F2 = force_of(el.CONTACT, p, 0.015, -0.5, 0.0)
    assert F2 == pytest.approx(COS * N2 - 0.2 * SIN * abs(N2) * math.tanh(0.5 / 1e-3), rel=1e-12)


@ROUTES
def test_harmonic_and_spring(force_of):
    assert force_of(el.HARMONIC, np.array([5e5, 5.0, 0.3]), 0.0, 0.0, 0.7) == pytest.approx(
        5e5 * math.sin(5.0 * 0.7 + 0.3))
    assert force_of(el.SPRING, np.array([2.0, 3.0, 0.0]), 0.5, -1.0, 0.0) == pytest.approx(-2.0)
    # cubic (Duffing) term: k u + k3 u^3 + c w
    assert force_of(el.SPRING, np.array([-1.0, 0.3, 1.0]), 0.5, -1.0, 0.0) == pytest.approx(
        -0.5 + 0.125 - 0.3)


from hypothesis import example, given, settings, strategies as st  # noqa: E402

_X = st.floats(-0.3, 0.3, allow_nan=False)
_V = st.floats(-5.0, 5.0, allow_nan=False)


@ROUTES
@settings(max_examples=200, deadline=None)
@given(X=_X, V=_V, switch=st.sampled_from(["sharp", "smooth"]))
def test_gear_is_odd_in_the_state(force_of, X, V, switch):
    # A draft gear is compressed in buff and in draft alike: F(-X, -V) = -F(X, V).
    p = gear(switch)
    if X == 0.0:
        return  # at X = 0 the sign convention sgn(0) = +1 is one-sided by definition
    assert force_of(el.EQ8, p, -X, -V, 0.0) == pytest.approx(
        -force_of(el.EQ8, p, X, V, 0.0), rel=1e-12, abs=1e-9)


@ROUTES
@settings(max_examples=200, deadline=None)
@given(Y=st.floats(-0.05, 0.05, allow_nan=False), Yd=_V,
       kw=st.sampled_from([{}, {"no_adhesion": True}, {"friction": "coulomb"}]))
def test_contact_is_odd_and_zero_in_the_slack(force_of, Y, Yd, kw):
    p = contact(**kw)
    F = force_of(el.CONTACT, p, Y, Yd, 0.0)
    if abs(Y) < 0.010:
        assert F == 0.0
    if abs(Y) != 0.010:
        assert force_of(el.CONTACT, p, -Y, -Yd, 0.0) == pytest.approx(-F, rel=1e-12, abs=1e-9)


def _spow_by_pow(x, e):
    return x**e if x >= 0.0 else -((-x) ** e)  # _spow without its shortcut


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-1e3, 1e3, allow_nan=False), e=st.sampled_from([1.0, 1.12, 1.45]))
@example(x=-0.0, e=1.0)
@example(x=0.0, e=1.0)
@example(x=-0.0, e=1.12)
def test_power_of_one_shortcut_is_exact(x, e):
    # _spow skips the pow call for e = 1 (the paper's rate exponent): the result must be
    # the library's, bit for bit (the sign of zero included), so that the shortcut
    # changes no trajectory.
    got, ref = np.float64(el._spow(np.zeros(1), x, e)), np.float64(_spow_by_pow(x, e))
    assert got.tobytes() == ref.tobytes()


@settings(max_examples=200, deadline=None)
@given(s=st.floats(0.0, 1e3, allow_nan=False))
@example(s=0.0)
def test_the_skipped_exponential_is_the_librarys_one(s):
    # e^(0 s) skipped (g = 0) is 1, the library's value for every finite s, to the bit
    assert _rate0(0.0, s) == math.exp(0.0 * s) == 1.0
    assert _rate0(0.7, s) == math.exp(0.7 * s)


@njit
def _rate0(g, s):
    return fexp_rate0(NO_STATE, g, s)

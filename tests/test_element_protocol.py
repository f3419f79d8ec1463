"""Every element kind against its own declaration (``elements.KINDS``).

One conformance suite for each kind and each of its parameter variants:

* its partial derivatives (``elements.partials``) against central finite
  differences of its force, on every branch, inside it and beyond each of its
  switching surfaces (where the branch is continued smoothly);
* its switching functions: consistent with the branch the state is on, zero on
  the surface found by bisection, and the branch entered past it the one
  ``transition`` names;
* its energy books: ``int F w dt = stored(end) - stored(start) + int dissipation dt``
  along a path that crosses its switches;
* its internal state surviving a save and restart bit for bit.

A new kind is covered by adding its variants to ``VARIANTS``.
"""

import math

import numpy as np
import pytest
from scipy.integrate import trapezoid

import heavyhaul as hh
from heavyhaul.integrate import kernels as K
from heavyhaul.models import elements as el
from heavyhaul.models.chain import contact_block, eq8_block, gear_element

NO_STATE = np.full(el.MAX_STATE, np.nan)


def _gear(**kw):
    P = hh.preset("paper", **kw)
    return gear_element(P)[1]


VARIANTS = {  # id: (kind, block, elongation scale (m), rate scale (m/s))
    "spring": (el.SPRING, (2e6, 3e3, 0.0), 0.05, 1.0),
    "duffing": (el.SPRING, (-1.0, 0.3, 1.0), 1.0, 1.0),
    "contact-printed": (el.CONTACT, contact_block(hh.preset("paper")), 0.02, 0.5),
    "contact-no-adhesion": (el.CONTACT, contact_block(hh.preset("paper", no_adhesion=True)),
                            0.02, 0.5),
    "contact-coulomb": (el.CONTACT, contact_block(hh.preset("paper", friction="coulomb",
                                                            friction_eps=0.05)), 0.02, 0.5),
    "eq8-sharp": (el.EQ8, eq8_block(hh.preset("paper")), 0.08, 0.5),
    "eq8-smooth": (el.EQ8, eq8_block(hh.preset("paper", branch_switch="smooth", v_eps=0.05)),
                   0.08, 0.5),
    "mt2-solid": (el.EQ8, _gear(gear="mt2", gear_model="eq8_solid", branch_switch="smooth"),
                  0.12, 0.5),
    "envelope": (el.ENVELOPE, _gear(gear="mt2", gear_model="envelope"), 0.08, 0.5),
    "envelope-located": (el.ENVELOPE_LOCATED, _gear(gear="mt2", gear_model="envelope_located"),
                         0.08, 0.5),
    "harmonic": (el.HARMONIC, (5e5, 5.0, 0.3), 0.05, 0.5),
}
KIND_IDS = pytest.mark.parametrize("vid", list(VARIANTS))


def test_every_kind_has_a_variant():
    assert {VARIANTS[v][0] for v in VARIANTS} == {k.code for k in el.KINDS}


def _points(vid, n=40, seed=0):
    kind, block, us, ws = VARIANTS[vid]
    rng = np.random.default_rng(seed)
    u = rng.uniform(-2 * us, 2 * us, n)
    w = rng.uniform(-2 * ws, 2 * ws, n)
    return kind, np.array(block, dtype=float), u, w


def _state(kind, p, u, w, rng):
    """A state of the element near (u, w): for the envelope, a force between or just
    beyond its envelopes, so both the locked and the clipped branches are met."""
    s = NO_STATE.copy()
    if kind in (el.ENVELOPE, el.ENVELOPE_LOCATED):
        lo, hi = el.envelope_bounds(p, 0, u, w)
        s[el.ES_U] = u + rng.uniform(-1e-3, 1e-3)
        f = lo + rng.uniform(-0.2, 1.2) * (hi - lo)
        s[el.ES_F] = f - p[el.E_KLOCK] * (u - s[el.ES_U])
    return s


def _modes(kind, p, u, w):
    """Every branch of the kind (the contact's five, the gear's four, the located
    envelope's three, else 0)."""
    if kind == el.CONTACT:
        return range(5)
    if kind == el.EQ8:
        return range(4)
    if kind == el.ENVELOPE_LOCATED:
        return range(3)
    return [0]


def _f(kind, p, s, u, w, mode):
    return el.force(kind, p, 0, s, 0, u, w, 0.7, mode)


def _smooth_here(kind, p, s, u, w, mode, hu, hw):
    """False where a central difference straddles a kink of the branch's own law (the
    envelope's clip, |w| at w = 0, the Coulomb sign at N = 0): nothing to compare."""
    if abs(w) < 2 * hw or abs(u) < 2 * hu:
        return False
    if kind == el.CONTACT and p[el.C_FMODE] != 0.0:
        n = p[el.C_KN] * (u - p[el.C_D] if mode in (1, 3) else u + p[el.C_D]) + p[el.C_CC] * w
        if abs(n) < p[el.C_KN] * 10 * hu + p[el.C_CC] * 10 * hw:
            return False
    if kind == el.ENVELOPE:
        lo, hi = el.envelope_bounds(p, 0, u, w)
        f = s[el.ES_F] + p[el.E_KLOCK] * (u - s[el.ES_U])
        margin = 1e-3 * (hi - lo)
        if min(abs(f - lo), abs(f - hi)) < margin:
            return False
    return True


@KIND_IDS
def test_partials_match_central_differences(vid):
    kind, p, us, ws = _points(vid, n=60)
    rng = np.random.default_rng(1)
    d = np.empty(2 + el.MAX_STATE)
    checked = 0
    for u, w in zip(us, ws):
        s = _state(kind, p, u, w, rng)
        for mode in _modes(kind, p, u, w):
            hu, hw = 1e-7 * VARIANTS[vid][2], 1e-7 * VARIANTS[vid][3]
            if not _smooth_here(kind, p, s, u, w, mode, hu, hw):
                continue
            el.partials(kind, p, 0, s, 0, u, w, 0.7, mode, d)
            fd_u = (_f(kind, p, s, u + hu, w, mode) - _f(kind, p, s, u - hu, w, mode)) / (2 * hu)
            fd_w = (_f(kind, p, s, u, w + hw, mode) - _f(kind, p, s, u, w - hw, mode)) / (2 * hw)
            F = abs(_f(kind, p, s, u, w, mode))
            for got, fd, h in ((d[0], fd_u, hu), (d[1], fd_w, hw)):
                # central differences: rounding of F over h sets the floor
                assert got == pytest.approx(fd, rel=1e-6, abs=1e-9 * F / h + 1e-9), \
                    (vid, mode, u, w, got, fd)
            for i in range(len(el.KINDS[kind].state)):
                h = 1e-7 * (1.0 / p[el.E_KLOCK] if i == el.ES_U else 1.0) * max(abs(s[i]), 1e3)
                sp, sm = s.copy(), s.copy()
                sp[i] += h
                sm[i] -= h
                fd = (_f(kind, p, sp, u, w, mode) - _f(kind, p, sm, u, w, mode)) / (2 * h)
                assert d[2 + i] == pytest.approx(fd, rel=1e-6, abs=1e-9 * F / h + 1e-9)
            checked += 1
    assert checked > 20  # the sample met the branches, not only kinks


def _g(kind, p, s, u, w, mode, k):
    """Switching function k of ``mode`` at (u, w), state s, the rate's derivative 0."""
    return el.switching_state(kind, p, 0, s, 0, u, w, 0.0, mode, k)


def _bisect_surface(kind, p, s, mode, k, a, b):
    """(u, w) on the segment a -> b where switching function k of ``mode`` is zero."""
    g = lambda x: _g(kind, p, s, x[0], x[1], mode, k)  # noqa: E731
    lo, hi = np.array(a, float), np.array(b, float)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if g(mid) * g(lo) > 0:
            lo = mid
        else:
            hi = mid
    return lo, hi


@KIND_IDS
def test_switching_functions_agree_with_branches_and_transitions(vid):
    """Along segments in (u, w), at one element state (the located envelope's anchor, at
    the segment's start): the surfaces of the natural branch, and the one entered past
    them. The located envelope's exit from an envelope resets its anchor, so only its
    locked branch's surfaces (into the envelopes) are followed here; the exits are
    tested along trajectories (tests/test_located_envelope.py)."""
    kind, p, us, ws = _points(vid, n=200, seed=2)
    nk = el.KINDS[kind].switches
    rng = np.random.default_rng(3)
    if nk == 0:
        for u, w in zip(us, ws):
            s = _state(kind, p, u, w, rng)
            assert math.isnan(_g(kind, p, s, u, w, 0, 0))
            assert el.natural_mode(kind, p, 0, s, 0, u, w) == 0
        return
    crossings = 0
    for j in range(len(us) - 1):
        a, b = (us[j], ws[j]), (us[j + 1], ws[j + 1])
        s = _state(kind, p, *a, rng)
        m = el.natural_mode(kind, p, 0, s, 0, *a)
        if kind == el.ENVELOPE_LOCATED and m != el.LOCK:
            continue
        for k in range(nk):
            ga = _g(kind, p, s, *a, m, k)
            if math.isnan(ga):
                continue
            # the state is on the inside of every surface of its own branch
            assert ga * el.inside(kind, m, k) >= 0, (vid, a, m, k, ga)
            gb = _g(kind, p, s, *b, m, k)
            if ga * gb >= 0:
                continue
            lo, hi = _bisect_surface(kind, p, s, m, k, a, b)
            hi = hi + 1e-9 * (np.array(b) - np.array(a))  # strictly past (surfaces are closed)
            scale = abs(ga) + abs(gb)
            assert abs(_g(kind, p, s, *lo, m, k)) < 1e-12 * scale
            # just past the surface, and inside every other surface of m: the new branch
            others = [q for q in range(nk) if q != k and not math.isnan(
                _g(kind, p, s, *hi, m, q))]
            if any(_g(kind, p, s, *hi, m, q) * el.inside(kind, m, q) <= 0 for q in others):
                continue
            # the branch entered; where that one is itself left at once (entering the buff
            # contact with a pulling rate clips it), follow on
            m2 = el.transition(kind, m, k)
            for _ in range(3):
                out = [q for q in range(nk)
                       if _g(kind, p, s, *hi, m2, q) * el.inside(kind, m2, q) < 0]
                if not out or kind == el.ENVELOPE_LOCATED:
                    break
                m2 = el.transition(kind, m2, out[0])
            assert el.natural_mode(kind, p, 0, s, 0, *hi) == m2, (vid, m, k, hi)
            crossings += 1
    assert crossings >= 5


@KIND_IDS
def test_energy_books_close_along_a_path(vid):
    kind, p, _, _ = _points(vid)
    us, ws = VARIANTS[vid][2], VARIANTS[vid][3]
    om = 2 * ws / us  # a path that reaches about 1.5 us and 3 ws: every branch
    t = np.linspace(0.0, 2.75 * 2 * math.pi / om, 400_001)  # ends deep in a branch
    u = 1.5 * us * np.sin(om * t) + 0.2 * us * np.sin(2.3 * om * t)
    w = 1.5 * us * om * np.cos(om * t) + 0.46 * us * om * np.cos(2.3 * om * t)
    F, D = np.empty_like(t), np.empty_like(t)
    s = NO_STATE.copy()
    for i in range(t.size):
        el.init_state(kind, p, 0, s, 0, u[i], w[i])
        mode = el.natural_mode(kind, p, 0, s, 0, u[i], w[i])
        F[i] = el.force(kind, p, 0, s, 0, u[i], w[i], t[i], mode)
        D[i] = el.dissipation(kind, p, 0, s, 0, u[i], w[i], t[i], mode)
        el.commit_state(kind, p, 0, s, 0, u[i], w[i])
    work = trapezoid(F * w, t)
    stored = el.stored_energy(kind, p, 0, u[-1]) - el.stored_energy(kind, p, 0, u[0])
    scale = trapezoid(np.abs(F * w), t)
    assert scale > 0 or kind == el.HARMONIC
    assert work == pytest.approx(stored + trapezoid(D, t), abs=1e-6 * scale + 1e-12)
    if kind in (el.SPRING, el.CONTACT):  # a passive element only takes energy out
        assert D.min() >= -1e-9 * np.abs(D).max()


def test_state_survives_save_and_restart_bit_for_bit():
    # The envelope gear's force state, saved with a row and fed back, continues the run
    # exactly as if it had not stopped (rk4 and rk4_event).
    P = hh.preset("paper", gear="mt2", gear_model="envelope", Ft=2e6)
    from heavyhaul.models.chain import build_chain
    pk = build_chain(P).pack()
    n, ns = 2 * len(pk.minv), pk.n_state
    y0 = np.zeros(n)
    for method in (K.RK4, K.RK4_EVENT):
        whole = np.empty((2, n + ns))
        ylast = np.empty(n)
        stat = np.zeros(K.STAT_SIZE, dtype=np.int64)
        K.integrate(y0.copy(), pk.state0(), K.plan(0, 2e-5, 0, 2, 20_000, 0, method, 1.0),
                    pk.kernel(), whole, ylast, stat)
        assert stat[K.S_STATUS] == K.OK
        half = np.empty((2, n + ns))
        K.integrate(y0.copy(), pk.state0(), K.plan(0, 2e-5, 0, 2, 10_000, 0, method, 1.0),
                    pk.kernel(), half, ylast, stat)
        row = half[-1].copy()  # the saved row: y, then the element state
        assert np.all(np.isfinite(row[n:]))
        rest = np.empty((1, n + ns))
        K.integrate(row[:n].copy(), row[n:].copy(),
                    K.plan(10_000, 2e-5, 10_000, 1, 1, 0, method, 1.0),
                    pk.kernel(), rest, ylast, stat)
        assert rest[0].tobytes() == whole[1].tobytes(), method


def test_a_new_kind_is_one_declaration():
    # the dispatchers and the rhs loops are written from the registry: a kind declared
    # with its laws appears in each function it declares, and the others take defaults
    from heavyhaul.models import _generate as G
    probe = el.Kind(len(el.KINDS), "probe", ("a",), switches=1,
                    laws=dict(force="probe_force(p, o, u, w, mode)",
                              force_natural="probe_natural(p, o, u, w)",
                              natural_mode="probe_mode(u)",
                              switching="probe_switching(u, k)"))
    old = el.KINDS
    try:
        el.KINDS = old + (probe,)
        src = G.source()
    finally:
        el.KINDS = old
    for fn in ("force", "force_natural", "natural_mode", "switching"):
        body = src.split(f"def {fn}(")[1].split("\n\n\n")[0]
        assert "if kind == PROBE:" in body or "return probe_" in body, fn
    for fn in ("transition", "inside", "stored_energy", "partials"):
        assert "PROBE" not in src.split(f"def {fn}(")[1].split("\n\n\n")[0], fn
    loops = src.split("def element_forces(")[1]
    assert "ch.kstart[PROBE]" in loops and "probe_force(p, o, u, w, modes[e])" in loops
    assert "probe_natural" in src.split("from .elements import (")[1].split(")")[0]
    # and the file in the package is the registry's
    assert G.TARGET.read_text() == G.source()

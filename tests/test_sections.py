"""Sections, Lyapunov exponents and labels against known answers."""

import math

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.analysis.orbit import classify, find_period, label_text, orbit_diagram
from heavyhaul.integrate import kernels as K
from heavyhaul.integrate import sections as S
from heavyhaul.integrate.codegen import plain_sweep
from heavyhaul.integrate.reference import reference
from heavyhaul.models import elements as el
from heavyhaul.models.chain import Chain, Element

from conftest import PATHS, generated_only_for_rk4


def run_point(chain, y0, h, n_per, n_trans, n_rec, method="rk4_event", d0=0.0, contact_e=-1,
              cap=64, path="generic"):
    """One orbit point through the core's section kernel or the generated sweep of one row."""
    generated_only_for_rk4(method, path)
    pk = chain.pack()
    m = 2 * chain.n
    strobe = np.full((1, n_rec, m), np.nan)
    rt, ry, rs = np.full((1, cap), np.nan), np.full((1, cap, m), np.nan), np.zeros((1, cap))
    res = np.zeros((1, S.RES_SIZE), dtype=np.int64)
    lam, yend = np.full((1, 1), np.nan), np.empty((1, m + pk.n_state))
    outs = (strobe, rt, ry, rs, res, lam, yend)
    y = np.concatenate([np.asarray(y0, float), pk.state0()])[None]
    op = S.orbit(h, n_per, 0, n_trans, n_rec, K.METHODS[method], 10.0, d0, contact_e)
    if path == "generic":
        S.orbit_point(y[0], op, pk.kernel(), S.Sections(*(o[0] for o in outs)))
    else:  # the generated sweep of one row: the same arguments as the core's sweep
        pts = S.Points(y, np.array([h]), np.array([n_per]), np.array([0]), pk.minv[None],
                       pk.p[None])
        plain_sweep(pk)(pts, op, pk.kernel(), S.Sections(*outs))
    n = res[0, S.P_NIMP]
    return strobe[0], rt[0, :n], ry[0, :n], rs[0, :n], res[0], lam[0, 0]


OMEGA = 7.0
FORCED = Chain((2.0,), ("m",), (Element("k", el.SPRING, 0, -1, (200.0, 4.0, 0.0)),
                                Element("f", el.HARMONIC, -1, 0, (3.0, OMEGA, 0.0))))


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("method", ["rk4", "rk4_event"])
def test_linear_forced_oscillator_is_1P_with_its_decay_rate(method, path):
    T = 2 * math.pi / OMEGA
    strobe, *_, res, lam = run_point(FORCED, [0.1, 0.0], T / 400, 400, 40, 300, method, d0=1e-8,
                                     path=path)
    assert res[S.P_STATUS] == 0
    assert find_period(strobe, 1e-6, 8) == 1
    # the 1P orbit is the forced response X sin(omega t + phase) with
    # X = Ft / sqrt((k - m omega^2)^2 + (c omega)^2)
    amp = 3.0 / math.hypot(200.0 - 2.0 * OMEGA**2, 4.0 * OMEGA)
    assert math.hypot(strobe[-1, 0], strobe[-1, 1] / OMEGA) == pytest.approx(amp, rel=1e-6)
    # exponents of x'' + (c/m) x' + (k/m) x = f(t): real part -c/(2m) (underdamped);
    # measured within 8.3e-4 of it (a finite record: the separation rotates, and its
    # Euclidean norm is not the eigen-norm)
    assert lam == pytest.approx(-4.0 / (2 * 2.0), rel=2e-3)


GOLDEN = (1 + math.sqrt(5)) / 2


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("method", ["rk4", "rk4_event"])
def test_an_undamped_oscillator_at_an_irrational_frequency_ratio_is_quasi_periodic(method, path):
    # x'' + x = f sin(omega t), 1/omega the golden ratio: the free oscillation never locks
    # to the forcing, the strobe points fill an ellipse, and every exponent is 0 (w0 = 1
    # makes the flow a pure rotation in (x, v), so even a finite record measures 0)
    omega = 1 / GOLDEN
    ch = Chain((1.0,), ("m",), (Element("k", el.SPRING, 0, -1, (1.0, 0.0, 0.0)),
                                Element("f", el.HARMONIC, -1, 0, (0.3, omega, 0.0))))
    T = 2 * math.pi / omega
    strobe, *_, res, lam = run_point(ch, [0.1, 0.0], T / 400, 400, 0, 100, method, d0=1e-8,
                                     path=path)
    assert find_period(strobe, 1e-6, 32) == 0
    assert abs(lam) < 1e-6
    assert label_text(classify(strobe, lam, T, 1e-6, 32, 0.02)) == "quasi-periodic"


@pytest.mark.parametrize("path", PATHS)
def test_a_transient_that_has_not_decayed_is_unresolved(path):
    # the damped oscillator of FORCED after 3 periods: the free part still decays at -1 1/s
    # (lambda T = -0.9), so no period shows yet and the label says so
    T = 2 * math.pi / OMEGA
    strobe, *_, res, lam = run_point(FORCED, [0.1, 0.0], T / 400, 400, 3, 20, d0=1e-8, path=path)
    assert lam == pytest.approx(-1.0, rel=1e-2)  # measured 3.4e-3 off over 20 periods
    assert label_text(classify(strobe, lam, T, 1e-6, 8, 0.02)) == "unresolved"
    # and with the transient gone (40 periods: e^-36) it is the 1P it converges to
    strobe, *_, lam = run_point(FORCED, [0.1, 0.0], T / 400, 400, 40, 20, d0=1e-8, path=path)
    assert label_text(classify(strobe, lam, T, 1e-6, 8, 0.02)) == "1P"


@pytest.mark.parametrize("path", PATHS)
def test_lyapunov_of_two_dof_linear_chain_is_its_slowest_rate(path):
    ch = Chain((1.0, 3.0), ("a", "b"),
               (Element("s0", el.SPRING, 0, -1, (50.0, 0.3, 0.0)),
                Element("s1", el.SPRING, 0, 1, (20.0, 0.1, 0.0)),
                Element("s2", el.SPRING, 1, -1, (30.0, 0.9, 0.0)),
                Element("f", el.HARMONIC, -1, 1, (1.0, 3.0, 0.0))))
    M = np.diag([1.0, 3.0])
    Kmat = np.array([[70.0, -20.0], [-20.0, 50.0]])
    C = np.array([[0.4, -0.1], [-0.1, 1.0]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, Kmat), -np.linalg.solve(M, C)]])
    expected = np.linalg.eigvals(A).real.max()
    T = 2 * math.pi / 3.0
    *_, res, lam = run_point(ch, [0.1, 0.0, 0.0, 0.2], T / 500, 500, 30, 300, d0=1e-8, path=path)
    assert lam == pytest.approx(expected, rel=5e-3)


@pytest.mark.parametrize("method", ["rk4", "rk4_event"])
def test_impact_points_lie_on_their_surface(method):
    P = hh.preset("paper", omega=5.0)
    ds = orbit_diagram(P, "omega", [5.0], transient=2, record=3, integrator=method,
                       lyapunov=False)
    side = ds["impact_side"].values[0]
    Y = ds["impact_Y"].values[0]
    Yd = ds["impact_Ydot"].values[0]
    hit = side != 0
    assert hit.sum() >= 6
    d = P["d"]
    # rk4_event ends a split step on the surface; rk4 interpolates to it (true by
    # construction there: test_impact_section_matches_the_reference checks rk4's points)
    assert np.abs(Y[hit] - side[hit] * d).max() <= 1e-9 * d
    assert (Yd[hit] * side[hit] > 0).all()
    phase = ds["impact_phase"].values[0][hit]
    assert ((0 <= phase) & (phase < 2 * math.pi)).all()
    np.testing.assert_allclose(phase, np.mod(ds["impact_t"].values[0][hit] * 5.0, 2 * math.pi))


@pytest.fixture(scope="module")
def reference_impacts():
    """Contact entries of the first forcing period by DOP853 with events (v_eps = 0.1)."""
    P = hh.preset("paper", omega=5.0, v_eps=0.1)
    T = 2 * math.pi / 5.0
    log = []
    reference(P, np.array([0.0, T]), log=log)
    hits = [(t, y, 1.0 if new == el.BUFF else -1.0) for t, name, old, new, y in log
            if name == "contact" and old == el.FREE]
    return P, T, hits


# The first 6 entries (the strong impacts of the start transient; later ones graze and
# amplify the trajectory's error), measured at 80000 steps per period (h = 1.6e-5 s):
# rk4 times within 5.7e-6 s and states within 1.4e-3 of their scale (first order across
# the switches); rk4_event within 4.8e-10 s and 3.6e-7.
IMPACT_TOL = {"rk4": (1.5e-5, 3e-3), "rk4_event": (1.5e-9, 1e-6)}


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("method", ["rk4", "rk4_event"])
def test_impact_section_matches_the_reference(method, path, reference_impacts):
    from heavyhaul.models.chain import build_chain
    P, T, hits = reference_impacts
    chain = build_chain(P)
    n = 80000
    _, rt, ry, rs, res, _ = run_point(chain, P.preset.x0, T / n, n, 0, 1, method,
                                      contact_e=chain.index("contact"), path=path)
    assert res[S.P_LOST] == 0 and len(rt) == len(hits) >= 6
    ref_t = np.array([h[0] for h in hits])
    ref_y = np.array([h[1] for h in hits])
    scale = np.abs(ref_y).max(axis=0)
    err_t = np.abs(rt - ref_t)[:6].max()
    err_y = (np.abs(ry - ref_y) / scale)[:6].max()
    tol_t, tol_y = IMPACT_TOL[method]
    assert err_t < tol_t and err_y < tol_y, (err_t, err_y)
    np.testing.assert_array_equal(rs, [h[2] for h in hits])


# A contact of zero stiffness between two forced linear oscillators: the crossings of
# |Y| = d are recorded but the flow is linear and smooth, so plain RK4 is fourth order,
# the exact solution (expm of the system with the forcing as a rotation) gives the true
# crossings, and an error in locating them inside the step is not hidden by the first-order
# error of a real switch.
W_GHOST = 3.0
GHOST = Chain((1.0, 1.5), ("a", "b"), (
    Element("s0", el.SPRING, 0, -1, (40.0, 0.1, 0.0)),
    Element("contact", el.CONTACT, 0, 1, (0.0, 0.0, 0.05, 1.0, 0.0, 0.0, 0.0, 1e-3)),
    Element("s1", el.SPRING, 1, -1, (90.0, 0.2, 0.0)),
    Element("f", el.HARMONIC, -1, 1, (6.0, W_GHOST, 0.0))))
GHOST_Y0 = np.array([0.1, -0.05, 0.0, 0.3])


def _ghost_exact(t):
    from scipy.linalg import expm
    A = np.zeros((6, 6))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 0], A[2, 2] = -40.0, -0.1
    A[3, 1], A[3, 3], A[3, 4] = -90.0 / 1.5, -0.2 / 1.5, 6.0 / 1.5
    A[4, 5], A[5, 4] = W_GHOST, -W_GHOST  # (sin, cos) of the forcing
    return (expm(A * t) @ np.r_[GHOST_Y0, 0.0, 1.0])[:4]


@pytest.fixture(scope="module")
def ghost_crossings():
    from scipy.optimize import brentq
    T = 2 * math.pi / W_GHOST
    ts = np.linspace(0, 3 * T, 6001)
    Y = np.array([(lambda y: y[0] - y[1])(_ghost_exact(t)) for t in ts])
    hits = []
    for side in (1.0, -1.0):
        g = side * Y - 0.05
        for i in np.nonzero((g[:-1] < 0) & (g[1:] >= 0))[0]:
            tc = brentq(lambda t: side * (lambda y: y[0] - y[1])(_ghost_exact(t)) - 0.05,
                        ts[i], ts[i + 1], xtol=1e-15)
            hits.append((tc, side))
    hits.sort()
    return T, hits


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("method", ["rk4", "rk4_event"])
def test_crossings_are_located_inside_the_step_at_fourth_order(method, path, ghost_crossings):
    T, hits = ghost_crossings
    errs = []
    for n in (400, 800):
        _, rt, ry, rs, res, _ = run_point(GHOST, GHOST_Y0, T / n, n, 0, 3, method, contact_e=1,
                                          path=path)
        assert len(rt) == len(hits) >= 6
        np.testing.assert_array_equal(rs, [h[1] for h in hits])
        exact = np.array([_ghost_exact(h[0]) for h in hits])
        errs.append((np.abs(rt - [h[0] for h in hits]).max(), np.abs(ry - exact).max()))
    # measured over 3 periods at h = T/400 = 5.2e-3 s: times within 1.05e-7 s, states
    # 9.0e-8; 16x less at h/2 (a wrong interpolant is off by a fraction of the step)
    (t1, y1), (t2, y2) = errs
    assert t1 < 3e-7 and y1 < 3e-7, errs
    assert t1 / t2 > 12 and y1 / y2 > 12, errs


def test_impact_location_converges_at_the_integrators_order():
    P = hh.preset("paper", omega=5.0, v_eps=0.1)
    T = 2 * math.pi / 5.0
    log = []
    reference(P, np.array([0.0, T]), log=log)
    ref_t = np.array([t for t, name, old, new, _ in log if name == "contact" and old == el.FREE])
    from heavyhaul.models.chain import build_chain
    chain = build_chain(P)
    errs = {}
    ns = np.array([40000, 80000, 160000, 320000])
    for method in ("rk4", "rk4_event"):
        errs[method] = []
        for n in ns:
            _, rt, ry, rs, res, lam = run_point(chain, P.preset.x0, T / n, n, 0, 1, method,
                                                contact_e=chain.index("contact"))
            assert len(rt) == len(ref_t)
            # the first 6 entries: the strong impacts of the start transient
            errs[method].append(np.abs(rt - ref_t)[:6].max())
    slope = {k: np.polyfit(np.log(T / ns), np.log(v), 1)[0] for k, v in errs.items()}
    assert slope["rk4_event"] > 3.3 and slope["rk4"] < 2.0, errs
    assert errs["rk4_event"][-1] < errs["rk4"][-1] / 100, errs


def test_generated_and_generic_lyapunov_agree_with_a_strobe_phase_and_no_transient():
    from heavyhaul.integrate.codegen import plain_sweep
    T = 2 * math.pi / OMEGA
    pk = FORCED.pack()
    n_per, n_pre, n_rec = 400, 150, 30
    outs = []
    for gen in (True, False):
        strobe = np.full((1, n_rec, 2), np.nan)
        rt, ry, rs = np.full((1, 4), np.nan), np.full((1, 4, 2), np.nan), np.zeros((1, 4))
        res, lam, yend = np.zeros((1, S.RES_SIZE), np.int64), np.full((1, 1), np.nan), np.empty((1, 2))
        args = (np.array([[0.1, 0.0]]), np.array([T / n_per]), np.array([n_per]),
                np.array([n_pre]), 0, n_rec)
        pts = S.Points(args[0], args[1], args[2], args[3], pk.minv[None], pk.p[None])
        (plain_sweep(pk) if gen else S.sweep)(pts, S.orbit(0, 0, 0, 0, n_rec, K.RK4, 10.0, 1e-8,
                                                           -1), pk.kernel(),
                                              S.Sections(strobe, rt, ry, rs, res, lam, yend))
        outs.append((strobe, lam[0, 0]))
    np.testing.assert_allclose(outs[0][0], outs[1][0], atol=1e-12)
    assert outs[0][1] == pytest.approx(outs[1][1], rel=1e-6)  # FMA rounding only


@pytest.mark.parametrize("method", ["rk4", "rk4_event"])
def test_a_twin_that_merges_to_rounding_is_strong_contraction_not_divergence(method):
    from heavyhaul.integrate.codegen import plain_sweep
    stiff = Chain((1.0,), ("m",), (Element("k", el.SPRING, 0, -1, (1e4, 220.0, 0.0)),
                                   Element("f", el.HARMONIC, -1, 0, (3.0, OMEGA, 0.0))))
    T = 2 * math.pi / OMEGA
    strobe, *_, res, lam = run_point(stiff, [0.1, 0.0], T / 400, 400, 5, 10, method, d0=1e-8)
    assert res[S.P_STATUS] == 0 and find_period(strobe, 1e-6, 4) == 1
    assert lam < -10  # the slowest rate is about -110 1/s; the merged twin bounds it
    if method == "rk4":  # the generated accelerator too
        pk = stiff.pack()
        st = np.full((1, 10, 2), np.nan)
        out = (st, np.full((1, 4), np.nan), np.full((1, 4, 2), np.nan), np.zeros((1, 4)),
               np.zeros((1, S.RES_SIZE), np.int64), np.full((1, 1), np.nan), np.empty((1, 2)))
        pts = S.Points(np.array([[0.1, 0.0]]), np.array([T / 400]), np.array([400]),
                       np.array([0]), pk.minv[None], pk.p[None])
        plain_sweep(pk)(pts, S.orbit(0, 0, 0, 5, 10, K.RK4, 10.0, 1e-8, -1), pk.kernel(),
                        S.Sections(*out))
        assert out[4][0, 0] == 0 and out[5][0, 0] < -10 and out[4][0, S.P_MERGED] == 10
    assert res[S.P_MERGED] == 10


def test_every_contact_entry_is_recorded_even_inside_chattering_steps(quiet):
    # the sharp switch chatters (many steps end in the plain remainder); an entry
    # seen on the step grid must still be in the impact section, within its step
    P = hh.preset("paper", branch_switch="sharp", omega=5.0)
    from heavyhaul.models.chain import build_chain

    chain = build_chain(P)
    T = 2 * math.pi / 5.0
    nper, nrec = 2000, 30
    h = T / nper
    contact = [e.name for e in chain.elements].index("contact")
    _, rt, _, _, res, _ = run_point(chain, P.preset.x0, h, nper, 0, nrec, contact_e=contact,
                                    cap=4000)
    assert res[S.P_CHATTER] > 1000 and res[S.P_LOST] == 0
    pk = chain.pack()
    out = np.empty((nper * nrec + 1, 4))
    stat = np.zeros(5, dtype=np.int64)
    K.integrate(np.array(P.preset.x0), pk.state0(), K.plan(0, h, 0, nper * nrec + 1, 1, 0,
                                                          K.RK4_EVENT, 10.0),
                pk.kernel(), out, np.empty(4), stat)
    Y, d = out[:, 0] - out[:, 1], P["d"]
    steps = np.nonzero(((Y[:-1] < d) & (Y[1:] >= d)) | ((Y[:-1] > -d) & (Y[1:] <= -d)))[0]
    assert len(steps) > 100
    for k in steps:
        assert np.any((rt >= k * h - 1e-12) & (rt <= (k + 1) * h + 1e-12)), k * h


@pytest.mark.parametrize("omega", [4.5, 5.0])
def test_exponent_across_impacts_is_the_decay_of_two_separate_runs(omega):
    """The twin exponent of the paper preset (1P with 12 contact entries per period)
    against an estimator that shares nothing with the twin code: two plain runs of
    ``simulate``, 1e-5 m apart after the transient, whose separation decays at the
    exponent (fitted over periods 1-5, before it reaches rounding). Measured: within
    0.2 % (omega = 5) and 0.6 % (4.5)."""
    P = hh.preset("paper", omega=omega)
    T = 2 * math.pi / omega
    od = orbit_diagram(P, "omega", [omega], transient=30, record=30)
    assert od["label"].values[0] == "1P" and od["impacts_per_period"].values[0] >= 10
    lam = float(od["lyapunov"].values[0])
    nper, h = int(od["steps_per_period"].values[0]), float(od["dt"].values[0])
    y = hh.simulate(P, t_end=30 * T, dt=h, save_every=nper).attrs["x_end"]
    runs = [hh.simulate(P, x0=y + np.array([dx, 0, 0, 0]), t_end=5 * T, dt=h, save_every=nper)
            for dx in (0.0, 1e-5)]
    a, b = (np.hstack([r["q"].values, r["qdot"].values]) for r in runs)
    sep = np.linalg.norm(b - a, axis=1)
    decay = np.polyfit(T * np.arange(1, 6), np.log(sep[1:6]), 1)[0]
    assert decay == pytest.approx(lam, rel=0.02)

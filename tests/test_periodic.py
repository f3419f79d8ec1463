"""Monodromy across events, shooting and Floquet multipliers against known answers.

* A forced linear oscillator: the monodromy matrix is ``expm(A T)`` in closed form.
* A piecewise-linear impact oscillator: orbit and multipliers against the closed-form
  solutions of its two linear pieces matched at the crossing times.
* Every preset and gear model: the variational equations with saltation against
  central finite differences of the flow (2 q + 1 runs), across the period's impacts
  and branch switches.
* A stable orbit: ``ln|mu_max| / T`` equals the orbit diagram's twin exponent.
* The mirror z -> -z, t -> t + T/2: the double-well Duffing oscillator's orbit in one well
  and its image in the other (same multipliers), the linear oscillator's symmetric orbit,
  and a bias's offset as the asymmetry in closed form.
* The envelope gear's Cc cascade at omega = 4.1 (docs/phenomena.md): the 1P orbit is
  stable at Cc = 3810 and unstable past the first doubling (a multiplier beyond -1 at
  3790), where shooting finds it although no simulation shows it.
"""

import math

import numpy as np
import pytest
import scipy.linalg as sl

import heavyhaul as hh
from heavyhaul.analysis import periodic as po

OMEGA = 1.5


def linear(c=0.4):
    """m x'' + c x' + k x = Ft sin(omega t): m = 2 kg, k = 8 N/m."""
    return hh.Model.build({"m": 2.0}, [
        ("s", "spring", "m", None, dict(k=8.0, c=c, k3=0.0)),
        ("f", "harmonic", None, "m", dict(Ft=1.0, omega=OMEGA, phi=0.0))], x0=[0.1, 0.0])


def test_linear_oscillator_monodromy_is_the_matrix_exponential():
    fl = po.flow_map(linear(), periods=1, steps_per_period=2000)
    A = np.array([[0.0, 1.0], [-4.0, -0.2]])
    exact = sl.expm(A * 2 * math.pi / OMEGA)
    assert np.abs(fl.matrix - exact).max() < 1e-9
    assert fl.events == 0


def test_linear_oscillator_orbit_and_multipliers_in_closed_form():
    ds = po.periodic_orbit(linear(), guess=[0.3, -0.1], steps_per_period=2000)
    # the steady state x = X sin(omega t + theta): X e^(i theta) = Ft / (k - m w^2 + i c w)
    X = 1.0 / complex(8.0 - 2.0 * OMEGA ** 2, 0.4 * OMEGA)
    assert ds["strobe"].values[0, 0] == pytest.approx(X.imag, abs=1e-9)
    assert ds["strobe"].values[0, 1] == pytest.approx(OMEGA * X.real, abs=1e-9)
    lam = complex(-0.1, math.sqrt(4.0 - 0.01))  # eigenvalues of A
    mu = np.exp(lam * 2 * math.pi / OMEGA)
    assert ds["multiplier_abs"].values == pytest.approx([abs(mu)] * 2, rel=1e-8)
    assert abs(ds["multiplier_im"].values[0]) == pytest.approx(abs(mu.imag), rel=1e-6)
    assert ds.attrs["floquet_exponent"] == pytest.approx(-0.1, rel=1e-8)
    assert ds.attrs["stability"] == "stable" and ds.attrs["iterations"] == 1


# A piecewise-linear impact oscillator: m x'' + c x' + k x = F sin(w t) + B, with a
# linear spring-damper Kn (x - d) + Cc x' beyond the gap x = d (one-sided: the bias B
# keeps the orbit off -d). Cc makes the force jump at entry, so the saltation matters.
PWL = dict(m=1.0, k=1.0, c=0.1, Kn=40.0, Cc=0.5, d=0.5, F=0.3, w=0.8, B=0.15)


def impact_oscillator():
    P = PWL
    return hh.Model.build({"m": P["m"]}, [
        ("f", "harmonic", None, "m", dict(Ft=P["F"], omega=P["w"], phi=0.0)),
        ("bias", "harmonic", None, "m", dict(Ft=P["B"], omega=0.0, phi=math.pi / 2)),
        ("k", "spring", "m", None, dict(k=P["k"], c=P["c"], k3=0.0)),
        ("stop", "contact", "m", None, dict(Kn=P["Kn"], Cc=P["Cc"], d=P["d"], cospsi=1.0,
                                            musin=0.0, no_adhesion=0.0, friction_mode=0.0,
                                            friction_eps=1.0))], x0=[0.0, 0.0])


def _piece(contact):
    """The closed-form solution z(t) = z_p(t) + exp(A (t - t0)) (z0 - z_p(t0)) of one
    linear piece, z_p the harmonic plus static particular solution."""
    P = PWL
    m, w = P["m"], P["w"]
    ke = P["k"] + (P["Kn"] if contact else 0.0)
    ce = P["c"] + (P["Cc"] if contact else 0.0)
    A = np.array([[0.0, 1.0], [-ke / m, -ce / m]])
    det = (ke - m * w * w) ** 2 + (ce * w) ** 2
    a, b = P["F"] * (ke - m * w * w) / det, -P["F"] * ce * w / det
    xs = (P["B"] + (P["Kn"] * P["d"] if contact else 0.0)) / ke

    def zp(t):
        return np.array([a * math.sin(w * t) + b * math.cos(w * t) + xs,
                         w * (a * math.cos(w * t) - b * math.sin(w * t))])
    return lambda t, t0, z0: zp(t) + sl.expm(A * (t - t0)) @ (z0 - zp(t0))


def _closed_form_map(z0, crossings):
    """One forcing period from t = 0, piece by piece: each crossing of x = d is the root
    (brentq) of the current piece's closed form, bracketed on a grid of 400."""
    import scipy.optimize as so
    T = 2 * math.pi / PWL["w"]
    d = PWL["d"]
    t, z = 0.0, np.asarray(z0, float)
    inside = z[0] > d
    grid = np.linspace(0.0, T, 401)
    for lo, hi in zip(grid[:-1], grid[1:]):
        f = _piece(inside)
        g = lambda s, f=f, t=t, z=z: f(s, t, z)[0] - d  # noqa: E731
        if g(lo) * g(hi) < 0.0:
            s = so.brentq(g, lo, hi, xtol=1e-15, rtol=1e-15)
            z, t, inside = f(s, t, z), s, not inside
            crossings.append(s)
    return _piece(inside)(T, t, z)


def test_impact_oscillator_orbit_and_multipliers_against_matched_closed_form_pieces():
    ds = po.periodic_orbit(impact_oscillator(), steps_per_period=2000, transient=200)
    zs = ds["strobe"].values[0, :2]
    # the closed-form orbit: the fixed point of the matched pieces' map (Newton)...
    z = zs.copy()
    for _ in range(8):
        r = _closed_form_map(z, []) - z
        J = np.column_stack([(_closed_form_map(z + 1e-6 * e, []) - _closed_form_map(z - 1e-6 * e, []))
                             / 2e-6 for e in np.eye(2)])
        z = z - np.linalg.solve(J - np.eye(2), r)
    crossings = []
    assert np.abs(_closed_form_map(z, crossings) - z).max() < 1e-12
    assert len(crossings) == 2 == ds.attrs["events"]  # into the stop and out of it
    # ... and its multipliers: the eigenvalues of its central-difference Jacobian, which
    # knows nothing of saltation matrices
    mu = np.sort_complex(np.linalg.eigvals(J))
    shot = np.sort_complex(ds["multiplier_re"].values + 1j * ds["multiplier_im"].values)
    assert np.abs(zs - z).max() < 2e-9  # RK4 at 2000 steps a period (4e-10 measured)
    assert np.abs(shot - mu).max() < 1e-8  # (1.5e-9 measured)
    assert abs(mu[0].imag) > 0.1 and abs(mu[0]) < 1.0  # a stable focus, not a trivial case


CASES = {  # id: (preset keywords, strobe phase, relative finite-difference step, preset)
    # the step balances truncation (impacts make the map's curvature large) against
    # rounding (the mt2 gear contracts by 1e-5 a period)
    "paper-sharp": (dict(), 0.0, 1e-5, "paper"),
    "smooth": (dict(branch_switch="smooth", v_eps=0.05), 0.0, 1e-5, "paper"),
    "no-adhesion": (dict(no_adhesion=True), 0.0, 1e-5, "paper"),
    "coulomb": (dict(friction="coulomb", friction_eps=0.05), 0.0, 1e-6, "paper"),
    "mt2-solid": (dict(gear="mt2", gear_model="eq8_solid", branch_switch="smooth"), 0.0, 1e-4,
                  "paper"),
    # the envelope gear at a phase where both gears are locked: where one slides, its
    # committed force lies on the clip, a kink of the numerical map at z itself
    # (docs/analysis.md); small steps, as its clip transitions are kinks along the way
    "envelope": (dict(gear="mt2", gear_model="envelope"), 0.262, 1e-7, "paper"),
    # the car bodies as masses on the train's spring: four masses, 8 states
    "twocar": (dict(), 0.0, 1e-5, "twocar"),
}


# three gears in make test, the other three and the twocar preset in make test-slow (10 s
# each, twocar 36 s)
SLOW_CASES = ("smooth", "coulomb", "mt2-solid", "twocar")


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW_CASES
                                  else c for c in CASES])
def test_monodromy_equals_finite_differences_across_impacts(case):
    kw, phi0, rel, name = CASES[case]
    model = hh.Model.from_params(hh.preset(name, **kw))
    S = po.Setup(model, phi0=phi0)
    S = po.Setup(model, steps_per_period=4 * S.nper, phi0=phi0)  # both near the flow's own
    z = S.settle(S.start(), 20)
    fl = S.checked(S.run(z, 1)[0], "tangent")
    fd = po.finite_difference_matrix(model, z, periods=1, steps_per_period=S.nper, phi0=phi0,
                                     rel=rel)
    assert fl.events >= 4  # impacts and switches inside the period
    assert fl.chatter == 0
    scale = np.abs(fd).max()
    assert np.abs(fl.matrix - fd).max() < 3e-3 * scale


def test_envelope_sliding_at_the_strobe_is_a_kink_the_tangent_takes_one_side_of():
    """At phase 0 the gears slide: central differences average two one-sided derivatives;
    the tangent is the one for perturbations into the locked band (x1 up)."""
    model = hh.Model.from_params(hh.preset("paper", gear="mt2", gear_model="envelope"))
    S = po.Setup(model, phi0=3.0)
    z = S.settle(S.start(), 20)
    fl = S.run(z, 1)[0]
    dz = np.zeros(S.q)
    dz[0] = 1e-6 * abs(z[:2]).max()
    up = (S.run(z + dz, 1, tangent=False)[0].z - fl.z) / dz[0]
    down = (fl.z - S.run(z - dz, 1, tangent=False)[0].z) / dz[0]
    assert np.abs(fl.matrix[:, 0] - up).max() < 2e-3 * np.abs(up).max()
    assert np.abs(up - down).max() > 0.03 * np.abs(up).max()


def test_the_slowest_crossing_is_reported():
    """How far the period's events are from a grazing: the contact's rate at impact."""
    model = hh.Model.from_params(hh.preset("paper"))
    fl = po.flow_map(model, periods=1)
    rate, t, e, k = fl.slowest_crossing
    assert 1e-3 < rate < 10.0 and 0.0 < t < 2 * math.pi / model.omega
    assert e in range(len(model.chain.elements)) and k in (0, 1)


@pytest.mark.parametrize("kw", [dict(), dict(gear="mt2", gear_model="envelope")],
                         ids=["paper", "envelope"])
def test_floquet_exponent_of_a_stable_orbit_equals_the_twin_exponent(kw):
    P = hh.preset("paper", **kw)
    ds = po.periodic_orbit(P, transient=100)
    od = hh.orbit_diagram(P, "omega", [P["omega"]], transient=100, record=100, kernel="scalar")
    assert od["label"].values[0] == "1P" and ds.attrs["stability"] == "stable"
    assert ds.attrs["floquet_exponent"] == pytest.approx(float(od["lyapunov"][0]), rel=5e-3)
    assert np.abs(ds["strobe"].values[0, :4] - od["strobe"].values[0, -1]).max() < 1e-9


def cascade(Cc):
    return hh.preset("paper", gear_model="envelope", omega=4.1, Cc=Cc, **{"buffer.travel": 1.0})


def test_shooting_finds_the_unstable_1p_orbit_past_the_first_doubling():
    stable = po.periodic_orbit(cascade(3810.0), transient=150)
    assert stable.attrs["stability"] == "stable"
    assert -1.0 < stable["multiplier_re"].values[0] < -0.8  # nearing the doubling
    past = po.periodic_orbit(cascade(3790.0), transient=150)  # starts on the 2P attractor
    assert past.attrs["stability"] == "unstable" and past.attrs["iterations"] >= 2
    assert past["multiplier_re"].values[0] < -1.2 and past["multiplier_im"].values[0] == 0
    assert past.attrs["residual"] < 1e-10
    two = po.periodic_orbit(cascade(3790.0), period=2, transient=150)
    assert two.attrs["minimal_period"] == 2 and two.attrs["stability"] == "stable"
    assert past.attrs["minimal_period"] == 1


def test_a_2p_orbit_whose_displacements_differ_by_little_is_not_called_1p():
    """The least period compares each coordinate with its own size: beside a gear force
    of 9e3 N, strobe points 2e-4 m apart are two points, not one (the test against the
    largest coordinate, in whatever unit, called them one)."""
    strobe = np.array([[0.1600, 0.09, -9000.0, 0.16], [0.1602, 0.09, -9000.0, 0.1602]])
    scale = np.array([0.17, 0.1, 0.17 * 1e9, 0.17])  # _scales: the force over K_lock
    assert po._least_period(strobe, 1e-6, scale) == 2
    assert po._least_period(strobe[[0, 0]], 1e-6, scale) == 1


def test_a_2p_search_on_a_1p_orbit_says_so():
    ds = po.periodic_orbit(linear(), period=2, guess=[0.3, -0.1], steps_per_period=400)
    assert ds.attrs["minimal_period"] == 1 and ds.sizes["k"] == 2


@pytest.mark.parametrize("kw, name", [(dict(period=0), "period"), (dict(guess=[1.0]), "guess"),
                                      (dict(tol=0.5), "tol"), (dict(steps_per_period=2), "steps_per_period")])
def test_bad_input_names_the_parameter(kw, name):
    with pytest.raises(hh.ParameterError) as e:
        po.periodic_orbit(linear(), **kw)
    assert e.value.name == name


def test_no_convergence_is_reported_with_what_to_try():
    # a Duffing oscillator with a guess far from any orbit, one iteration allowed
    duff = hh.Model.build({"m": 1.0}, [
        ("k", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
        ("f", "harmonic", None, "m", dict(Ft=0.5, omega=1.2, phi=0.0))], x0=[1.0, 0.0])
    with pytest.raises(hh.HeavyhaulError, match="did not converge.*better guess"):
        po.periodic_orbit(duff, guess=[3.0, 0.0], max_iter=1, steps_per_period=400, u_bound=10.0)


def test_periodic_orbit_cli_writes_the_orbit_and_its_figure(tmp_path):
    import subprocess
    import sys

    cfg = tmp_path / "run.toml"
    cfg.write_text('preset = "paper"\n[params]\nbranch_switch = "smooth"\nv_eps = 0.05\n'
                   '[run]\ntransient = 40\n')
    r = subprocess.run([sys.executable, "-m", "heavyhaul", "periodic-orbit", "--config", str(cfg),
                        "--set", "omega=5.0", "--out", "po.nc", "--plot"], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    ds = hh.load(tmp_path / "po.nc")
    assert ds.attrs["stability"] == "stable" and ds.attrs["omega"] == 5.0
    assert ds.attrs["param_branch_switch"] == "smooth"
    assert "Floquet multipliers" in r.stdout and "|mu| =" in r.stdout
    assert (tmp_path / "po.png").stat().st_size > 10_000
    bad = subprocess.run([sys.executable, "-m", "heavyhaul", "periodic-orbit", "--period", "0"],
                         cwd=tmp_path, capture_output=True, text=True)
    assert bad.returncode == 2 and "--period must be an integer >= 1" in bad.stderr


# -- the mirror: z -> -z with the forcing half a period on ----------------------------------

def duffing_well(gamma=0.2):
    """The double-well Duffing oscillator x'' + 0.3 x' - x + x^3 = gamma sin(1.2 t): odd, so
    its orbit in one well has a twin in the other."""
    return hh.Model.build({"m": 1.0}, [
        ("k", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
        ("f", "harmonic", None, "m", dict(Ft=gamma, omega=1.2, phi=0.0))], x0=[1.0, 0.0])


def test_an_orbit_in_one_well_has_its_mirror_image_in_the_other_with_the_same_multipliers():
    kw = dict(steps_per_period=400, u_bound=10.0)
    right = po.periodic_orbit(duffing_well(), transient=200, **kw)
    assert right.attrs["symmetry"] == "one of a mirror pair" and right.attrs["asymmetry"] > 0.5
    image = right["mirror_strobe"].values
    assert image[0] < 0 < right["strobe"].values[0, 0]  # the other well
    left = po.periodic_orbit(duffing_well(), guess=image, **kw)
    assert left.attrs["iterations"] == 0  # the image is an orbit already
    assert left["multiplier_abs"].values == pytest.approx(right["multiplier_abs"].values, rel=1e-9)
    assert left["mirror_strobe"].values == pytest.approx(right["strobe"].values[0], abs=1e-9)
    assert left.attrs["asymmetry"] == pytest.approx(right.attrs["asymmetry"], rel=1e-9)


# an odd grid puts T/2 between two steps: the image is run on the half step's grid, and
# differs from the orbit by the two grids' difference
@pytest.mark.parametrize("steps, off", [(400, 1e-11), (401, 1e-7)])
def test_the_linear_oscillators_orbit_is_its_own_mirror_image(steps, off):
    ds = po.periodic_orbit(linear(), guess=[0.3, -0.1], steps_per_period=steps)
    assert ds.attrs["symmetry"] == "symmetric" and ds.attrs["asymmetry"] < off
    assert ds["mirror_strobe"].values == pytest.approx(ds["strobe"].values[0], abs=off)


def test_a_bias_breaks_the_mirror_and_the_asymmetry_is_its_offset():
    """x'' + 0.2 x' + 4 x = 0.5 sin(1.5 t) + B: the orbit is B/k plus the unbiased one, so
    x(t0) + x(t0 + T/2) = 2 B/k, and the flow is not odd."""
    B = 0.2
    biased = hh.Model.build({"m": 2.0}, [
        ("s", "spring", "m", None, dict(k=8.0, c=0.4, k3=0.0)),
        ("f", "harmonic", None, "m", dict(Ft=1.0, omega=OMEGA, phi=0.0)),
        ("bias", "harmonic", None, "m", dict(Ft=B, omega=0.0, phi=math.pi / 2))], x0=[0.0, 0.0])
    ds = po.periodic_orbit(biased, guess=[0.3, -0.1], steps_per_period=400)
    assert ds.attrs["symmetry"] == "no mirror symmetry"
    x0, image = ds["strobe"].values[0, 0], ds["mirror_strobe"].values[0]
    assert x0 - image == pytest.approx(2 * B / 8.0, rel=1e-9)  # -x(t0 + T/2) = x0 - 2 B/k
    assert ds.attrs["asymmetry"] == pytest.approx(2 * B / 8.0 / max(abs(x0), abs(image)), rel=1e-9)


def test_the_located_gears_mirror_pair_has_the_same_multipliers():
    """The chain with the envelope gear (transitions located) is odd too: the 1P orbit a
    run from rest reaches at omega = 5.525 is asymmetric, and its image an orbit."""
    P = hh.preset("paper", gear_model="envelope_located", omega=5.525, Cc=2e3,
                  **{"buffer.travel": 1.0})
    a = po.periodic_orbit(P, transient=150, steps_per_period=6000)
    assert a.attrs["symmetry"] == "one of a mirror pair" and a.attrs["asymmetry"] > 0.1
    b = po.periodic_orbit(P, guess=a["mirror_strobe"].values, steps_per_period=6000)
    assert b.attrs["iterations"] == 0
    assert b["multiplier_abs"].values[:4] == pytest.approx(a["multiplier_abs"].values[:4], rel=1e-6)


# -- the Lyapunov spectrum of a chain (variational equations with saltation, QR) ------------

def test_spectrum_of_a_linear_oscillator_and_liouville():
    r = hh.lyapunov_exponents(linear(), transient=5, record=300, steps_per_period=1000)
    assert r["sum"] == pytest.approx(-0.2, rel=1e-8)  # -c/m
    assert r["contraction"] == pytest.approx(-0.2, rel=1e-8)
    assert r["exponents"] == pytest.approx([-0.1, -0.1], abs=5e-3)  # -c/2m, a complex pair


def test_spectrum_across_impacts_obeys_liouville_with_the_saltation_determinants():
    from test_continuation import stops

    r = hh.lyapunov_exponents(stops(0.25), transient=100, record=100, steps_per_period=1000)
    assert r["sum"] == pytest.approx(r["contraction"], rel=1e-6)


@pytest.mark.slow  # 32 s; the Floquet exponent against the twin stays in make test
def test_largest_exponent_equals_the_twin():
    P = hh.preset("paper")
    r = hh.lyapunov_exponents(P, transient=100, record=100)
    od = hh.orbit_diagram(P, "omega", [P["omega"]], transient=100, record=100, kernel="scalar")
    assert r["exponents"][0] == pytest.approx(float(od["lyapunov"][0]), rel=2e-3)


@pytest.mark.slow
def test_chaotic_duffing_spectrum_against_the_general_estimator():
    from test_continuation import duffing
    from test_known_systems import duffing_rhs

    chaos = hh.lyapunov_exponents(duffing(0.5), transient=50, record=1500, steps_per_period=400,
                                  u_bound=10.0)
    general = hh.lyapunov_spectrum(duffing_rhs, [1.0, 0.0], args=(0.5,), h=2 * math.pi / 1.2 / 400,
                                   transient=50 * 2 * math.pi / 1.2,
                                   record=1500 * 2 * math.pi / 1.2, renorm=2 * math.pi / 1.2)
    assert chaos["sum"] == pytest.approx(-0.3, rel=1e-6)
    assert chaos["exponents"][0] == pytest.approx(general[0], rel=0.15)  # two finite-time estimates
    assert chaos["exponents"][0] > 0.05


def test_lyapunov_cli_prints_the_spectrum_and_says_when_the_step_does_not_resolve_it(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "heavyhaul", "lyapunov", "--transient", "20",
                        "--record", "10"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "Lyapunov exponents over 10 periods" in r.stdout
    assert len(r.stdout.splitlines()[1].split()) == 4
    assert "does not resolve the fastest modes" in r.stderr


def test_the_paper_presets_multipliers_by_shooting_match_finite_differences():
    model = hh.Model.from_params(hh.preset("paper"))
    n4 = 4 * po.Setup(model).nper  # finite differences near the flow's own derivative
    ds = po.periodic_orbit(model, transient=20, steps_per_period=n4)
    z = ds["strobe"].values[0]
    fd = po.finite_difference_matrix(model, z, periods=1, steps_per_period=n4, rel=1e-5)
    mu_fd = np.linalg.eigvals(fd)
    mu_fd = mu_fd[np.argsort(-np.abs(mu_fd))]
    assert ds["multiplier_abs"].values[0] == pytest.approx(abs(mu_fd[0]), rel=2e-3)
    assert ds["multiplier_re"].values[0] == pytest.approx(mu_fd[0].real, rel=2e-3)

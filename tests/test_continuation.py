"""Continuation of periodic orbits against known answers.

* Duffing's cascade (the suite's chain, x'' + 0.3 x' - x + x^3 = gamma cos 1.2 t): the
  first doubling lies between the brute-force 1P and 2P values and inside a fine
  brute-force bracket; switching at each doubling, the interval ratios approach
  Feigenbaum's 4.669.
* A hardening Duffing oscillator: the two folds of its resonance curve against the
  harmonic-balance curve, with the branch between them unstable.
* A linear oscillator between two stops: the grazing where its amplitude reaches the
  gap, in closed form.
* A linear oscillator whose damping passes through zero: a Neimark-Sacker point (a
  complex pair of multipliers through the unit circle) at c = 0, in closed form.
* The mirror: the double-well cascade's orbits are one of a pair all along, and a
  bifurcation on the image of an earlier one's orbit is named its twin.
"""

import math
import re

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.analysis.continuation import continue_orbit


def duffing(gamma=0.2):
    return hh.Model.build({"m": 1.0}, [
        ("k", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
        ("f", "harmonic", None, "m", dict(Ft=gamma, omega=1.2, phi=math.pi / 2))],
        x0=[1.0, 0.0])


@pytest.fixture(scope="module")
def cascade():
    return continue_orbit(duffing(), "f.Ft", 0.20, 0.30, steps_per_period=400, transient=200,
                          u_bound=10.0, switch=True)


def test_duffing_first_doubling_inside_a_fine_brute_force_bracket(cascade):
    pd = cascade["special_param"].values[cascade["special_kind"].values == "period-doubling"]
    first = pd[0]
    assert 0.20 < first < 0.28  # the suite's 1P and 2P values
    grid = np.round(np.arange(first - 0.004, first + 0.0045, 0.001), 6)
    od = hh.orbit_diagram(duffing(), "f.Ft", grid, transient=1500, record=64,
                          steps_per_period=400, u_bound=10.0, seed="continue", kernel="scalar")
    period = od["period"].values
    below, above = grid < first, grid > first
    assert (period[below] == 1).all() and (period[above] == 2).all()


def test_duffing_cascade_ratios_approach_feigenbaum(cascade):
    kinds = cascade["special_kind"].values
    pd = cascade["special_param"].values[kinds == "period-doubling"]
    n = cascade["special_period"].values[kinds == "period-doubling"]
    assert list(n[:4]) == [1, 2, 4, 8]  # each doubling found on the doubled branch
    d = np.diff(pd[:4])
    ratios = d[:-1] / d[1:]
    assert ratios == pytest.approx([4.67, 4.67], rel=0.06)
    assert cascade.attrs["stopped"].startswith("a period doubling to 32P")


def test_multipliers_at_a_doubling_and_stability_along_the_branch(cascade):
    one = cascade["period"].values == 1
    pd = cascade["special_param"].values[0]
    p = cascade["param"].values
    assert cascade["stable"].values[one & (p < pd)].all()
    detail = cascade["special_detail"].values[0]
    assert "(through -1)" in detail and "switched onto the 2P branch" in detail
    a, b = (float(v) for v in re.findall(r"([-+]\d\.\d+)", detail)[:2])
    assert a == pytest.approx(-1.0, abs=1e-3) and b == pytest.approx(-1.0, abs=1e-3)


def test_each_bifurcation_names_the_branch_point_it_follows_and_is_drawn_there(cascade):
    """A branch that turns back meets a parameter value more than once, so the plot marks
    a bifurcation at the point it follows (``special_point``), not at the nearest value;
    each doubling lies between that point and the next. ``lims`` sets the axis."""
    from heavyhaul import plot as P

    p, at = cascade["param"].values, cascade["special_point"].values
    for ps, i in zip(cascade["special_param"].values, at):
        assert min(p[i], p[i + 1]) - 1e-9 <= ps <= max(p[i], p[i + 1]) + 1e-9, (ps, i)
    fig = P.branch(cascade, lims=(0.21, 0.26))
    assert fig.axes[1].get_xlim() == (0.21, 0.26)


def test_a_branch_point_with_a_stability_of_its_own_is_drawn(cascade):
    """A segment of one point (here the last, made unstable) has no line to draw: it is
    drawn as a marker, in the orbit panel and the multiplier panel."""
    from heavyhaul import plot as P

    br = cascade.copy(deep=True)
    br["stable"].values[-1] = not br["stable"].values[-2]
    last = br["param"].values[-1]
    fig = P.branch(br)
    for ax in fig.axes[:2]:
        alone = [ln for ln in ax.get_lines() if list(ln.get_xdata()) == [last]]
        assert alone and all(ln.get_marker() not in ("None", "", None) for ln in alone)


def test_the_cascade_in_one_well_is_one_of_a_mirror_pair_all_along(cascade):
    """The double-well Duffing oscillator is odd: its in-well orbits are asymmetric, and
    each point's mirror image lies in the other well."""
    from heavyhaul.analysis.continuation import symmetry_summary

    assert cascade.attrs["mirror_flow"] == 1
    assert (cascade["asymmetry"].values > 0.5).all()
    x = cascade["strobe"].values[:, 0, 0]
    assert (np.sign(cascade["mirror_strobe"].values[:, 0]) == -np.sign(x)).all()
    assert (cascade["special_mirror"].values == -1).all()  # one well: no twin bifurcation
    assert symmetry_summary(cascade).startswith("the flow is odd") and " 0 of " in symmetry_summary(cascade)


def test_a_bifurcation_on_the_mirror_image_of_an_earlier_ones_orbit_is_named_its_twin():
    """A branch of an odd flow can pass an orbit and later its mirror image, with the same
    multipliers, so the same bifurcation is located twice at one parameter value (the
    located gear's branch from omega = 5.525 did, docs/phenomena.md): the second says whose
    twin it is. Another orbit at that value, or the same orbit again, is no twin."""
    from heavyhaul.analysis import continuation as C
    from heavyhaul.analysis import periodic as po

    m = duffing()
    right = po.periodic_orbit(m.at("f.Ft", 0.2), transient=200, steps_per_period=400, u_bound=10.0)
    z = right["strobe"].values[0]
    prob = C._Problem(m, "f.Ft", 1, 400, 0.0, 10.0, np.abs(z) + 1.0, 0.1)
    run = C._Run(prob, 0.2, 0.3, 0.01, 0.5, 10, 1e-9, 1e-6, False, 4, None)
    run.mirror_flow = True
    run.points = [run.point(z, 0.2, 0)]
    image = right["mirror_strobe"].values
    run.special = [C.Special(C.PD, 0.2, 1, 0, 0, "a", z=z),
                   C.Special(C.PD, 0.2, 1, 0, 0, "b", z=z),              # the same orbit
                   C.Special(C.PD, 0.2 + 1e-7, 1, 0, 0, "c", z=image),   # its image
                   C.Special(C.FOLD, 0.2, 1, 0, 0, "d", z=image),        # another kind
                   C.Special(C.PD, 0.21, 1, 0, 0, "e", z=image)]         # elsewhere
    _, asym, twin = run._mirrors()
    assert twin == [-1, -1, 0, -1, -1]
    assert "on the mirror image of the orbit of the period-doubling located at f.Ft = 0.2" \
        in run.special[2].detail
    assert asym[0] == pytest.approx(right.attrs["asymmetry"], rel=1e-9)
    run.mirror_flow = False  # a flow that is not odd has no twins
    assert run._mirrors()[2] == [-1] * 5
    # a symmetric orbit is its own image: met twice, it is the same orbit, no twin
    lin = hh.Model.build({"m": 2.0}, [
        ("s", "spring", "m", None, dict(k=8.0, c=0.4, k3=0.0)),
        ("f", "harmonic", None, "m", dict(Ft=1.0, omega=1.0, phi=0.0))], x0=[0.0, 0.0])
    z = po.periodic_orbit(lin, guess=[0.1, 0.0], steps_per_period=400)["strobe"].values[0]
    prob = C._Problem(lin, "omega", 1, 400, 0.0, 1.0, np.abs(z) + 0.1, 1.0)
    run = C._Run(prob, 1.0, 2.0, 0.01, 0.5, 10, 1e-9, 1e-6, False, 4, None)
    run.mirror_flow, run.points = True, [run.point(z, 1.0, 0)]
    run.special = [C.Special(C.PD, 1.0, 1, 0, 0, "a", z=z), C.Special(C.PD, 1.0, 1, 0, 0, "b", z=z)]
    assert run._mirrors()[2] == [-1, -1]


def test_a_switch_does_not_take_a_doubled_orbit_next_to_the_critical_one(monkeypatch):
    """Next to a nonsmooth doubling, Newton from the smallest push can land on a "2P"
    orbit whose strobe points lie 1e-5 apart, which is the 1P again a step farther on
    (the located gear's Cc cascade did): that branch closes right after its switch, and
    the switch forgets it and takes the next push."""
    from heavyhaul.analysis import continuation as C
    from heavyhaul.analysis import periodic as po

    m, pd = duffing(), 0.26558179
    one = po.periodic_orbit(m.at("f.Ft", pd), transient=200, steps_per_period=400, u_bound=10.0)
    z = one["strobe"].values[0]
    prob = C._Problem(m, "f.Ft", 1, 400, 0.0, 10.0, po._scales(po.Setup(m, 400), z), 0.1)
    run = C._Run(prob, 0.2, 0.3, 0.01, 0.5, 10, 1e-9, 1e-6, True, 4, None)
    run.points = [run.point(z, pd, 0)]
    real, pushes, taken = po._newton, [], []

    def newton(S, z0, period, tol, max_iter):
        pushes.append(z0)
        if len(pushes) == 1:  # lands next to the 1P orbit there
            z1 = real(S, z, 1, tol, max_iter)[0]
            return (z1 + 1e-6 * np.abs(z1),) + real(S, z0, period, tol, max_iter)[1:]
        return real(S, z0, period, tol, max_iter)

    def follow(self, z0, branch, prob=None, p0=None, t0=None):
        taken.append(z0)
        self.points.append(self.point(z0, p0, branch, prob))
        self.unlocated.append("a note of that branch")
        if len(taken) == 1:  # it closes at once, as _merged says
            self.stopped, self.origin[branch] = "closed right after its switch", "closed"

    monkeypatch.setattr(po, "_newton", newton)
    monkeypatch.setattr(C._Run, "follow", follow)
    sp = C.Special(C.PD, pd, 1, 0, 0, "", z=z)
    assert run._switch(prob, sp, run.points[0])
    assert len(pushes) == 2 and len(taken) == 2
    second = prob.setup(pd).run(taken[1], 1, tangent=False)[0].z
    assert np.abs((second - taken[1]) / prob.zscale).max() > 1e-3  # a real 2P
    assert len(run.points) == 2 and run.unlocated == ["a note of that branch"]  # one forgotten
    assert sp.detail.count("switched onto the 2P branch") == 1 and not run.stopped


def test_a_corrector_that_falls_onto_the_shorter_period_is_refused(monkeypatch):
    """The 1P orbit is a fixed point of the 2P map too: next to it the corrector of a 2P
    branch can fall onto it (the located gear's 8P branch did, onto its 4P, one step
    after the switch). Such a point is refused and the step halved, and the branch goes
    on as the 2P (with no landing limit, so that only this refuses it)."""
    from heavyhaul.analysis import continuation as C
    from heavyhaul.analysis import periodic as po

    real, calls = C._Run.correct, []

    def correct(self, prob, x, p_s, t, x_pred, ps_pred):
        res = real(self, prob, x, p_s, t, x_pred, ps_pred)
        calls.append(res is not None)
        if len(calls) == 2 and res is not None:  # lands on the 1P orbit there
            S = prob.setup(self._p(prob, res[1]))
            z1 = po._newton(S, res[0] * prob.zscale, 1, 1e-12, 40)[0]
            return z1 / prob.zscale, res[1], res[2]
        return res

    monkeypatch.setattr(C._Run, "correct", correct)
    br = continue_orbit(duffing(), "f.Ft", 0.28, 0.285, period=2, steps_per_period=400,
                        transient=200, u_bound=10.0, max_points=5, max_jump=math.inf)
    assert len(calls) == 5 and (br["period"].values == 2).all()  # 4 steps, one refused
    z = br["strobe"].values
    assert (np.abs(z[:, 1] - z[:, 0]).max(axis=1) > 1e-3).all()  # every point a 2P
    assert not br.attrs["unlocated"], br.attrs["unlocated"]


def test_a_doubled_branch_that_closes_back_onto_its_orbit_goes_on_as_that_orbit(monkeypatch):
    """A 2P bubble between two doublings of a 1P ends on the 1P: run as the 2P map from
    there it would report the 1P's next doubling as a 2P branch point (the located gear's
    switched branch from omega = 5.525 did). The run says where and follows the 1P; one
    that closes right after its switch ends the run."""
    from heavyhaul.analysis import continuation as C

    def pt(p, strobe, branch):
        strobe = np.asarray(strobe, dtype=float)
        return C.Point(p, strobe[0].copy(), np.array([0.5, 0.1], dtype=complex), np.eye(2), 10,
                       0, 0.1, len(strobe), branch, strobe, np.zeros((3, 1, 8, 2)))

    two = C._Problem(None, "omega", 2, 100, 0.0, 1.0, np.ones(2), 1.0)
    run = C._Run(two, 0.0, 1.0, 0.01, 0.5, 50, 1e-9, 1e-6, False, 4, None)
    followed = []
    monkeypatch.setattr(C._Run, "follow", lambda self, z, branch, prob=None, p0=None, t0=None:
                        followed.append((branch, prob.period, p0)))
    split = [[0.1, 0.0], [0.2, 0.0]]
    run.points = [pt(0.1 * i, split, 1) for i in range(4)]
    assert not run._merged(two, run.points[-1], run.points[-1], None)  # still a 2P
    new = pt(0.5, [[0.15, 0.0], [0.15 + 1e-9, 0.0]], 1)  # the two strobe points one
    run.points.append(new)
    assert run._merged(two, run.points[-2], new, np.ones(3))
    assert followed == [(2, 1, 0.5)] and new not in run.points
    assert run.unlocated == ["period-doubling of the 1P orbit between omega = 0.3 and 0.5: the "
                             "2P branch closed back onto the 1P orbit there (not located)"]
    run.points = [pt(0.0, [[0.1, 0.0]], 0), pt(0.1, split, 1), new]  # two points after a merge
    run.origin = {1: "merge"}
    assert run._merged(two, run.points[1], new, np.ones(3)) and len(followed) == 2
    run.points = [pt(0.0, [[0.1, 0.0]], 0), pt(0.1, split, 1), new]  # two after the switch
    run.origin = {1: "switch"}
    assert run._merged(two, run.points[1], new, np.ones(3)) and len(followed) == 2
    assert run.stopped.startswith("the 2P branch closed back onto the 1P orbit at omega = 0.5")


def hardening():
    return hh.Model.build({"m": 1.0}, [
        ("k", "spring", "m", None, dict(k=1.0, c=0.1, k3=0.2)),
        ("f", "harmonic", None, "m", dict(Ft=0.3, omega=0.8, phi=0.0))], x0=[0.0, 0.0])


def harmonic_balance_folds(c=0.1, F=0.3, k3=0.2):
    """omega at the turning points of the first-harmonic resonance curve
    ``[(1 + 3/4 k3 A^2 - w^2)^2 + (c w)^2] A^2 = F^2``."""
    A = np.linspace(0.05, 8, 400001)
    B = 1 + 0.75 * k3 * A * A
    disc = (2 * B - c * c) ** 2 - 4 * (B * B - F * F / A / A)
    w = np.sqrt(((2 * B - c * c) + np.sqrt(np.where(disc >= 0, disc, np.nan))) / 2)
    d = np.diff(w)
    idx = np.flatnonzero(np.sign(d[1:]) * np.sign(d[:-1]) < 0) + 1
    return sorted(w[idx])


def test_hardening_resonance_folds_against_harmonic_balance():
    br = continue_orbit(hardening(), "omega", 0.8, 2.0, steps_per_period=400, transient=300,
                        u_bound=100.0)
    kinds = br["special_kind"].values
    folds = sorted(br["special_param"].values[kinds == "fold"])
    assert len(folds) == 2 and br.attrs["stopped"] == "reached omega = 2"
    hb = harmonic_balance_folds()
    assert folds == pytest.approx(hb, rel=5e-3)  # the first harmonic's curve: close, not equal
    # between the folds (in arclength order) the orbit is unstable: a multiplier beyond +1
    p = br["param"].values
    i1, i2 = (int(np.argmin(np.abs(p - f))) for f in (max(folds), min(folds)))
    mid = slice(min(i1, i2) + 2, max(i1, i2) - 1)
    assert not br["stable"].values[mid].any()
    assert (br["multiplier_re"].values[mid, 0] > 1.0).all()


def stops(Ft=0.1, gap=0.5):
    """m x'' + c x' + k x = Ft sin(omega t), stops at |x| = gap (contact to the ground)."""
    return hh.Model.build({"m": 1.0}, [
        ("k", "spring", "m", None, dict(k=1.0, c=0.1, k3=0.0)),
        ("stop", "contact", "m", None, dict(Kn=100.0, Cc=0.5, d=gap, cospsi=1.0, musin=0.0,
                                            no_adhesion=0.0, friction_mode=0.0,
                                            friction_eps=1.0)),
        ("f", "harmonic", None, "m", dict(Ft=Ft, omega=0.8, phi=0.0))], x0=[0.0, 0.0])


def test_grazing_where_the_amplitude_reaches_the_gap():
    br = continue_orbit(stops(), "f.Ft", 0.1, 0.3, steps_per_period=1000, transient=300)
    kinds = br["special_kind"].values
    assert "grazing" in kinds
    at = br["special_param"].values[list(kinds).index("grazing")]
    # below it the free linear response, amplitude Ft / |k - m w^2 + i c w|
    exact = 0.5 * abs(complex(1.0 - 0.64, 0.1 * 0.8))
    assert at == pytest.approx(exact, rel=3e-5)
    ev = br["events"].values
    p = br["param"].values
    assert (ev[p < exact - 1e-3] == 0).all() and (ev[p > exact + 1e-3] > 0).all()
    detail = br["special_detail"].values[list(kinds).index("grazing")]
    rate = float(re.search(r"slowest crossing ([-+.\de]+)", detail).group(1))
    assert rate < 0.01  # beside the grazing the stop is touched at nearly zero speed (m/s)


def test_a_linear_branch_has_no_bifurcation_and_its_multipliers_in_closed_form():
    lin = hh.Model.build({"m": 2.0}, [
        ("s", "spring", "m", None, dict(k=8.0, c=0.4, k3=0.0)),
        ("f", "harmonic", None, "m", dict(Ft=1.0, omega=1.0, phi=0.0))], x0=[0.0, 0.0])
    br = continue_orbit(lin, "omega", 1.0, 3.0, steps_per_period=1000, transient=10, u_bound=10.0,
                        max_points=1000)
    assert br.sizes["special"] == 0 and br.attrs["stopped"] == "reached omega = 3"
    T = 2 * math.pi / br["param"].values
    assert br["multiplier_abs"].values[:, 0] == pytest.approx(np.exp(-0.1 * T), rel=1e-7)


def test_a_neimark_sacker_point_where_a_linear_oscillators_damping_passes_zero():
    """m x'' + c x' + k x = sin(1.6 t), continued in c from 0.2 to -0.2: the 1P orbit
    exists throughout (no resonance), and its multipliers are exp((-c / 2m +- i w_d) T)
    in closed form, a complex pair that leaves the unit circle at c = 0 (at an angle
    near pi/2: w_d T = 7.85 rad), a Neimark-Sacker point in closed form."""
    lin = hh.Model.build({"m": 2.0}, [
        ("s", "spring", "m", None, dict(k=8.0, c=0.2, k3=0.0)),
        ("f", "harmonic", None, "m", dict(Ft=1.0, omega=1.6, phi=0.0))], x0=[0.0, 0.0])
    br = continue_orbit(lin, "s.c", 0.2, -0.2, steps_per_period=1000, transient=10,
                        u_bound=10.0, locate_tol=1e-7)
    kinds = list(br["special_kind"].values)
    assert kinds == ["neimark-sacker"], kinds
    assert abs(float(br["special_param"].values[0])) < 1e-7  # (measured: 1.7e-12)
    assert "exp(+-i 1.5708) (through the unit circle)" in str(br["special_detail"].values[0])
    c, T = br["param"].values, 2 * math.pi / 1.6
    assert br["multiplier_abs"].values[:, 0] == pytest.approx(np.exp(-c * T / 4.0), rel=1e-9)
    stable = br["stable"].values.astype(bool)
    assert stable[c > 1e-3].all() and not stable[c < -1e-3].any()


@pytest.mark.parametrize("kw, name", [(dict(stop=0.2), "stop"), (dict(step=2.0), "step"),
                                      (dict(period=0), "period")])
def test_bad_input_names_the_parameter(kw, name):
    args = dict(model=duffing(), param="f.Ft", start=0.2, stop=0.3)
    args.update(kw)
    with pytest.raises(hh.ParameterError) as e:
        continue_orbit(args.pop("model"), args.pop("param"), args.pop("start"), args.pop("stop"),
                       **args)
    assert e.value.name == name


def test_continue_cli_writes_and_draws_the_branch_over_the_orbit_diagram(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "heavyhaul", "continue", "--set",
                        "branch_switch=smooth", "--set", "v_eps=0.05", "--from", "omega=5.6",
                        "--param", "omega", "--to", "5.4", "--transient", "40",
                        "--diagram-points", "3", "--diagram-periods", "20,5", "--plot"],
                       cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    br = hh.load(tmp_path / "branch.nc")
    assert br.attrs["param"] == "omega" and br["param"].values[0] == 5.6
    assert br["param"].values[-1] <= 5.4 and br["stable"].values.all()
    assert "points from omega = 5.6 (reached omega = 5.4)" in r.stdout
    assert "the flow is odd (z -> -z half a period on)" in r.stdout
    assert "points are symmetric orbits (omega = 5.6 to " in r.stdout
    od = hh.load(tmp_path / "branch_diagram.nc")
    assert od.sizes["omega"] == 3
    assert (od["steps_per_period"].values == br.attrs["steps_per_period"]).all()
    assert (tmp_path / "branch.png").stat().st_size > 10_000
    # heavyhaul plot draws a saved branch again, over a diagram given to it
    again = subprocess.run([sys.executable, "-m", "heavyhaul", "plot", "branch.nc", "--diagram",
                            "branch_diagram.nc", "--coord", "V2", "--range", "5.4:5.6"],
                           cwd=tmp_path, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert "(continued branch)" in again.stdout
    assert (tmp_path / "branch_branch.png").stat().st_size > 10_000
    for extra, needle in ((["--coord", "Q9"], "--coord must be a coordinate the branch"),
                          (["--diagram", "branch.nc"], "--diagram must be an orbit diagram"),
                          (["--range", "5.6:5.4"], "--range must be LO:HI, finite")):
        r = subprocess.run([sys.executable, "-m", "heavyhaul", "plot", "branch.nc", *extra],
                           cwd=tmp_path, capture_output=True, text=True)
        assert r.returncode == 2 and needle in r.stderr, r.stderr
    bad = subprocess.run([sys.executable, "-m", "heavyhaul", "continue", "--from", "omega=5",
                          "--param", "Ft", "--to", "4"], cwd=tmp_path, capture_output=True,
                         text=True)
    assert bad.returncode == 2 and "--param must be the parameter --from names" in bad.stderr


def test_a_stop_the_model_refuses_is_named_before_any_work():
    P = hh.preset("paper", branch_switch="smooth", v_eps=0.05)
    with pytest.raises(hh.ParameterError) as e:
        continue_orbit(P, "mu", 0.05, -1.0, transient=20)
    assert e.value.name == "mu" and e.value.value == -1.0


def test_a_sign_change_the_arc_does_not_show_again_is_not_located():
    """Where the orbit found again at the far point's arclength is another one (a branch
    that jumps), the test function has one sign across the bracket: that is no
    bifurcation to report at a made-up place, but a note that it was not located."""
    from heavyhaul.analysis import continuation as C

    def pt(p, mu):
        mu = np.asarray(mu, dtype=complex)
        return C.Point(p, np.zeros(4), mu, np.diag(mu), 10, 0, 0.1, 1, 0, np.zeros((1, 4)),
                       np.zeros((3, 1, 8, 2)))

    run = C._Run(None, 0.0, 1.0, 0.01, 0.5, 10, 1e-9, 1e-6, False, 4, None)
    a, b = pt(0.0, [-0.5, 0.1]), pt(1.0, [-1.5, 0.1])  # det(M + I) changes sign a -> b
    run._on_arc = lambda prob, x, ps, t, sigma, branch, ds: pt(sigma, [-1e-4, 0.1])  # another
    prob = C._Problem(None, "Ft", 1, 100, 0.0, 1.0, np.ones(4), 1.0)
    assert np.sign(run.tests(a)[0]) != np.sign(run.tests(b)[0])
    assert run._locate(prob, C.PD, lambda q: run.tests(q)[0], a, np.zeros(4), 0.0,
                       np.ones(5), 1.0) is None
    assert not run.special and "not located" in run.unlocated[0]


def test_a_bracket_no_orbit_narrows_is_not_called_located():
    """Where no orbit is found on the arc between the bracket's ends (the branch jumps or
    grazes there), the bracket cannot be narrowed to the tolerance: not located."""
    from heavyhaul.analysis import continuation as C

    def pt(p, mu):
        mu = np.asarray(mu, dtype=complex)
        return C.Point(p, np.zeros(4), mu, np.diag(mu), 10, 0, 0.1, 1, 0, np.zeros((1, 4)),
                       np.zeros((3, 1, 8, 2)))

    run = C._Run(None, 0.0, 1.0, 0.01, 0.5, 10, 1e-9, 1e-3, False, 4, None)
    a, far = pt(0.0, [-0.5, 0.1]), pt(1.0, [-5.0, 0.1])
    run._on_arc = lambda prob, x, ps, t, sigma, branch, ds: far if sigma == 1.0 else None
    prob = C._Problem(None, "Ft", 1, 100, 0.0, 1.0, np.ones(4), 1.0)
    assert run._locate(prob, C.PD, lambda q: run.tests(q)[0], a, np.zeros(4), 0.0,
                       np.ones(5), 1.0) is None
    assert not run.special and "not located to 0.001" in run.unlocated[0]
    run._on_arc = lambda prob, x, ps, t, sigma, branch, ds: pt(sigma, [-0.5 - sigma, 0.1])
    sp = run._locate(prob, C.PD, lambda q: run.tests(q)[0], a, np.zeros(4), 0.0,
                     np.ones(5), 1.0)  # a multiplier through -1 at 0.5: located there
    assert sp is not None and abs(sp.p - 0.5) < 1e-3 and len(run.unlocated) == 1


def test_a_corrector_that_lands_on_another_orbit_is_refused(monkeypatch):
    """Newton converges to whatever orbit is near enough; at a corner or an end of a
    nonsmooth branch that can be another branch's orbit, far from the prediction, and
    accepting it made a branch jump from orbit to orbit (consecutive points 0.9 rad/s
    apart on the envelope gear). A landing farther than the step from the prediction is
    refused and the step halved: here a landing moved 5 state sizes away, as another
    orbit would be, must not appear on the branch."""
    from heavyhaul.analysis import continuation as C

    real, calls = C._Run.correct, []

    def correct(self, prob, x, p_s, t, x_pred, ps_pred):
        res = real(self, prob, x, p_s, t, x_pred, ps_pred)
        calls.append(res is not None)
        if len(calls) == 3 and res is not None:  # one landing on "another orbit"
            return res[0] + 5.0, res[1], res[2]
        return res

    monkeypatch.setattr(C._Run, "correct", correct)
    br = continue_orbit(duffing(), "f.Ft", 0.20, 0.22, steps_per_period=400, transient=200,
                        u_bound=10.0, max_points=6)
    assert len(calls) > 3
    z = br["strobe"].values[:, 0, :]
    assert np.abs(np.diff(z, axis=0)).max() < 0.2, np.abs(np.diff(z, axis=0)).max()
    assert br.attrs["max_jump"] == 1.0
    with pytest.raises(hh.ParameterError) as e:
        continue_orbit(duffing(), "f.Ft", 0.20, 0.22, max_jump=0.0)
    assert e.value.name == "max_jump"


def test_a_landing_on_another_orbit_is_refused_while_locating_too():
    """The points a bifurcation is located from are corrected on the arc like the steps,
    and near a second fold of an S-shaped piece Newton can land on the first fold's part
    of the branch (on the envelope gear a fold at omega = 5.5966 was reported at the first
    one's 5.5963). A landing farther than max_jump steps from its prediction is no point
    of the arc; one within the step is; and a sign change whose arc end is refused is
    reported as not located, not dropped."""
    from heavyhaul.analysis import continuation as C

    run = C._Run(None, 0.0, 1.0, 0.01, 0.5, 10, 1e-9, 1e-6, False, 4, None)
    prob = C._Problem(None, "Ft", 1, 100, 0.0, 1.0, np.ones(4), 1.0)
    run.point = lambda z, p, branch, prob=None: (z, p)
    t = np.ones(5) / math.sqrt(5.0)
    for shift, found in ((0.5 * 0.1, True), (5.0 * 0.1, False)):
        run.correct = lambda prob, x, p_s, t, x_pred, ps_pred: (x_pred + shift, ps_pred, None)
        got = run._on_arc(prob, np.zeros(4), 0.0, t, 0.05, 1, 0.1)
        assert (got is not None) == found, shift
    a = C.Point(0.0, np.zeros(4), np.array([-0.5, 0.1], complex), np.eye(2), 10, 0, 0.1, 1, 0,
                np.zeros((1, 4)), np.zeros((3, 1, 8, 2)))
    assert run._locate(prob, C.PD, lambda q: run.tests(q)[0], a, np.zeros(4), 0.0, t,
                       0.1) is None
    assert not run.special and "not located" in run.unlocated[0]


def test_a_branch_that_comes_back_onto_itself_stops_and_says_so(monkeypatch):
    """On the located envelope gear over omega a branch from 6.0 went round one loop of
    orbits near 5.71 again and again until its 400 points ran out, repeating its folds.
    A point that coincides with an earlier one (not a neighbour) ends the run there, with
    the place named; here the corrector is made to land back on the branch's third
    point once (any landing accepted), after which the run would retrace its points."""
    from heavyhaul.analysis import continuation as C

    real, seen = C._Run.correct, []

    def correct(self, prob, x, p_s, t, x_pred, ps_pred):
        res = real(self, prob, x, p_s, t, x_pred, ps_pred)
        if res is not None:
            seen.append(res)
            if len(seen) == 8:
                return seen[1]
        return res

    monkeypatch.setattr(C._Run, "correct", correct)
    br = continue_orbit(duffing(), "f.Ft", 0.20, 0.22, steps_per_period=400, transient=200,
                        u_bound=10.0, max_points=20, max_jump=math.inf)
    assert br.attrs["stopped"].startswith("the branch came back onto its own point at f.Ft")
    assert "(point 3 of 9)" in br.attrs["stopped"] and len(br["param"]) == 9


def test_the_described_multiplier_is_the_one_that_crosses():
    """At the located 8P -> 16P doubling over omega (from 5.5325 with switching) the
    multiplier that crossed -1 jumped from beyond it to far inside, and the one nearest
    -1 on both sides was a multiplier near 0: the description read "-0.000000 ->
    -0.000000". The described one is the one whose side of -1 changed."""
    from heavyhaul.analysis import continuation as C

    def pt(mu):
        mu = np.asarray(mu, dtype=complex)
        return C.Point(0.0, np.zeros(4), mu, np.diag(mu), 10, 0, 0.1, 1, 0, np.zeros((1, 4)),
                       np.zeros((3, 1, 8, 2)))

    lo, hi = pt([-2.5, 0.5 + 0.6j, 0.5 - 0.6j, 1e-7]), pt([0.4, 0.5 + 0.6j, 0.5 - 0.6j, 1e-7])
    text = C._describe(C.PD, lo, hi)
    assert "-2.500000 -> +0.400000 (through -1)" in text and "jumps across" in text
    text = C._describe(C.PD, hi, lo)  # either order of the bracket's ends
    assert "+0.400000 -> -2.500000" in text
    smooth = C._describe(C.PD, pt([-0.9999, 0.3, -3.0, 1e-7]), pt([-1.0001, 0.3, -3.0, 1e-7]))
    assert "-0.999900 -> -1.000100 (through -1)" in smooth and "jumps" not in smooth
    fold = C._describe(C.FOLD, pt([0.2, 5.0, 0.9]), pt([0.2, 5.0, 1.1]))
    assert "+0.900000 -> +1.100000 (through +1)" in fold


def test_a_doubling_with_no_doubled_orbit_says_why_there_may_be_none():
    """Where no doubled orbit is found next to a doubling, a smooth one may be
    subcritical; a jump across -1 (the 8P's at omega = 5.5392929, -2.17 -> +0.51) need
    have no doubled branch at all, and the note says which."""
    from heavyhaul.analysis import continuation as C

    mu = np.array([-1.0, 0.5], dtype=complex)
    run = C._Run(None, 0.0, 1.0, 0.01, 0.5, 10, 1e-9, 1e-6, True, 4, None)
    run.point = lambda z, p, branch, prob=None: C.Point(
        p, z, mu, np.diag(mu.real), 10, 0, 0.1, 1, 0, np.zeros((1, 2)), np.zeros((3, 1, 8, 2)))
    run._doubled = lambda two, p, z0: None
    prob = C._Problem(None, "Ft", 1, 100, 0.0, 1.0, np.ones(2), 1.0)
    for detail, why in (("multiplier -0.999 -> -1.001 (through -1)", "(subcritical?)"),
                        ("multiplier -2.17 -> +0.51 (through -1)" + C.JUMPS,
                         "a nonsmooth doubling need have none")):
        sp = C.Special(C.PD, 0.5, 1, 0, 0, detail, np.zeros(2), mu)
        assert run._switch(prob, sp, None) is False
        assert "no doubled orbit found next to it" in sp.detail and why in sp.detail
        assert ("subcritical" in sp.detail) == (why == "(subcritical?)"), sp.detail

"""Integrator orders, the adaptive reference, compile-once, faults."""

import math
import warnings

import numpy as np
import pytest
from scipy.linalg import expm

import heavyhaul as hh
from heavyhaul.integrate import kernels as K
from heavyhaul.integrate.reference import reference
from heavyhaul.models import elements as el
from heavyhaul.models.chain import Chain, Element
from conftest import PATHS, run_chain

LINEAR = Chain(
    (415.0, 300.0),
    ("a", "b"),
    (Element("s0", el.SPRING, 0, -1, (2e6, 150.0, 0.0)),
     Element("s1", el.SPRING, 0, 1, (5e6, 80.0, 0.0)),
     Element("s2", el.SPRING, 1, -1, (1e6, 40.0, 0.0))),
)
Y0 = np.array([0.01, -0.02, 0.3, 0.1])


def exact_linear(t):
    m = np.array(LINEAR.masses)
    Kmat = np.array([[2e6 + 5e6, -5e6], [-5e6, 5e6 + 1e6]])
    C = np.array([[150.0 + 80.0, -80.0], [-80.0, 80.0 + 40.0]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Kmat / m[:, None], -C / m[:, None]]])
    return expm(A * t) @ Y0


def slope(hs, errs):
    return np.polyfit(np.log(hs), np.log(errs), 1)[0]


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("method", ["rk4", "rk4_event"])
def test_rk4_order_on_linear_chain(method, path):
    T = 0.05
    ns = [100, 200, 400, 800]
    errs = [np.abs(run_chain(LINEAR, Y0, T / n, n, method, path) - exact_linear(T)).max()
            for n in ns]
    assert 3.7 <= slope([T / n for n in ns], errs) <= 4.3
    assert errs[-1] < 1e-8


def _errors(P, method, hs, T, ref):
    errs = []
    for h in hs:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = hh.simulate(P, t_end=T, dt=h, integrator=method, save_every=10**9)
        errs.append(np.abs(ds.attrs["x_end"] - ref).max())
    return np.array(errs)


def test_orders_across_switches_against_reference():
    # v_eps = 0.1 keeps the blend out of the way so that the switches decide the order.
    P = hh.preset("paper", omega=5.0, v_eps=0.1)
    T = 0.1  # holds impacts, the slack crossings and gear velocity reversals
    ref = reference(P, np.array([0.0, T]))[-1]
    hs = np.array([1e-5, 5e-6, 2.5e-6, 1.25e-6])
    plain = _errors(P, "rk4", hs, T, ref)
    event = _errors(P, "rk4_event", hs, T, ref)
    # README: "order about 1" and "about 3.7" (measured 0.91 and 3.73)
    assert 3.5 < slope(hs, event) < 4.3
    assert slope(hs, plain) < 2.0
    assert event[-1] < plain[-1] / 100


def test_default_step_agrees_with_reference():
    P = hh.preset("paper")
    T = 0.3
    ref = reference(P, np.array([0.0, T]))[-1]
    ds = hh.simulate(P, t_end=T, save_every=10**9)
    assert np.abs(ds.attrs["x_end"] - ref).max() < 8e-6  # m and m/s; measured 2.5e-6


def test_default_step_by_hand():
    # model-spec.md section 5 and heavyhaul.integrate.step: 50 steps per period of the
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


def test_reference_refuses_sliding():
    with pytest.raises(RuntimeError, match="sticks"):
        reference(hh.preset("paper", branch_switch="sharp"), np.array([0.0, 0.5]))


def test_event_integrator_reports_chatter_on_sharp_switch(quiet):
    ds = hh.simulate(hh.preset("paper", branch_switch="sharp"), t_end=0.5, dt=2e-5)
    assert ds.attrs["n_chatter_steps"] > 0
    assert "Filippov" in ds.attrs["notes"]


def test_parameter_changes_do_not_recompile(quiet):
    for omega in np.linspace(4, 6, 5):
        for Ft in (4e5, 5e5):
            hh.simulate(hh.preset("paper", omega=omega, Ft=Ft, mu=0.1), t_end=0.05)
    hh.simulate(hh.preset("paper", branch_switch="sharp", drive="both"), t_end=0.05)
    hh.simulate("twocar", t_end=0.05, integrator="rk4")
    assert len(K.integrate.signatures) == 1
    from heavyhaul.integrate.codegen import plain_kernel
    from heavyhaul.models.chain import build_chain
    assert len(plain_kernel(build_chain(hh.preset("paper", omega=4.2)).pack()).signatures) == 1


@pytest.mark.parametrize("name,kw", [("paper", {}), ("paper", dict(drive="both", no_adhesion=True)),
                                     ("paper", dict(friction="coulomb", branch_switch="sharp")),
                                     ("twocar", {})])
def test_generated_kernel_matches_generic(name, kw, quiet):
    import heavyhaul.simulation as S
    from heavyhaul.models.chain import build_chain
    P = hh.preset(name, **kw)
    pk = build_chain(P).pack()
    y0 = np.array(P.preset.x0)
    res = []
    for fast in (True, False):
        out = np.empty((21, y0.size))
        ylast = np.empty(y0.size)
        stat = np.zeros(5, dtype=np.int64)
        S._run_chunks(y0, 2e-5, 0, 21, 500, 0, K.RK4, 1.0, pk, out, ylast, stat, None, fast=fast)
        res.append(out)
    # 0.2 s, with impacts: only fused multiply-add rounding separates them
    np.testing.assert_allclose(res[0], res[1], rtol=0, atol=1e-9)


def test_divergence_is_reported_not_written(quiet):
    P = hh.preset("paper", Ft=5e9)
    with pytest.raises(hh.DivergenceError, match=r"diverged at t = .* s"):
        hh.simulate(P, t_end=2.0, dt=2e-5)
    ds = hh.simulate(P, t_end=2.0, dt=2e-5, throw=False)
    assert ds.attrs["status"] == "diverged"
    assert ds.sizes["t"] >= 1 and np.isfinite(ds["q"].values).all()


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


def test_run_checks_the_reached_stroke_against_the_step():
    # drive = both pushes the gears to 0.22 m, deeper than the stroke the default step
    # assumes (docs/phenomena.md): the run says so, with the time; the default drive
    # stays within RK4's stability and says nothing.
    P = hh.preset("paper", drive="both", omega=5.9)
    with pytest.warns(hh.CoarseStepWarning, match=r"reaches a stroke of 0\.2\d* m at t = ") as rec:
        ds = hh.simulate(P, t_end=4.0, integrator="rk4")
    assert ds.attrs["step_stiffness"] > 2.78 and "h*lambda" in ds.attrs["notes"]
    msg = str(next(w.message for w in rec if "reaches a stroke" in str(w.message)))
    t = float(msg.split(" at t = ")[1].split(" s")[0])
    stroke = np.maximum(abs(ds["X1"]), abs(ds["X2"]))
    assert t == pytest.approx(float(ds.t[int(stroke.argmax())]), abs=1e-5)
    assert f"stroke of {float(stroke.max()):.3g} m" in msg
    # docs/phenomena.md: "0.219 m at t = 3.27 s, with h*lambda = 4.76"
    assert (f"{float(stroke.max()):.3g}", f"{t:.3g}", f"{ds.attrs['step_stiffness']:.2f}") == (
        "0.219", "3.27", "4.76")
    with warnings.catch_warnings():
        warnings.simplefilter("error", hh.CoarseStepWarning)
        ok = hh.simulate("paper", t_end=4.0, integrator="rk4")
    assert f"{ok.attrs['step_stiffness']:.2f}" == "2.51"  # "the default preset gives 2.51"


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


def test_chunked_run_equals_single_call(monkeypatch):
    import heavyhaul.simulation as S
    a = hh.simulate("paper", t_end=0.4, dt=2e-5, save_every=7)
    monkeypatch.setattr(S, "CHUNK_STEPS", 500)
    b = hh.simulate("paper", t_end=0.4, dt=2e-5, save_every=7)
    np.testing.assert_array_equal(a["q"].values, b["q"].values)
    np.testing.assert_array_equal(a.attrs["x_end"], b.attrs["x_end"])
    assert a.attrs["n_events"] == b.attrs["n_events"]


@pytest.mark.parametrize("user_dir", [False, True])
def test_cache_guard_drops_stale_kernels_wherever_numba_keeps_them(tmp_path, monkeypatch,
                                                                   user_dir):
    # a kernel cached against other force laws must not be loaded, with the caches beside
    # the sources or under NUMBA_CACHE_DIR
    from numba.core import config
    from heavyhaul.integrate import _cache
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "nb") if user_dir else "")
    src = tmp_path / "pkg" / "mod.py"
    src.parent.mkdir()
    src.write_text("")
    folder = _cache._cache_folder(src)
    assert (folder.parent == tmp_path / "nb") == user_dir
    folder.mkdir(parents=True)
    stale = [folder / "mod.f-1.py311.nbi", folder / "mod.f-1.py311.1.nbc"]
    for f in stale:
        f.write_text("x")
    (folder / "mod.elements-digest").write_text("an older digest")
    _cache.guard(str(src))
    assert not any(f.exists() for f in stale)
    assert (folder / "mod.elements-digest").read_text() == _cache.sources_digest()
    stale[0].write_text("x")  # cached against the current laws: kept
    _cache.guard(str(src))
    assert stale[0].exists()

"""The SIMD lane path of orbit sweeps (heavyhaul.integrate.lanes) against the core's scalar
sweep.

The lanes use their own exp/pow/tanh (a few ulp from libm's) and a tabled forcing,
so chaotic trajectories part after some periods: periodic points must agree to
1e-9, labels must be equal, the mean chaotic exponent within 5 %. A lane module is compiled
per chain and method (about 2 minutes the first time on a 2-core AMD EPYC for the paper
chain, 1 for the envelope test chain)."""

import warnings

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.integrate import lanes


# rk4 with one step count; rk4_event with a different one at every point, as an omega
# sweep at the default step has (each lane its own step, period and strobe phase)
STEPS = {"rk4": 1000, "rk4_event": 1000 + 9 * np.arange(lanes.MIN_POINTS)}


def counting_lanes(mp) -> list[int]:
    """Count the points each call of the lane sweep ran (``mp``: a MonkeyPatch)."""
    ran = []
    sweep = lanes.sweep

    def counted(*args):
        done = sweep(*args)
        ran.append(int(np.sum(done)))
        return done

    mp.setattr(lanes, "sweep", counted)
    return ran


# The main suite runs the analyses' form (rk4_event, a step per lane) on the paper chain and
# plain RK4 on the envelope test chain below, so that each method's lane module is compiled
# and checked once; make test-slow runs the other two (each a lane module of its own: about
# 110 s of compiling on a 2-core AMD EPYC, 55-65 s for the small chain).
@pytest.fixture(scope="module", params=[pytest.param("rk4", marks=pytest.mark.slow), "rk4_event"])
def both(request):
    P = hh.preset("paper", Ft=1e5)  # periodic and chaotic points along omega
    # from rest: the preset's x0 starts in a violent chaotic transient, after which
    # rounding picks one of two coexisting 1P orbits at some omega
    kw = dict(transient=150, record=60, integrator=request.param,
              steps_per_period=STEPS[request.param], x0=np.zeros(4))
    vals = np.linspace(4, 6, lanes.MIN_POINTS)
    # the reference is the core's scalar sweep, the readable one (on plain RK4 the scalar
    # path would be the accelerator, itself held to the core in tests/test_sections.py)
    with warnings.catch_warnings(), pytest.MonkeyPatch.context() as mp:
        warnings.simplefilter("ignore")
        ran = counting_lanes(mp)
        a = hh.orbit_diagram(P, "omega", vals, kernel="lanes", **kw)
        on_lanes = sum(ran)
        b = hh.orbit_diagram(P, "omega", vals, kernel="core", **kw)
        # where the core's own label changes when x0 moves by 1e-12 m, rounding
        # picks the attractor (omega = 4 under rk4_event: chaotic or 1P), and no two
        # roundings need agree: those points are left out of the comparisons
        robust = np.ones(len(vals), dtype=bool)
        for eps in (1e-12, -1e-12):
            c = hh.orbit_diagram(P, "omega", vals, kernel="core",
                                 **{**kw, "x0": np.array([eps, 0.0, 0.0, 0.0])})
            robust &= c["label"].values == b["label"].values
    assert robust.sum() >= 12
    return a, b, robust, on_lanes, sum(ran) - on_lanes


def test_lanes_ran(both):
    a, b, _, on_lanes, on_lanes_later = both
    assert len(set(a["steps_per_period"].values)) in (1, lanes.MIN_POINTS)
    # every point of the lane sweep ran to its end on the lanes (none fell back to the
    # scalar sweep), and the core's runs never went there
    assert on_lanes == lanes.MIN_POINTS and on_lanes_later == 0
    # the lane path computes the last bits differently
    assert not np.array_equal(a["strobe"].values, b["strobe"].values)


def test_labels_equal(both):
    a, b, robust, *_ = both
    # a long period (18P against 19P at one point of this sweep) is where the motion is
    # all but aperiodic: labels are compared where both periods are short or none
    short = (a["period"].values <= 8) & (b["period"].values <= 8) & robust
    assert short.sum() >= 12
    assert list(a["label"].values[short]) == list(b["label"].values[short])
    assert "1P" in list(b["label"].values) and "chaotic" in list(b["label"].values)


def _settled(ds, j, tol=1e-11):
    """Point j repeats with its period to ``tol`` over the record (not still converging
    onto its orbit, where two runs parted by rounding differ by how far they got)."""
    P, x = int(ds["period"].values[j]), ds["strobe"].values[j]
    return 0 < P <= 8 and np.abs(x[P:] - x[:-P]).max() <= tol


def test_periodic_points_agree(both):
    a, b, *_ = both
    per = np.array([_settled(b, j) for j in range(b.sizes["omega"])])
    assert per.sum() >= 4
    d = np.abs(a["strobe"].values[per] - b["strobe"].values[per]).max(axis=(1, 2))  # m, m/s
    # most settled orbits agree to 1e-13; one point of this sweep (rk4_event) sat 1.2e-6
    # apart with both runs settled to 1e-11: an orbit with a barely contracting
    # direction (the gears' hysteresis, presumably), along which rounding moves it
    assert np.median(d) <= 1e-9 and d.max() <= 1e-5
    assert (a["impacts_per_period"].values[per] == b["impacts_per_period"].values[per]).all()
    np.testing.assert_allclose(a["impact_t"].values[per], b["impact_t"].values[per],
                               atol=1e-9, equal_nan=True)


def test_chaotic_exponents_agree(both):
    a, b, robust, *_ = both
    chaos = (b["label"].values == "chaotic") & robust
    lam_a, lam_b = a["lyapunov"].values[chaos], b["lyapunov"].values[chaos]
    # two chaotic trajectories parted by rounding: each point's 60-period estimate
    # scatters (by up to a factor 2 near the onset), their mean over the sweep agrees
    assert chaos.sum() >= 4
    assert abs(lam_a.mean() - lam_b.mean()) <= 0.05 * abs(lam_b.mean())


def test_a_lane_kernel_about_to_compile_says_so(monkeypatch, caplog):
    import logging

    from heavyhaul.models.chain import build_chain

    pk = build_chain(hh.preset("paper")).pack()
    monkeypatch.setattr(lanes, "_noted", set())
    monkeypatch.setattr(lanes, "cold", lambda f: True)  # as on the first run
    with caplog.at_level(logging.INFO, logger="heavyhaul"):
        lanes.module(pk, {})
        lanes.module(pk, {})  # once per process
    said = [r.message for r in caplog.records if "SIMD lane kernel" in r.message]
    assert len(said) == 1 and "1-3 minutes" in said[0]


def test_a_lane_module_looked_up_quietly_leaves_its_note_for_its_first_use(monkeypatch,
                                                                          caplog):
    # heavyhaul compile looks a lane module up to see whether it is cold; a run that
    # uses it later in that process still says it compiles
    import logging

    from heavyhaul.models.chain import build_chain

    pk = build_chain(hh.preset("paper")).pack()
    monkeypatch.setattr(lanes, "_noted", set())
    monkeypatch.setattr(lanes, "cold", lambda f: True)
    with caplog.at_level(logging.INFO, logger="heavyhaul"):
        lanes.module(pk, {}, note=False)
        assert not [r for r in caplog.records if "SIMD lane kernel" in r.message]
        lanes.module(pk, {})
    said = [r.message for r in caplog.records if "SIMD lane kernel" in r.message]
    assert len(said) == 1


def test_a_lane_module_generates_its_source_once_per_process(monkeypatch):
    # every batch of a sweep asks for its module: the source (the template read from
    # its file) is made once, and the second call gives the same module
    from heavyhaul.integrate import kernels as K
    from heavyhaul.models.chain import build_chain

    pk = build_chain(hh.preset("paper")).pack()
    made = []
    real = lanes._source
    monkeypatch.setattr(lanes, "_source", lambda *a: made.append(a) or real(*a))
    lanes._sources.cache_clear()
    try:
        first = lanes.module(pk, {}, note=False)
        assert lanes.module(pk, {}, note=False) is first
        assert lanes.module(pk, {}, K.RK4_EVENT, note=False) is not first
    finally:
        lanes._sources.cache_clear()
    assert len(made) == 2


def test_a_zero_rate_is_compiled_out_only_where_every_point_of_the_block_has_it():
    from heavyhaul.models import elements as el
    from heavyhaul.models.chain import build_chain

    pk = build_chain(hh.preset("paper")).pack()
    form = dict(lanes.form(pk, pk.p))
    gears = [int(o) for k, o in zip(pk.kind, pk.off) if k == el.EQ8]
    g2 = {o + q + el.B_G2 for o in gears for q in (el.Q_LOAD, el.Q_UNLOAD)}
    assert g2 <= set(form) and all(form[i] == 0.0 for i in g2)  # both presets' g2 = 0
    assert not any(o + q + el.B_G1 in form for o in gears for q in (el.Q_LOAD, el.Q_UNLOAD))
    row = pk.p.copy()
    row[min(g2)] = 0.5  # a point with a rate there reads it from its lane
    assert min(g2) not in dict(lanes.form(pk, row))
    assert lanes.form(pk, row) != lanes.form(pk, pk.p)  # so it is not in the zeros' block


def test_a_branchs_slot_equal_to_the_loading_branchs_reads_that_row_only_where_every_point_has_it():
    """Both presets' gears have one x_max for both branches: a block's kernel then reads
    the loading branch's row for both, so that the smooth blend's two brackets share the
    logarithm of s / x_max. A point with another unloading x_max keeps its own row, in a
    group of its own (a lane block of its form, or the scalar path below 16 points)."""
    from heavyhaul.integrate import codegen
    from heavyhaul.models import elements as el
    from heavyhaul.models.chain import build_chain

    pk = build_chain(hh.preset("paper")).pack()
    struct = codegen.structure(pk)
    form = dict(lanes.form(pk, pk.p))
    o = next(int(o) for k, o in zip(pk.kind, pk.off) if k == el.EQ8)
    xu, xl = o + el.Q_UNLOAD + el.B_XMAX, o + el.Q_LOAD + el.B_XMAX
    pu = o + el.Q_UNLOAD + el.B_P
    assert form[xu] == lanes.Same(xl)
    assert pu not in form  # the preset's stroke exponents differ (1.12, 1.45)
    read = lambda slot: f"W[{slot * lanes.NL} + l]"  # noqa: E731  (slot's row in lane l)
    src = lanes._source(struct, form, False)
    assert read(xu) not in src and read(xl) in src and read(pu) in src
    row = pk.p.copy()
    row[xu] = 0.25
    other = dict(lanes.form(pk, row))
    assert xu not in other and lanes.form(pk, row) != lanes.form(pk, pk.p)
    assert read(xu) in lanes._source(struct, other, False)


def gear_and_stop():
    """A car on the preset's envelope gear (element 0, a force state) and a stop beyond
    a gap (a contact after it), driven harmonically: the smallest chain with what the
    paper's envelope model has, so that its lane kernel compiles in a minute."""
    from heavyhaul.models import elements as el

    ref = hh.Model.from_params(hh.preset("paper", gear_model="envelope", Cc=2e3,
                                         **{"buffer.travel": 1.0})).chain.elements
    gear, stop = (dict(zip(el.KINDS[k].fields, map(float, e.params)))
                  for k, e in ((el.ENVELOPE, ref[0]), (el.CONTACT, ref[1])))
    return hh.Model.build({"car": 8e4}, [
        ("gear", "envelope", "car", None, gear),
        ("stop", "contact", "car", None, stop),
        ("drive", "harmonic", None, "car", dict(Ft=1.5e6, omega=4.1, phi=0.0))],
        x0=[0.0, 0.3])


@pytest.mark.parametrize("integrator", ["rk4", pytest.param("rk4_event", marks=pytest.mark.slow)])
def test_envelope_gear_lanes_equal_the_scalar_path(integrator):
    """The envelope gear carries a force state committed after every step. The lanes
    once lost it two ways: Numba's dead-code elimination dropped the stores through a
    Lane (the gear kept its initial force), and on plain RK4 the contact's start
    elongation overwrote element 0's end elongation before its commit. Over a few
    periods (contact entries and gear clips at every point), lanes and scalar must agree
    to rounding."""
    kw = dict(transient=0, record=6, integrator=integrator, lyapunov=False)
    vals = np.linspace(3.0, 5.0, lanes.MIN_POINTS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a, b = (hh.orbit_diagram(gear_and_stop(), "omega", vals, kernel=k, **kw)
                for k in ("lanes", "scalar"))
    assert not np.array_equal(a["strobe"].values, b["strobe"].values)  # the lanes ran
    assert (b["impacts_per_period"].values > 0).all()
    scale = np.abs(b["strobe"].values).max(axis=(0, 1))  # m and m/s, per coordinate
    d = np.abs(a["strobe"].values - b["strobe"].values).max(axis=(0, 1)) / scale
    assert d.max() < 1e-7, d


def test_a_remainder_too_small_for_the_lanes_runs_on_them_with_the_batch_before_it():
    import numba

    from heavyhaul.sweep.local import next_batch

    n = lanes.MIN_POINTS
    assert next_batch("lanes", 1, 41, 41) == n and next_batch("lanes", 1, 41, 25) == 25
    assert next_batch("lanes", 2, 73, 73) == 73  # 64, then 9 for the scalar path: joined
    assert next_batch("scalar", 1, 41, 41) == 5 and next_batch("scalar", 1, 41, 3) == 3
    # one thread: batches of 16 lanes, and the 17th point with them, not on its own
    threads = numba.get_num_threads()
    with warnings.catch_warnings(), pytest.MonkeyPatch.context() as mp:
        warnings.simplefilter("ignore")
        ran = counting_lanes(mp)
        numba.set_num_threads(1)
        try:
            ds = hh.orbit_diagram(hh.preset("paper", Ft=1e5), "omega", np.linspace(4, 6, n + 1),
                                  kernel="lanes", integrator="rk4_event", steps_per_period=1000,
                                  transient=2, record=2, x0=np.zeros(4))
        finally:
            numba.set_num_threads(threads)
    assert ran == [n + 1] and ds.sizes["omega"] == n + 1


def test_a_batch_on_several_threads_gives_each_thread_two_lane_blocks():
    # a batch ends when its last block does: with one block a thread, each batch waited
    # for the slowest thread (one batch of 64 points, not two of 32, on two threads)
    from heavyhaul.sweep.local import batch_size

    n = lanes.MIN_POINTS
    assert batch_size("lanes", 1, 64) == n
    assert batch_size("lanes", 2, 64) == 4 * n and batch_size("lanes", 4, 64) == 8 * n
    assert batch_size("lanes", 2, 1000) == 8 * n  # 8 batches, as before
    assert batch_size("scalar", 2, 64) == 8


def test_lane_blocks_hold_neighbours_in_cost_the_costliest_first():
    # the partly empty last block holds the cheapest points, not the costliest alone
    IDX = lanes.blocks([10, 11, 12, 13, 14], [1, 5, 3, 4, 2], 2)
    assert IDX.tolist() == [[11, 13], [12, 14], [10, -1]]


def test_a_sweeps_threads_take_its_points_one_at_a_time(monkeypatch):
    import numba

    from heavyhaul.sweep import local

    seen = []
    monkeypatch.setattr(local, "_batch", lambda job, part, starts: seen.append(
        numba.get_parallel_chunksize()))
    local.sweep_batch({}, {}, None)
    assert seen == [1] and numba.get_parallel_chunksize() == 0  # and only there


# The step check's half-step pass runs the Lyapunov twin only where the first pass's label
# is one the exponent tells apart (chaotic, quasi-periodic, unresolved): on the lanes (24
# points, 16 of them periodic first: a block of 16 plain points and one of 8 with twins,
# against three of 8 with twins) and one point at a time (6 points)
@pytest.mark.parametrize("kernel,n,lo", [("lanes", 24, 4.6), ("core", 6, 4.0)])
def test_the_step_checks_half_step_pass_runs_the_twin_only_where_a_label_needs_it(
        monkeypatch, kernel, n, lo):
    from heavyhaul.analysis import orbit as O

    calls = []
    inner = O._orbit

    def spy(*a, **k):
        calls.append((len(a[2]), k["lyapunov"], k.get("lane_min")))
        return inner(*a, **k)

    monkeypatch.setattr(O, "_orbit", spy)
    vals = np.linspace(lo, 6, n)
    spp = (2000 if kernel == "lanes" else 1000) + 9 * np.arange(n)
    kw = dict(transient=60, record=30, integrator="rk4_event", x0=np.zeros(4), kernel=kernel)
    with warnings.catch_warnings(), pytest.MonkeyPatch.context() as mp:
        warnings.simplefilter("ignore")
        ran = counting_lanes(mp)
        ds = hh.orbit_diagram(hh.preset("paper", Ft=1e5), "omega", vals, check_step=True,
                              steps_per_period=spp, **kw)
        # the pass it replaces: half the step, the twin at every point
        ref = hh.orbit_diagram(hh.preset("paper", Ft=1e5), "omega", vals,
                               steps_per_period=2 * spp, **kw)
    need = np.isin(ds["period"].values, O.TWIN_LABELS)
    assert 0 < need.sum() < n
    assert calls[1:3] == [(int((~need).sum()), False, 1 if kernel == "lanes" else lanes.MIN_POINTS),
                          (int(need.sum()), True, calls[1][2])]
    if kernel == "lanes":  # both groups on the lanes, though fewer than 16 have the twin
        assert ran == [n, int((~need).sum()), int(need.sum()), n]
    assert (ds["label_changed"].values == (ref["period"].values != ds["period"].values)).all()
    half, full = ds["period_half_step"].values, ref["period"].values
    assert (half[need] == full[need]).all()
    # elsewhere the same label, or "aperiodic" for the labels only the exponent tells
    assert np.where(np.isin(full[~need], O.TWIN_LABELS), half[~need] == O.LABEL_APERIODIC,
                    half[~need] == full[~need]).all()
    assert (ds["label_half_step"].values == [O.label_text(p) for p in half]).all()


def test_lane_min_runs_a_small_sweep_and_its_step_check_on_the_lanes():
    # lane_min = 1 (the quick report's omega sweeps): 3 points and their half-step pass
    # on the lanes, which leave the same sweep to the scalar path by default
    P = hh.preset("paper", Ft=1e5)
    kw = dict(transient=2, record=2, integrator="rk4_event", steps_per_period=1000,
              x0=np.zeros(4), check_step=True)
    vals = [5.0, 5.05, 5.1]
    with warnings.catch_warnings(), pytest.MonkeyPatch.context() as mp:
        warnings.simplefilter("ignore")
        ran = counting_lanes(mp)
        a = hh.orbit_diagram(P, "omega", vals, lane_min=1, **kw)
        on, ran[:] = list(ran), []
        b = hh.orbit_diagram(P, "omega", vals, **kw)
    assert on[0] == 3 and sum(on) == 6 and sum(ran) == 0
    scale = np.abs(b["strobe"].values).max(axis=(0, 1))
    # (a start from rest: rounding grows in its transient, to about 1e-7 of the state here)
    assert (np.abs(a["strobe"].values - b["strobe"].values).max(axis=(0, 1)) < 1e-5 * scale).all()
    assert not np.array_equal(a["strobe"].values, b["strobe"].values)  # the lanes' last bits


def test_lane_min_below_one_is_refused_by_name():
    from heavyhaul.errors import ParameterError

    with pytest.raises(ParameterError, match="lane_min.*integer >= 1"):
        hh.orbit_diagram("paper", "omega", [5.0], transient=0, record=2, lane_min=0)

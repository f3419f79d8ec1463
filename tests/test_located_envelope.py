"""The envelope gear with its lock/clip transitions located as events
(``gear_model = "envelope_located"``): its trajectory converges at RK4's order, its
tangent is the derivative of its flow across the transitions (the exit at the cusp of the
rate factor included), and the paths that cannot take it say so or pass it on."""

import math

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.analysis import periodic as po
from heavyhaul.integrate import kernels as K
from heavyhaul.integrate import lanes
from heavyhaul.models import elements as el

E = {"buffer.travel": 1.0, "Cc": 2e3, "omega": 4.1}


def _toy(K_lock, g3=1.0, phi=0.0, x0=(0.0, 0.0)):
    """One unit mass on a located envelope gear with linear envelopes (loading 2 N/m,
    unloading 0.5 N/m, times the rate factor exp(-g3 |w|)), a weak spring-damper and a
    harmonic force of 1 N at 1 rad/s."""
    br = dict(F0=0.0, F1=0.0, F2=0.0, F3=0.0, g1=0.0, g2=0.0, xmax=1.0, p=1.0)
    gear = {**{f"loading.{k}": v for k, v in br.items()}, "loading.F4": 2.0,
            **{f"unloading.{k}": v for k, v in br.items()}, "unloading.F4": 0.5,
            "g3": g3, "vmax": 1.0, "r": 1.0, "switch": 0.0, "v_eps": 0.01, "travel": 10.0,
            "K_solid": 0.0, "K_lock": K_lock}
    return hh.Model.build({"m": 1.0}, [
        ("gear", "envelope_located", "m", None, gear),
        ("damp", "spring", "m", None, dict(k=0.3, c=0.05, k3=0.0)),
        ("drive", "harmonic", None, "m", dict(Ft=1.0, omega=1.0, phi=phi))], x0=list(x0))


def _fd(S, z, periods, step0, rel):
    """Central differences of the flow in every coordinate (unit scale: the toy's)."""
    J = np.zeros((len(z), len(z)))
    for j in range(len(z)):
        zp, zm = z.copy(), z.copy()
        zp[j] += rel
        zm[j] -= rel
        J[:, j] = (S.run(zp, periods, step0=step0, tangent=False)[0].z
                   - S.run(zm, periods, step0=step0, tangent=False)[0].z) / (2 * rel)
    return J


def test_located_transitions_converge_at_rk4s_order_where_the_stepped_gear_does_not():
    """Three periods from rest at omega = 4.1 with the envelope gear: the located gear's
    end state converges at about fourth order (measured differences 4.0e-4, 2.5e-5,
    1.8e-6 m/s at 20000-160000 steps a period); the stepped gear's does not converge
    (3.3e-3 to 4.0e-3 between 5000 and 40000)."""
    ends = {}
    for gm in ("envelope", "envelope_located"):
        m = hh.preset("paper", gear_model=gm, **E)
        ends[gm] = [po.flow_map(m, periods=3, steps_per_period=n, tangent=False).z[:4]
                    for n in (20000, 40000, 80000)]
    d = {gm: [np.abs(z[i] - z[i + 1]).max() for i in range(2)] for gm, z in ends.items()}
    assert d["envelope_located"][0] / d["envelope_located"][1] > 8  # order 3 or more
    assert d["envelope_located"][1] < 1e-4
    assert d["envelope"][1] > 10 * d["envelope_located"][1]


def test_plain_rk4_takes_the_located_gear_as_the_stepped_one():
    """Without events the located gear is the stepped gear, bit for bit: its natural law
    is the clip, its state committed after every step."""
    runs = [hh.simulate(hh.preset("paper", gear_model=gm, Ft=2e6), t_end=2.0, dt=2e-5,
                        integrator="rk4") for gm in ("envelope", "envelope_located")]
    for v in runs[0].data_vars:
        assert np.array_equal(runs[0][v].values, runs[1][v].values), v


def test_tangent_equals_finite_differences_across_lock_and_clip_transitions():
    """A period of the toy from a locked state, four transitions inside (measured: 8e-8
    of the matrix's largest entry at 8000 steps a period)."""
    m = _toy(1e3)
    S = po.Setup(m, 8000, 0.0, 100.0)
    z = S.settle(S.start(), 30)
    _, rows = S.run(z, 1, tangent=False, every=1)
    p = np.array(m.chain.elements[0].params)
    margin = [min(r[2] - lo, hi - r[2]) / (hi - lo)
              for r in rows for lo, hi in [el.envelope_bounds(p, 0, r[0], r[1])]]
    i = int(np.argmax(margin))
    assert margin[i] > 0.3  # locked, well inside the band
    z1, step0 = rows[i], S.npre + i + 1
    fl = S.run(z1, 1, step0=step0)[0]
    assert fl.events == 4
    J = _fd(S, z1, 1, step0, 1e-6)
    assert np.abs(fl.matrix - J).max() < 1e-6 * np.abs(J).max()


def test_an_exit_at_the_envelopes_cusp_takes_the_crossing_times_term():
    """Locked just above the unloading envelope, moving in at -0.05 m/s and slowing: the
    rising envelope (its rate factor grows as |w| falls) catches the locked force, and
    the gear leaves it at w = 0, the cusp of ``exp(-g3 |w|)``, where the exit function
    jumps through zero. There the locked and the envelope's rates differ, and the new
    anchor's derivative has a term in the crossing time (measured: 1e-6 with it, 2.9e-2
    without)."""
    m = _toy(1e3, phi=math.pi / 2, x0=(0.5, -0.05))
    S = po.Setup(m, 20000, 0.0, 100.0)
    z = np.array([0.5, -0.05, 0.26, 0.5])
    span = 0.3 / (2 * math.pi)
    fl = S.run(z, span, step0=0)[0]
    lock_to_lower = fl.surfaces[0][0, el.LOCK, 1]
    lower_to_lock = fl.surfaces[0][0, el.ON_LOWER, 0]
    assert lock_to_lower == 1 and lower_to_lock == 1
    J = _fd(S, z, span, 0, 1e-6)
    assert np.abs(fl.matrix - J).max() < 1e-5 * np.abs(J).max()


def test_the_lanes_pass_the_located_gear_to_the_scalar_path():
    pk = hh.Model.from_params(hh.preset("paper", gear_model="envelope_located")).chain.pack()
    assert not lanes.usable(pk, K.RK4_EVENT)
    assert lanes.usable(hh.Model.from_params(hh.preset("paper", gear_model="envelope"))
                        .chain.pack(), K.RK4_EVENT)


def test_an_orbit_sweep_integrates_the_located_gear_as_the_flow_map_does():
    """The sweep's scalar path and the variational flow take the same event steps: the
    first strobe point after 5 transient periods is the flow map's after 6, bit for bit."""
    P = hh.preset("paper", gear_model="envelope_located", **E)
    ds = hh.orbit_diagram(P, "omega", [4.0, 4.1], transient=5, record=3, lyapunov=False)
    assert list(ds["status"].values) == ["ok", "ok"]
    assert np.array_equal(ds["strobe"].values[1, 0],
                          po.flow_map(P, periods=6, tangent=False).z[:4])


@pytest.mark.parametrize("integrator", ["dp5"])
def test_the_adaptive_paths_refuse_it_by_name(integrator):
    with pytest.raises(hh.ParameterError, match="envelope_located"):
        hh.orbit_diagram(hh.preset("paper", gear_model="envelope_located", **E), "omega",
                         [4.1], transient=2, record=2, integrator=integrator)



def test_continuation_reads_the_located_gears_edges_apart_from_grazings():
    """While the gears ring locked, touches of an envelope come and go between most pairs
    of continuation points (33 of 51 intervals of the Cc cascade at omega = 4.1), so
    their crossings are not read as grazings; the contact's are. A multiplier that jumps
    across -1 names the surfaces whose crossings changed."""
    from types import SimpleNamespace

    from heavyhaul.analysis.continuation import Point, _changed, _jumping

    model = hh.Model.from_params(hh.preset("paper", gear_model="envelope_located"))
    kinds = [e.kind for e in model.chain.elements]
    prob = SimpleNamespace(model=model)
    counts = np.ones((3, len(kinds), 8, 2))
    kept = _jumping(prob, counts[0])
    for i, k in enumerate(kinds):
        assert kept[i].any() == (not el.BRANCH_STATE[k]), el.KIND_NAMES[k]
    more = counts.copy()
    more[0, 0, el.ON_UPPER, 0] = 2
    lo, hi = (Point(3800.0, np.zeros(8), np.zeros(8), np.eye(8), 80, 0, 1.0, 1, 0,
                    np.zeros((1, 8)), c) for c in (counts, more))
    assert "buffer_L the exit from the upper envelope 1 -> 2" in _changed(prob, lo, hi)

"""Every sweep result the README and docs/phenomena.md quote, rerun and compared.

Each claim is the command written next to it in the docs, as the Python call it
makes, with the labels (and exponents) the docs state. The long ones are marked
slow and run by ``make test-slow`` (minutes each on 2 cores: the docs give their
times); a claim's id is cited beside it in the docs. Labels of a sweep are compared
point by point: a change in the model, the step rule or the classifier that moves a
documented result fails here, and the doc must then be brought up to date.
"""

from __future__ import annotations

import numpy as np
import pytest

import heavyhaul as hh
from heavyhaul.analysis.orbit import orbit_diagram

E = {"gear_model": "envelope", "buffer.travel": 1.0, "Cc": 2e3}  # docs/phenomena.md's $E
E2 = {"gear_model": "envelope", "buffer.travel": 1.0, "omega": 4.1}  # its $E2


def grid(lo, hi, n):
    return np.round(np.linspace(lo, hi, n), 10)


def labels_at(ds, param):
    return {round(float(v), 6): str(lb) for v, lb in zip(ds[param].values, ds["label"].values)}


def expect_labels(ds, param, expected: dict, default: str | None = None):
    """Labels at the given values; every other point ``default`` (if given)."""
    got = labels_at(ds, param)
    want = {round(float(v), 6): lb for v, lb in expected.items()}
    wrong = {v: (got[v], want.get(v, default)) for v in got
             if (v in want or default is not None) and got[v] != want.get(v, default)}
    assert not wrong, f"value: (label found, label documented) {wrong}"


def rule_steps(preset_kw, values, preset="paper"):
    """The step rule's steps per period at each omega, before a sweep refines them."""
    from heavyhaul.integrate.step import default_step
    out = []
    for w in values:
        m = hh.Model.from_params(hh.preset(preset, **{**preset_kw, "omega": float(w)}))
        out.append(round(2 * np.pi / m.omega / default_step(m.chain, m.drive)))
    return np.array(out)


def run(preset_kw=None, param="omega", values=(), preset="paper", quiet=True, **kw):
    import warnings
    P = hh.preset(preset, **(preset_kw or {}))
    with warnings.catch_warnings():
        if quiet:
            warnings.simplefilter("ignore", hh.CoarseStepWarning)
            warnings.simplefilter("ignore", hh.ModelWarning)
        return orbit_diagram(P, param, np.asarray(values, float), **kw)


# ----------------------------------------------------------------------------------------
# Quick claims (seconds): part of `make test`.

@pytest.mark.slow  # 47-63 s of a 2-core CI run: the claim is checked by make test-slow
def test_readme_default_model_is_1P_over_4_to_6():
    # README "Analysis": `heavyhaul orbit-diagram --range 4:6 --n 8 --transient 30 --record 30`
    ds = run(values=np.linspace(4, 6, 8), transient=30, record=30)
    assert list(ds["label"].values) == ["1P"] * 8
    lam = ds["lyapunov"].values
    assert (round(lam.max(), 1), round(lam.min(), 1)) == (-2.0, -3.1)  # "-2.0 to -3.1 1/s"


@pytest.mark.slow  # 2.4 minutes of a CI run's 21: the claim is checked by make test-slow
def test_readme_sharp_switch_at_2000_steps_is_aperiodic_everywhere():
    # README "Analysis" / make bench: 64 omega in [4, 6], 2000 steps per period, 100 + 50
    # periods, sharp switch, plain RK4: aperiodic strobe points at every frequency
    ds = run({"branch_switch": "sharp"}, values=np.linspace(4, 6, 64), transient=100, record=50,
             integrator="rk4", steps_per_period=2000, lyapunov=False)
    assert set(ds["label"].values) == {"aperiodic"}


# ----------------------------------------------------------------------------------------
# Long claims: `make test-slow`.

slow = pytest.mark.slow

CLAIMS = {
    # README "Analysis": the envelope gear at the default Cc, 1P over [1, 10]
    "envelope-default-Cc-Ft5e5": dict(
        call=dict(preset_kw={"gear_model": "envelope", "buffer.travel": 1.0},
                  values=grid(1, 10, 36), transient=100, record=60),
        labels={}, default="1P"),
    "envelope-default-Cc-Ft4e6": dict(
        call=dict(preset_kw={"gear_model": "envelope", "buffer.travel": 1.0, "Ft": 4e6},
                  values=grid(1, 10, 36), transient=100, record=60),
        labels={}, default="1P"),
    # docs/phenomena.md "Following the attractor": going down on the 0.01 grid
    "continuation-down-3.4-4.0": dict(
        call=dict(preset_kw=E, values=grid(3.4, 4.0, 61), seed="continue", direction="down",
                  transient=100, record=100),
        labels={3.67: "1P", 3.66: "2P", 3.65: "4P", 3.64: "1P", 3.62: "chaotic",
                3.61: "chaotic", 3.60: "1P"}),
    # "The finest sweeps": [3.53, 3.58], going up in omega
    "finest-3.53-3.58": dict(
        call=dict(preset_kw=E, values=grid(3.53, 3.58, 21), seed="continue", direction="down",
                  transient=200, record=100),
        labels=dict(zip(grid(3.53, 3.58, 21), [
            "1P", "10P", "2P", "1P", "chaotic", "chaotic", "1P", "1P", "6P", "1P", "chaotic",
            "chaotic", "3P", "1P", "1P", "chaotic", "2P", "chaotic", "chaotic", "2P", "1P"]))),
    # "Contact damping at omega = 4.1": the coarse sweep and the 10 N s/m sweep
    "cascade-Cc-2e3-6e3": dict(
        call=dict(preset_kw=E2, param="Cc", values=grid(2e3, 6e3, 33), seed="continue",
                  direction="down", transient=150, record=100),
        labels={**{c: "1P" for c in np.arange(3875, 6001, 125)}, 3750: "4P", 3625: "1P",
                3500: "1P"}),
    "cascade-Cc-3600-3900": dict(
        call=dict(preset_kw=E2, param="Cc", values=grid(3600, 3900, 31), seed="continue",
                  direction="down", transient=150, record=100),
        labels={**{c: "1P" for c in range(3810, 3901, 10)}, 3800: "2P", 3790: "2P",
                3780: "4P", 3770: "chaotic", 3760: "16P", 3750: "4P", 3740: "2P",
                3650: "4P", 3640: "1P"}),
    # docs/phenomena.md "The default model: 1P"
    "smooth-Cc2e3-1P": dict(
        call=dict(preset_kw={"Cc": 2e3}, values=[3.5, 3.65, 4.1, 4.5, 5.15], transient=100,
                  record=60),
        labels={}, default="1P"),
    "smooth-Cc0-1P": dict(
        call=dict(preset_kw={"Cc": 0.0}, values=[3.5, 4.1, 4.5, 5.15, 5.5], transient=100,
                  record=60),
        labels={}, default="1P"),
    # "Contact damping: the envelope gear's chaos needs Cc of about 2e3"
    "envelope-Cc2e3-omega-3-6": dict(
        call=dict(preset_kw=E, values=grid(3, 6, 61), transient=150, record=60),
        labels={3.50: "chaotic", 3.70: "chaotic", 4.05: "chaotic", 4.10: "chaotic",
                4.15: "chaotic", 4.25: "chaotic", 4.35: "chaotic", 4.40: "chaotic",
                4.55: "chaotic", 4.60: "chaotic", 4.75: "chaotic", 4.90: "chaotic",
                5.05: "unresolved", 5.15: "chaotic", 3.45: "9P", 3.55: "6P", 3.65: "4P",
                4.45: "3P", 4.70: "2P", 4.80: "2P", 5.50: "2P"},
        default="1P"),
    "envelope-Cc5e3-omega-3-6": dict(
        call=dict(preset_kw={**E, "Cc": 5e3}, values=grid(3, 6, 61), transient=150, record=60),
        labels={5.45: "chaotic", 5.70: "chaotic", 4.75: "quasi-periodic", 5.75: "2P"},
        default="1P"),
    # "Contact damping at omega = 4.1": the cascade on the 1 N s/m grid at the half step
    "cascade-Cc-3785-3815": dict(
        call=dict(preset_kw=E2, param="Cc", values=grid(3785, 3815, 31), seed="continue",
                  direction="down", transient=150, record=100, steps_per_period=41624),
        labels={**{c: "1P" for c in range(3800, 3816)}, **{c: "2P" for c in range(3785, 3800)}}),
    "cascade-Cc-3755-3784": dict(
        call=dict(preset_kw=E2, param="Cc", values=grid(3755, 3784, 30), seed="continue",
                  direction="down", transient=150, record=100, steps_per_period=41624),
        labels={**{c: "2P" for c in range(3776, 3785)},
                **{c: "4P" for c in range(3765, 3774)}, 3775: "4P", 3764: "8P", 3762: "16P",
                3774: "quasi-periodic", 3763: "quasi-periodic",  # right at a doubling
                **{c: "chaotic" for c in range(3755, 3762)}}),
    # "Below the cascade: hysteresis and a crisis-like jump"
    "hysteresis-Cc-up": dict(
        call=dict(preset_kw=E2, param="Cc", values=grid(3600, 3700, 21), seed="continue",
                  direction="up", transient=150, record=100),
        labels={**{c: "1P" for c in (3600, 3605, 3610, 3615, 3620, 3625, 3630, 3635, 3640,
                                     3645, 3650, 3655, 3660)}, 3665: "chaotic"}),
    "hysteresis-Cc-down": dict(
        call=dict(preset_kw=E2, param="Cc", values=grid(3600, 3700, 21), seed="continue",
                  direction="down", transient=150, record=100),
        labels={**{c: "chaotic" for c in range(3655, 3701, 5)}, 3650: "4P", 3645: "2P",
                **{c: "1P" for c in range(3600, 3641, 5)}}),
    # "Amplitude: Ft = 4e6 N"
    "envelope-Ft4e6": dict(
        call=dict(preset_kw={**E, "Ft": 4e6}, values=grid(3, 10, 36), transient=100, record=60),
        labels={5.4: "2P"}, default="1P"),
    # "Amplitude at omega = 4.1 and 6": Ft from 3e5 up, the map's settings
    "envelope-Ft-omega4.1": dict(
        call=dict(preset_kw={**E, "omega": 4.1}, param="Ft", values=grid(3e5, 5e5, 21),
                  seed="continue", transient=100, record=60),
        labels={3.7e5: "chaotic", 3.9e5: "3P", 4.1e5: "chaotic", 4.2e5: "3P",
                4.4e5: "chaotic", 4.6e5: "12P", 4.7e5: "chaotic", 5e5: "chaotic"},
        default="1P"),
    "envelope-Ft-omega6": dict(
        call=dict(preset_kw={**E, "omega": 6.0}, param="Ft", values=grid(3e5, 7e5, 21),
                  transient=100, record=60),
        labels={3e5: "chaotic", 3.4e5: "2P", 4e5: "chaotic", 4.2e5: "5P", 4.4e5: "2P",
                4.6e5: "unresolved"},
        default="1P"),
    # "Reference stroke: xmax from 0.20 to 0.35 m at omega = 9"
    "envelope-xmax": dict(
        call=dict(preset_kw={**E, "omega": 9.0}, param="buffer.loading.xmax",
                  values=grid(0.2, 0.35, 31), transient=100, record=60),
        labels={}, default="1P"),
    # "Low frequency: Ft = 4e5 N": the default smooth blend
    "smooth-Ft4e5-low-omega": dict(
        call=dict(preset_kw={"Ft": 4e5}, values=grid(0.5, 2.5, 41), transient=100, record=60),
        labels={}, default="1P"),
    # "A softer locked stiffness"
    "envelope-Klock2e8": dict(
        call=dict(preset_kw={"gear_model": "envelope", "buffer.travel": 1.0,
                             "buffer.K_lock": 2e8}, values=grid(3, 6, 31), transient=100,
                  record=60),
        labels={}, default="1P"),
    "envelope-Klock2e8-Cc2e3": dict(
        call=dict(preset_kw={**E, "buffer.K_lock": 2e8}, values=grid(3, 6, 31), transient=100,
                  record=60),
        labels={4.8: "chaotic"}, default="1P"),
    "envelope-default-Cc-Ft4e5-low-omega": dict(
        call=dict(preset_kw={"gear_model": "envelope", "Ft": 4e5}, values=grid(0.5, 2.5, 41),
                  transient=100, record=60),
        labels={}, default="1P"),
    "envelope-Cc2e3-drive-both": dict(
        call=dict(preset_kw={**E, "drive": "both"}, values=grid(3, 6, 31), transient=100,
                  record=60),
        labels={}, default="1P"),
    # "The finest sweeps": [3.600, 3.675], the labels the doc names (same at both steps)
    "finest-3.600-3.675": dict(
        call=dict(preset_kw=E, values=grid(3.6, 3.675, 31), seed="continue", direction="down",
                  transient=200, record=100),
        labels={3.6425: "2P", 3.66: "2P", 3.6025: "3P", 3.6375: "3P", 3.605: "chaotic",
                3.61: "chaotic", 3.62: "chaotic", 3.6275: "chaotic", 3.645: "chaotic",
                3.665: "chaotic", 3.6075: "6P", 3.6625: "6P", 3.65: "4P", 3.6675: "4P",
                3.6125: "6P", 3.625: "chaotic", 3.63: "chaotic"}),
    # "The printed drive": 1P on [3, 5.8], chaotic at 5.9 and 6.0 at the step rule's step
    "drive-both-3-6": dict(
        call=dict(preset_kw={"drive": "both"}, values=grid(3, 6, 31), transient=100, record=60,
                  steps_per_period=rule_steps({"drive": "both"}, grid(3, 6, 31))),
        labels={5.9: "chaotic", 6.0: "chaotic"}, default="1P",
        exponents={5.9: 4.6, 6.0: 4.6}),
}


@slow
@pytest.mark.parametrize("name", list(CLAIMS))
def test_claim(name):
    c = CLAIMS[name]
    call = dict(c["call"])
    param = call.get("param", "omega")
    ds = run(**call)
    assert ds.attrs["complete"] == 1
    expect_labels(ds, param, c["labels"], c.get("default"))
    lam = dict(zip(np.round(ds[param].values, 6), ds["lyapunov"].values))
    for v, want in c.get("exponents", {}).items():  # as the doc rounds them
        assert round(float(lam[round(v, 6)]), 1) == want, (v, lam[round(v, 6)])


@slow
def test_claim_drive_both_is_1P_at_half_the_step():
    # "The printed drive": --values 5.85,5.9,6.0 --transient 100 --record 60 at the step
    # rule's step (--steps-per-period) with --check-step: chaos there, 1P at half of it
    vals = [5.85, 5.9, 6.0]
    rule = rule_steps({"drive": "both"}, vals)
    ds = run({"drive": "both"}, values=vals, transient=100, record=60, check_step=True,
             steps_per_period=rule)
    assert list(ds["label"].values) == ["1P", "chaotic", "chaotic"]
    assert list(ds["label_half_step"].values) == ["1P", "1P", "1P"]
    # "large exponents (4.57 and 4.57 1/s)", of an artefact of the step
    assert [round(v, 2) for v in ds["lyapunov"].values[1:]] == [4.57, 4.57]
    # and at the default step, which refines itself where the gears go that deep: 1P
    auto = run({"drive": "both"}, values=vals, transient=100, record=60, quiet=False)
    assert list(auto["label"].values) == ["1P", "1P", "1P"]
    assert (auto["steps_per_period"].values > rule).all()


@slow
def test_claim_low_frequency_envelope_exponents_near_zero():
    # "Low frequency": $E at Ft = 4e5, 1P at all 41 points, exponent -0.17 at 2.0, -0.03 at 2.3
    ds = run({**E, "Ft": 4e5}, values=grid(0.5, 2.5, 41), transient=100, record=60)
    assert set(ds["label"].values) == {"1P"}
    lam = dict(zip(np.round(ds["omega"].values, 6), ds["lyapunov"].values))
    assert lam[2.0] == pytest.approx(-0.17, abs=0.005)
    assert lam[2.3] == pytest.approx(-0.03, abs=0.005)


@slow
def test_claim_twocar_load_drifts_to_quasi_periodicity():
    # "Load: Mv from 1e5 to 5e5 kg at omega = 8.2": no point periodic; exponents -0.045 to
    # 0.034 1/s for Mv >= 1.75e5 (quasi-periodic, or unresolved just below the tolerance);
    # chaotic at both steps at 1.25e5 (0.37 1/s); 4 of 17 labels change at dt/2
    ds = run({**E, "omega": 8.2}, param="Mv", preset="twocar", values=grid(1e5, 5e5, 17),
             transient=300, record=100, check_step=True)
    lab = labels_at(ds, "Mv")
    assert not any(lb.endswith("P") for lb in lab.values())
    heavy = ds["Mv"].values >= 1.75e5
    lam = ds["lyapunov"].values
    assert (round(lam[heavy].min(), 3), round(lam[heavy].max(), 3)) == (-0.045, 0.034)
    assert set(ds["label"].values[heavy]) <= {"quasi-periodic", "unresolved", "chaotic"}
    assert [v for v, lb in lab.items() if lb == "unresolved" and v >= 1.75e5] == [
        3e5, 4.25e5, 4.5e5]
    assert lab[125000.0] == "chaotic" and ds["label_half_step"].values[1] == "chaotic"
    assert round(lam[1], 2) == 0.37
    assert int(ds["label_changed"].values.sum()) == 4


@slow
def test_claim_envelope_Cc2e3_labels_that_survive_halving_the_step():
    # README "Analysis": --range 3.2:5.4 --n 45 --transient 150 --record 80 --check-step
    ds = run(E, values=grid(3.2, 5.4, 45), transient=150, record=80, check_step=True)
    robust = {3.50: "chaotic", 4.05: "chaotic", 4.10: "chaotic", 4.15: "chaotic",
              4.25: "chaotic", 4.35: "chaotic", 4.55: "chaotic", 4.60: "chaotic",
              4.75: "chaotic", 5.15: "chaotic", 4.45: "3P", 4.70: "2P"}
    expect_labels(ds, "omega", robust)
    half = {round(float(v), 6): str(lb) for v, lb in zip(ds["omega"].values,
                                                         ds["label_half_step"].values)}
    assert {v: half[round(v, 6)] for v in robust} == robust
    changed = np.round(ds["omega"].values[ds["label_changed"].values], 6)
    assert set(changed) >= {3.35, 3.45, 3.55, 3.65, 3.70, 4.40, 4.80, 4.90, 5.05}
    lam = ds["lyapunov"].values[np.isin(np.round(ds["omega"].values, 6),
                                        [v for v, lb in robust.items() if lb == "chaotic"])]
    assert 0.3 < lam.min() and lam.max() < 0.9  # "exponents 0.36 to 0.83 1/s"


@slow
def test_claim_continuation_up_and_down_agree_but_at_four_points():
    kw = dict(values=grid(3.4, 4.0, 61), seed="continue", transient=100, record=100)
    down = run(E, direction="down", **kw)
    up = run(E, direction="up", **kw)
    differ = np.round(up["omega"].values[up["label"].values != down["label"].values], 6)
    assert list(differ) == [3.42, 3.54, 3.59, 3.63]


@slow
def test_claim_finest_sweep_at_half_the_step():
    ds = run(E, values=grid(3.53, 3.58, 21), seed="continue", direction="down", transient=200,
             record=100, check_step=True)
    changed = np.round(ds["omega"].values[ds["label_changed"].values], 6)
    assert list(changed) == [3.5325, 3.54, 3.55, 3.5725]
    half = dict(zip(np.round(ds["omega"].values, 6), ds["label_half_step"].values))
    assert [half[v] for v in changed] == ["5P", "1P", "3P", "2P"]


@slow
def test_claim_cascade_at_the_default_step_and_at_half_of_it():
    # "At half the step the same sequence comes shifted by 10 N s/m"
    ds = run(E2, param="Cc", values=grid(3600, 3900, 31), seed="continue", direction="down",
             transient=150, record=100, check_step=True)
    half = dict(zip(np.round(ds["Cc"].values, 6), ds["label_half_step"].values))
    want = {3800: "2P", 3790: "2P", 3780: "2P", 3770: "4P", 3760: "chaotic", 3750: "16P",
            3740: "4P", 3730: "2P"}
    assert {c: half[c] for c in want} == want


@slow
def test_claim_readme_Ft4e5_is_1P_with_ten_entries_and_bounded_exponents_below_2():
    # README "Analysis": --set Ft=4e5 --range 1.4:2.5 --n 12 --transient 60 --record 40
    ds = run({"Ft": 4e5}, values=np.linspace(1.4, 2.5, 12), transient=60, record=40)
    assert set(ds["label"].values) == {"1P"}
    assert set(ds["impacts_per_period"].values) == {10.0}
    low = ds["omega"].values < 2
    assert ds["lyapunov_is_bound"].values[low].all()


@slow
def test_claim_the_band_undoubles_and_its_1p_ends_nonsmoothly():
    # "Not a boundary crisis": the 1 N s/m sweep down from 3655 and continuation from its
    # 1P at 3640 (about 8 minutes)
    vals = np.arange(3630.0, 3656.0)
    od = run(E2, param="Cc", values=vals, x0=[-0.05, -0.05, 0.1, 0.05], seed="continue",
             direction="down", transient=150, record=40)
    want = {**{c: "chaotic" for c in range(3652, 3656)}, 3651: "4P", 3650: "4P",
            **{c: "2P" for c in range(3644, 3650)}, **{c: "1P" for c in range(3630, 3644)}}
    expect_labels(od, "Cc", want)
    v2 = dict(zip(od["Cc"].values, od["strobe"].values[:, -1, 3]))
    assert all(0.1003 < v2[c] < 0.1006 for c in range(3636, 3644))  # the band's 1P
    assert all(abs(v2[c] - 0.0971) < 2e-4 for c in range(3630, 3636))  # the distant one
    k = list(od["Cc"].values).index(3640.0)
    g = np.r_[od.state_end.values[k], od.element_state_end.values[k]]
    P = hh.preset("paper", **{**E2, "Cc": 3640.0})
    down = hh.continue_orbit(P, "Cc", 3640.0, 3620.0, guess=g, transient=0)
    assert down.attrs["stopped"].startswith("Newton did not converge at Cc = 3635.45")
    assert down["stable"].values.all()
    up = hh.continue_orbit(P, "Cc", 3640.0, 3645.0, guess=g, transient=0)
    kinds = list(up["special_kind"].values)
    assert up["special_param"].values[kinds.index("period-doubling")] == pytest.approx(
        3643.905, abs=0.002)


@slow
def test_claim_four_intertwined_basins_at_Cc_3655():
    # "The basins at Cc = 3655": 16 x 16 starts, 150 + 40 periods (about 5 minutes)
    b = hh.basins(hh.preset("paper", **{**E2, "Cc": 3655.0}), "q_0", "qdot_0",
                  x_range=(-0.05, 0.15), y_range=(-0.5, 0.5), n=(16, 16), transient=150,
                  record=40)
    got = sorted(zip(np.round(100 * b["attractor_fraction"].values, 1),
                     b["attractor_label"].values,
                     np.round(b["attractor_strobe"].values[:, 3], 4)), reverse=True)
    assert got == [(42.6, "1P", 0.0973), (40.2, "1P", 0.1104), (12.9, "chaotic", 0.1084),
                   (4.3, "chaotic", 0.1007)]

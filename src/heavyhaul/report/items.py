"""The report's sections: each of the paper's analyses, its statements, and what the code
finds on the same question.

A section declares its runs (:class:`heavyhaul.report.runs.Run`, at the resolution of
the mode, ``quick`` or ``full``), and once they are done turns them into figures and
findings. A finding puts one statement of the paper beside what the runs show; its
"found" text and its verdict are computed from the results, never written in advance.
Every label shown has passed the step check (the run repeated at half the step) or is
marked "not converged".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .runs import ENVELOPE, Run

E_NOTE = ("$E: the envelope gear with the printed brackets as envelopes, no solid stop, "
          "Cc = 2e3 N s/m (docs/phenomena.md)")


VERDICTS = ("reproduced", "partly", "not reproduced", "artefact", "no claim",
            "no claim (ratings not met)")


@dataclass
class Figure:
    file: str  # under img/
    title: str
    caption: str
    runs: list[Run]
    explore: str | None = None  # name of its explorer data (data/<name>.js), if clickable


@dataclass
class Finding:
    claim: str  # the paper's statement, with its section and figure
    found: str  # what the runs show (computed)
    verdict: str  # reproduced | partly | not reproduced | artefact | no claim
    evidence: str = ""  # where to look (figure, table)


@dataclass
class Section:
    key: str
    title: str
    intro: str
    runs: Callable[[str], list[Run]]  # mode -> runs
    build: Callable  # (runs, ctx) -> (figures, findings, tables)
    figures: list[Figure] = field(default_factory=list)
    findings: list[Finding] = field(default_factory=list)
    tables: list[str] = field(default_factory=list)  # Markdown tables
    ran: list[Run] = field(default_factory=list)  # its runs, once done


def Q(mode, quick, full):
    """The quick or the full value of a setting: every run's resolution in one place."""
    return quick if mode == "quick" else full


# -- reading results ---------------------------------------------------------------------

def converged(ds) -> np.ndarray:
    """Where the label survived halving the step (everywhere, for a run without the
    check: its caption says "no step check")."""
    if "label_changed" not in ds:
        return np.ones(ds["label"].shape, dtype=bool)
    return ~ds["label_changed"].values.astype(bool)


def summary(ds) -> str:
    """'1P at 10 of 12 points, 2P at 4.5, chaotic at 4.1, 4.3; 1 not converged'."""
    param = ds.attrs["swept"]
    x = ds[param].values
    lab = [str(v) for v in ds["label"].values]
    ok = converged(ds)
    n = len(lab)
    parts = []
    for lb in sorted(set(lab), key=_order):
        where = [x[i] for i in range(n) if lab[i] == lb and ok[i]]
        if not where:
            continue
        if lb == "1P" and len(where) > 3:
            parts.append(f"1P at {len(where)} of {n} points")
        else:
            parts.append(f"{lb} at {_list(where)}")
    bad = [x[i] for i in range(n) if not ok[i]]
    if bad:
        parts.append(f"not converged (label changes at half the step) at {_list(bad)}")
    return "; ".join(parts)


def _order(lb):
    return (0, int(lb[:-1])) if lb.endswith("P") else (1, lb)


def _list(vals, k=8) -> str:
    s = ", ".join(f"{v:.5g}" for v in vals[:k])
    return s + (f" and {len(vals) - k} more" if len(vals) > k else "")


def kinds_found(ds) -> set[str]:
    """The kinds of motion among the converged points: 1P, nP (n > 1), quasi-periodic,
    chaotic."""
    lab = np.asarray([str(v) for v in ds["label"].values.ravel()])
    ok = converged(ds).ravel()
    out = set()
    for lb in lab[ok]:
        if lb == "1P":
            out.add("1P")
        elif lb.endswith("P"):
            out.add("nP")
        elif lb in ("quasi-periodic", "chaotic"):
            out.add(lb)
    return out


def label_at(ds, value) -> tuple[str, bool]:
    """(label, converged) at the swept value nearest ``value``."""
    param = ds.attrs["swept"]
    j = int(np.argmin(np.abs(ds[param].values - value)))
    ok = bool(converged(ds)[j])
    return str(ds["label"].values[j]), ok


def _sweep_order(ds, direction="up"):
    """(values, labels, converged) in the order the sweep visited them."""
    param = ds.attrs["swept"]
    x = ds[param].values
    j = np.argsort(x, kind="stable")
    j = j[::-1] if direction == "down" else j
    return x[j], [str(v) for v in ds["label"].values[j]], converged(ds)[j]


def _period(lb) -> int:
    """n of an nP label; 0 for any other."""
    return int(lb[:-1]) if lb.endswith("P") and lb[:-1].isdigit() else 0


def halving(ds, direction="up") -> tuple[str, str]:
    """(found, verdict) for an inverse period-doubling sequence: in the sweep's order,
    converged chaos followed by converged periodic orbits whose period falls by a power
    of two from one to the next (4P, 2P, 1P). Reproduced with two falls or more, partly
    with one; a point that is not converged ends a sequence."""
    x, lab, ok = _sweep_order(ds, direction)
    best = []
    for i in range(len(lab)):
        if not (ok[i] and lab[i] == "chaotic"):
            continue
        seq = []  # (value, n) of each new period after the chaos
        for k in range(i + 1, len(lab)):
            n = _period(lab[k]) if ok[k] else 0
            if n == 0:
                break
            if seq and n == seq[-1][1]:
                continue
            if seq and not (n < seq[-1][1] and seq[-1][1] % n == 0
                            and (seq[-1][1] // n) & (seq[-1][1] // n - 1) == 0):
                break
            seq.append((x[k], n))
        if len(seq) > len(best):
            best = [(x[i], 0)] + seq
    param = ds.attrs["swept"]
    falls = len(best) - 2
    if falls < 1:
        return (f"no converged chaos followed by periods falling by powers of two over "
                f"{param} ({direction})", "not reproduced")
    steps = ", then ".join(f"{n}P at {v:.5g}" for v, n in best[1:])
    return (f"chaotic at {best[0][0]:.5g}, then {steps} ({param} {direction})",
            "reproduced" if falls >= 2 else "partly")


def locking(ds) -> tuple[str, str]:
    """(found, verdict) for phase locking, a quasi-periodic motion that gives way to a
    periodic one (locked to the forcing) as the parameter rises: reproduced where a
    converged quasi-periodic point has a converged nP next to it."""
    x, lab, ok = _sweep_order(ds)
    at = [(x[i], x[i + 1], lab[i + 1]) for i in range(len(lab) - 1)
          if ok[i] and ok[i + 1] and lab[i] == "quasi-periodic" and _period(lab[i + 1])]
    if at:
        return ("quasi-periodic motion locks into a periodic orbit at "
                + ", ".join(f"{a:.5g} -> {b:.5g} ({lb})" for a, b, lb in at), "reproduced")
    qp = [v for v, lb, o in zip(x, lab, ok) if o and lb == "quasi-periodic"]
    if not qp:
        return ("no quasi-periodic point: the motion is periodic, locked to the forcing, at "
                "every converged point, so there is no transition into locking",
                "not reproduced")
    return (f"quasi-periodic at {_list(qp)}, with no periodic orbit next to it",
            "not reproduced")


def verdict_kinds(want: set[str], found: set[str]) -> str:
    if want <= found:
        return "reproduced"
    if want & found - {"1P"}:
        return "partly"
    return "not reproduced"


# -- the sections ------------------------------------------------------------------------

def _orbit(name, params, param, values, *, transient, record, check=True,
           preset="paper", steps=None, integrator="rk4_event", seed="fixed",
           direction="up", views=2, kernel=None, lane_min=None):
    opts = dict(param=param, values=[float(v) for v in values], transient=transient,
                record=record, check_step=check, integrator=integrator, views=views)
    if kernel is not None:
        opts["kernel"] = kernel
    if lane_min is not None:
        opts["lane_min"] = lane_min
    if steps is not None:
        opts["steps_per_period"] = steps
    if seed != "fixed":
        opts.update(seed=seed, direction=direction)
    return Run(name, "orbit", dict(params), opts, preset=preset)


def _regime(name, params, x, xv, y, yv, *, transient, record, check=True, preset="paper"):
    return Run(name, "regime", dict(params), dict(
        x=x, xv=[float(v) for v in xv], y=y, yv=[float(v) for v in yv], transient=transient,
        record=record, check_step=check), preset=preset)


PAPER_FREQS = [(5.654, "4P"), (5.536, "2P"), (5.452, "8P"), (5.18, "3P"), (5.178, "6P"),
               (4.34, "crisis")]
PROCEDURE_POINTS = [("Ft = 5e5", 5e5, [5.654, 5.536, 5.452, 5.18, 4.34]),
                    ("Ft = 4e5", 4e5, [0.5, 0.98, 1.384, 2.0]),
                    ("Ft = 4e6", 4e6, [4.0, 6.0, 8.0])]


def sections() -> list[Section]:
    return [
        Section("gears", "Fig. 5: the draft gear in the impact test",
                "A loaded wagon (Mv) runs at 3, 5, 7 and 9 km/h into a standing wagon "
                "through the gear; the force-displacement loops are the paper's Fig. 5. "
                "The printed Table 1 gear and the MT-2 gear preset (its rated travel, force, "
                "capacity and absorption).", _gear_runs, _gear_build),
        Section("omega", "Figs. 6-9: over the forcing frequency at Ft = 5e5 N",
                "Orbit diagrams over omega, every point from the preset's x0, with the "
                "step check; then the paper's named frequencies one by one (Poincare "
                "maps, phase planes); in the full report, the 1P orbit next to the paper's "
                "2P continued with the gear's transitions located.", _omega_runs,
                _omega_build),
        Section("amplitude", "Figs. 10-14: Ft = 4e5 N and Ft = 4e6 N",
                "The same over omega at the paper's two other amplitudes.",
                _amp_runs, _amp_build),
        Section("maps", "Figs. 15-21 and regime maps: two parameters",
                "The paper's '3-D' diagrams answer a two-parameter question; here each is a "
                "regime map (the label at each grid point, every point from x0). The load "
                "as a mass needs the twocar chain (Figs. 15-18); the reference stroke is "
                "the loading branch's xmax (Figs. 19-21). Then where the envelope gear is "
                "chaotic in omega x Cc and omega x Ft.", _map_runs, _map_build),
        Section("cascade", "The period-doubling cascade: over the contact damping",
                "Over omega the model shows no ordered cascade; over the contact damping at "
                "omega = 4.1 the envelope gear has one (docs/phenomena.md). Following the "
                "attractor as Cc falls (seed continue), and, in the full report, the "
                "doublings located by continuation.", _cascade_runs, _cascade_build),
        Section("procedure", "The paper's own procedure: the sharp switch with plain RK4",
                "The paper integrates the printed sharp loading/unloading switch with "
                "fixed-step RK4 and gives no step. Here that procedure at several steps a "
                "reader could have used, at the paper's frequencies: a label that changes "
                "when the step is halved is an artefact of the step, not of the model.",
                _proc_runs, _proc_build),
    ]


# -- Fig. 5 --------------------------------------------------------------------------------

def _gear_runs(mode):
    return [Run("impact_printed", "impact", {}, dict(v0=[3, 5, 7, 9])),
            Run("impact_mt2", "impact", {"gear": "mt2"}, dict(v0=[3, 5, 7, 9]))]


def _gear_build(runs, ctx):
    from .. import plot as P
    from ..gears import RATED

    figs, finds, rows = [], [], []
    for r in runs:
        ds = r.result
        name = "printed Table 1 gear" if not r.params else "MT-2 gear preset"
        f = ctx.figure(f"{r.name}.png", lambda path, ds=ds: P.impact_loops(ds, path))
        figs.append(Figure(f, f"Impact loops, {name}", "", [r]))
        for i, v in enumerate(ds["v0"].values):
            rows.append(f"| {name} | {v:g} | {ds['energy_in'].values[i] / 1e3:.1f} | "
                        f"{ds['peak_force'].values[i] / 1e6:.3g} | "
                        f"{ds['max_travel'].values[i] * 1e3:.1f} | "
                        f"{ds['absorbed'].values[i] / 1e3:.1f} | {100 * ds['ratio'].values[i]:.0f} | "
                        f"{'yes' if ds['solid'].values[i] else 'no'} |")
    mt2 = runs[1].result
    rating = RATED["mt2"]
    loops = all(bool((r.result["absorbed"].values > 0).all()) for r in runs)
    finds.append(Finding(
        "Fig. 5: the gear's force-displacement characteristic is a hysteresis loop (loading "
        "above unloading) that grows with the impact speed, at 3, 5, 7 and 9 km/h.",
        "closed loops at every speed for both gears (energy absorbed > 0: "
        f"{'yes' if loops else 'no'}); peak force at 9 km/h "
        f"{runs[0].result['peak_force'].values[-1] / 1e6:.3g} MN (printed), "
        f"{mt2['peak_force'].values[-1] / 1e6:.3g} MN (MT-2)",
        "reproduced" if loops else "not reproduced", "the impact-loop figures and the table"))
    within = mt2["energy_in"].values <= rating["capacity"]
    solid = [f"{v:g}" for v, sd in zip(mt2["v0"].values, mt2["solid"].values) if sd]
    ok = within.any() and bool((mt2["peak_force"].values[within] <= rating["force"]).all()
                               and (mt2["ratio"].values[within] >= rating["ratio"]).all())
    finds.append(Finding(
        f"(Not in the paper) the MT-2 ratings: travel {rating['travel'] * 1e3:.0f} mm, force "
        f"<= {rating['force'] / 1e6:.3g} MN and absorption >= {100 * rating['ratio']:.0f} % up "
        f"to the capacity {rating['capacity'] / 1e3:.0f} kJ.",
        f"at the speeds whose energy is within the capacity "
        f"({', '.join(f'{v:g}' for v in mt2['v0'].values[within])} km/h): peak "
        f"<= {mt2['peak_force'].values[within].max() / 1e6:.3g} MN, ratio >= "
        f"{100 * mt2['ratio'].values[within].min():.0f} %"
        + (f"; beyond it the gear goes solid at {', '.join(solid)} km/h" if solid else ""),
        "no claim" if ok else "no claim (ratings not met)", "the table"))
    table = ("| gear | speed (km/h) | energy in (kJ) | peak force (MN) | travel (mm) | "
             "absorbed (kJ) | ratio (%) | solid |\n|---|---|---|---|---|---|---|---|\n"
             + "\n".join(rows))
    return figs, finds, [table]


# -- Figs. 6-9 -------------------------------------------------------------------------------

def _omega_runs(mode):
    """Each gear over omega on [4, 5.7] with the paper's named frequencies among the
    values (one run each: the points run in parallel). The sweeps of fewer than 16
    points run on the SIMD lanes all the same (``lane_min`` 1: the quick ones' 6 and 10,
    the full ``omega_default``'s 14; ``heavyhaul compile`` builds both lane modules): at
    nearby steps per period they share blocks, in about half the scalar time (``python
    benchmarks/lanes.py report``, docs/speed.md). The full ``omega_envelope``'s 41
    points keep the default 16."""
    named = [f for f, _ in PAPER_FREQS]
    grid_d = np.linspace(4.0, 5.7, Q(mode, 0, 8))
    grid_e = np.linspace(4.0, 5.7, Q(mode, 4, 35))
    runs = [_orbit("omega_default", {}, "omega", np.union1d(grid_d, named),
                   transient=Q(mode, 10, 50), record=Q(mode, 6, 30), lane_min=1),
            _orbit("omega_envelope", ENVELOPE, "omega", np.union1d(grid_e, named),
                   transient=Q(mode, 24, 150), record=Q(mode, 16, 60),
                   lane_min=Q(mode, 1, None))]
    if mode == "full":  # the route next to the paper's 2P, continued (docs/phenomena.md)
        runs.append(Run("omega_located_branch", "continuation", EL, dict(
            param="omega", start=ROUTE[0], stop=ROUTE[1], max_period=4, transient=150,
            steps_per_period=ROUTE_STEPS, locate_tol=1e-5)))
    return runs


def _omega_build(runs, ctx):
    from .. import plot as P

    od, oe = runs[0].result, runs[1].result
    figs = [Figure(ctx.figure("omega_default.png", lambda p: P.orbit(od, p, coord="V2")),
                   "Orbit diagram over omega, Ft = 5e5 N, defaults (smooth blend, Cc = 2e4)",
                   "The paper's named frequencies are among the values.", [runs[0]],
                   explore=ctx.explorer("omega_default", runs[0], "omega_default.png")),
            Figure(ctx.figure("omega_envelope.png", lambda p: P.orbit(oe, p, coord="V2")),
                   "Orbit diagram over omega, Ft = 5e5 N, $E", E_NOTE, [runs[1]],
                   explore=ctx.explorer("omega_envelope", runs[1], "omega_envelope.png"))]
    for f, want in PAPER_FREQS:
        j = int(np.argmin(np.abs(oe["omega"].values - f)))
        figs.append(Figure(ctx.figure(f"poincare_{f:g}.png",
                                      lambda p, j=j: P.poincare(oe, p, j=j)),
                           f"Poincare maps at omega = {f:g} ($E; the paper: {want})",
                           E_NOTE, [runs[1]]))
        figs.append(Figure(ctx.figure(f"phase_{f:g}.png",
                                      lambda p, j=j: ctx.phase(runs[1], j, p)),
                           f"Phase planes at omega = {f:g} ($E; the paper: {want}): eight "
                           "forcing periods after the record", E_NOTE, [runs[1]]))
    finds = [Finding(
        "Sec. 3.1, Fig. 6: at Ft = 5e5 N the motion goes 1P -> 2P -> 4P -> 8P -> chaos as "
        "omega falls over [4, 5.654], with a crisis at 4.34.",
        f"defaults: {summary(od)}. $E: {summary(oe)}.", _omega_verdict(od, oe),
        "the two orbit diagrams (click a point for its views)")]
    for f, want in PAPER_FREQS:
        if not want.endswith("P"):
            finds.append(_crisis(oe, f))
            continue
        ld, okd = label_at(od, f)
        le, oke = label_at(oe, f)
        match = want.endswith("P") and want in ((ld if okd else ""), (le if oke else ""))
        finds.append(Finding(
            f"Sec. 3.1, Figs. 7-9: {want} at omega = {f:g}.",
            f"defaults: {ld}{'' if okd else ' (not converged)'}; $E: {le}"
            f"{'' if oke else ' (not converged)'}",
            "reproduced" if match else "not reproduced",
            f"Poincare maps at {f:g}"))
    threes = [v for v, lb, c in zip(oe["omega"].values, oe["label"].values, converged(oe))
              if c and lb == "3P"]
    finds.append(Finding(
        "Sec. 3.1, Fig. 9: a 3P window inside the chaotic range (at 5.18).",
        f"$E: 3P at {_list(threes)}" if threes else "$E: no converged 3P on this grid",
        "partly" if threes else "not reproduced",
        "the $E orbit diagram (docs/phenomena.md lists the 3P windows of finer sweeps)"))
    if len(runs) > 2:
        br = runs[2].result
        figs.append(Figure(ctx.figure("omega_located_branch.png", lambda p: P.branch(br, p)),
                           f"The 1P orbit from omega = {ROUTE[0]:g} continued up with the "
                           "gear's transitions located, switching at each doubling",
                           EL_NOTE, [runs[2]]))
        finds.append(route_finding(br, 5.536))
    return figs, finds, []


# The gear with its lock/clip transitions located as events ($E otherwise): its
# numerical map is smooth between them, so continuation follows its orbits (with the
# stepped gear the branch has corners as small as one step). The route continued from
# the stable 1P at ROUTE[0] up towards ROUTE[1], on the RK4 grid of docs/phenomena.md's
# located sweeps.
EL = {**ENVELOPE, "gear_model": "envelope_located"}
EL_NOTE = "$E with the gear's transitions located (gear_model = envelope_located)"
ROUTE = (5.5325, 5.55)
ROUTE_STEPS = 17066


def route_finding(br, f: float) -> Finding:
    """What the continuation from a 1P orbit finds of the paper's inverse doubling at
    ``f`` (as omega falls its 4P halves to a 2P there): the chain of located doublings
    (1P -> 2P -> 4P ...) in the branch's direction, and where ``f`` lies. Reproduced
    where the chain reaches 4P and ``f`` lies on the 2P's stretch; partly where it
    reaches 4P elsewhere; not reproduced without two doublings in a row."""
    kind = br["special_kind"].values.astype(str)
    pd = kind == "period-doubling"
    at = br["special_param"].values[pd]
    per = br["special_period"].values[pd]
    chain, n = [], 1  # the doublings in the order the branch met them, while they chain
    for v, m in zip(at, per):
        if m == n:
            chain.append(float(v))
            n *= 2
    steps = [f"{2 ** k}P -> {2 ** (k + 1)}P at {v:.6g}" for k, v in enumerate(chain)]
    x = br["param"].values
    lo, hi = float(np.nanmin(x)), float(np.nanmax(x))  # a fold turns it back past its start
    up = x[-1] > x[0]
    text = (f"continued from the 1P at {br.attrs['param']} = {x[0]:g} {'up' if up else 'down'}: "
            + ("; ".join(steps) if steps else "no period doubling of the 1P")
            + f" (the branch stopped: {br.attrs.get('stopped', '?')})")
    if len(chain) >= 2:
        text += (f"; as {br.attrs['param']} falls, "
                 + ("inverse doublings (periods halving)" if up else "doublings"))
    on_2p = len(chain) >= 2 and min(chain[:2]) <= f <= max(chain[:2])
    text += (f"; {f:g} lies on the 2P's stretch" if on_2p else
             f"; {f:g} lies outside the continued stretch [{lo:.6g}, {hi:.6g}]"
             if not lo <= f <= hi else f"; {f:g} is not on the 2P's stretch")
    verdict = ("reproduced" if on_2p else "partly" if len(chain) >= 2 else "not reproduced")
    return Finding(f"Sec. 3.1, Figs. 6-7: inverse period doubling as omega falls: the 4P "
                   f"halves to a 2P at omega = {f:g}.",
                   "$E, the gear's transitions located, " + text, verdict,
                   "the continued branch (multipliers: its lower panel)")


def _crisis(oe, f):
    """The crisis at ``f``: chaos just below it, 1P just above (a label pattern: whether
    the jump is a crisis needs the orbits, see the cascade section)."""
    x = oe["omega"].values
    lab = np.array([str(v) for v in oe["label"].values])
    ok = converged(oe)
    below = [v for v, lb, c in zip(x, lab, ok) if c and lb == "chaotic" and 4.0 <= v < f]
    above = [j for j in range(len(x)) if x[j] > f]
    first = (lab[above[0]], bool(ok[above[0]])) if above else ("-", False)
    hit = bool(below) and first == ("1P", True)
    return Finding(
        f"Sec. 3.1, Fig. 6: a boundary crisis at omega = {f:g}: chaos below, 1P above.",
        f"$E: chaotic below {f:g} at {_list(below) if below else 'no point'}; at "
        f"{x[above[0]]:.5g} (the next value above): {first[0]}"
        f"{'' if first[1] else ' (not converged)'}" if above else "no value above",
        "partly" if hit else "not reproduced",
        "the $E orbit diagram; the label pattern only: over Cc such jumps turn out to be "
        "nonsmooth ends of stable orbits, not crises (docs/phenomena.md)")


def _omega_verdict(od, oe):
    kd, ke = kinds_found(od), kinds_found(oe)
    if kd == {"1P"} and ("chaotic" in ke or "nP" in ke):
        return "partly"  # not with the defaults; the documented setting shows the kinds
    return verdict_kinds({"1P", "nP", "chaotic"}, kd | ke)


# -- Figs. 10-14 -------------------------------------------------------------------------

def _amp_runs(mode):
    return [_orbit("ft4e5_envelope", {**ENVELOPE, "Ft": 4e5}, "omega",
                   Q(mode, [1.5, 2.5], np.linspace(0.5, 2.5, 17)),
                   transient=Q(mode, 8, 40), record=Q(mode, 6, 30)),
            _orbit("ft4e6_envelope", {**ENVELOPE, "Ft": 4e6}, "omega",
                   np.linspace(3.0, 10.0, Q(mode, 5, 29)), transient=Q(mode, 20, 100),
                   record=Q(mode, 12, 40))]


def _amp_build(runs, ctx):
    from .. import plot as P

    a, b = runs[0].result, runs[1].result
    figs = [Figure(ctx.figure("ft4e5.png", lambda p: P.orbit(a, p, coord="V2")),
                   "Orbit diagram over omega, Ft = 4e5 N, $E (Figs. 10a, 11)", E_NOTE,
                   [runs[0]], explore=ctx.explorer("ft4e5", runs[0], "ft4e5.png")),
            Figure(ctx.figure("ft4e6.png", lambda p: P.orbit(b, p, coord="V2")),
                   "Orbit diagram over omega, Ft = 4e6 N, $E (Figs. 10b, 12)", E_NOTE,
                   [runs[1]], explore=ctx.explorer("ft4e6", runs[1], "ft4e6.png"))]
    j = int(np.argmax([lb != "1P" for lb in b["label"].values])) if \
        any(lb != "1P" for lb in b["label"].values) else len(b["omega"]) // 2
    figs.append(Figure(ctx.figure("ft4e6_history.png", lambda p: ctx.history(runs[1], j, p)),
                       f"Time history at omega = {b['omega'].values[j]:.4g}, Ft = 4e6 N "
                       "(Figs. 13-14): the periods after the record", E_NOTE, [runs[1]]))
    figs.append(Figure(ctx.figure("ft4e6_phase.png", lambda p: ctx.phase(runs[1], j, p)),
                       f"Phase planes at omega = {b['omega'].values[j]:.4g}, Ft = 4e6 N "
                       "(Figs. 13-14)", E_NOTE, [runs[1]]))
    figs.append(Figure(ctx.figure("ft4e6_poincare.png", lambda p: P.poincare(b, p, j=j)),
                       f"Poincare maps at omega = {b['omega'].values[j]:.4g}, Ft = 4e6 N "
                       "(Fig. 12)", E_NOTE, [runs[1]]))
    k = int(np.argmax([lb != "1P" for lb in a["label"].values])) if \
        any(lb != "1P" for lb in a["label"].values) else 0
    figs.append(Figure(ctx.figure("ft4e5_poincare.png", lambda p: P.poincare(a, p, j=k)),
                       f"Poincare maps at omega = {a['omega'].values[k]:.4g}, Ft = 4e5 N "
                       "(Fig. 11)", E_NOTE, [runs[0]]))
    finds = [Finding(
        "Sec. 3.2, Figs. 10a, 11: at Ft = 4e5 N quasi-periodic motion at omega = 0.5, 1P "
        "from 0.535, phase locking from 0.98, period doubling over [1.384, 2.5].",
        f"$E: {summary(a)}.", verdict_kinds({"quasi-periodic", "nP"}, kinds_found(a)),
        "the Ft = 4e5 orbit diagram"),
        Finding("Sec. 3.2, Figs. 10b, 12-14: at Ft = 4e6 N a period-doubling cascade into "
                "chaos as omega decreases.", f"$E: {summary(b)}.",
                verdict_kinds({"nP", "chaotic"}, kinds_found(b)), "the Ft = 4e6 orbit diagram")]
    found, verdict = locking(a)
    finds.append(Finding("Sec. 3.2, Fig. 10a: at Ft = 4e5 N phase locking from omega = 0.98 "
                         "(quasi-periodic motion giving way to a locked periodic one).",
                         f"$E, over omega: {found}.", verdict, "the Ft = 4e5 orbit diagram"))
    return figs, finds, []


# -- Figs. 15-21 and the maps ------------------------------------------------------------

def _map_runs(mode):
    tr, rec = Q(mode, 10, 50), Q(mode, 6, 30)
    nx, ny = Q(mode, 3, 16), Q(mode, 2, 5)
    # the twocar chain's car bodies settle slowly: longer runs, fewer load values
    return [_regime("map_mv", ENVELOPE, "omega", np.linspace(7.0, 9.0, nx), "Mv",
                    np.linspace(1e5, 5e5, Q(mode, 2, 3)), transient=Q(mode, 12, 150),
                    record=Q(mode, 8, 60), preset="twocar"),
            _regime("map_xmax", ENVELOPE, "omega", np.linspace(8.0, 10.0, nx),
                    "buffer.loading.xmax", np.linspace(0.2, 0.35, ny), transient=tr, record=rec),
            _regime("map_cc", {k: v for k, v in ENVELOPE.items() if k != "Cc"}, "omega",
                    np.linspace(3.0, 6.0, Q(mode, 3, 16)), "Cc",
                    np.linspace(2e3, 6e3, Q(mode, 2, 6)), transient=tr, record=rec),
            _regime("map_ft", ENVELOPE, "omega", np.linspace(3.0, 6.0, Q(mode, 3, 16)), "Ft",
                    np.linspace(3e5, 7e5, Q(mode, 2, 6)), transient=tr, record=rec)]


def _map_build(runs, ctx):
    from .. import plot as P

    figs, finds = [], []
    titles = {"map_mv": "omega x Mv, the twocar chain, $E (Figs. 15-18)",
              "map_xmax": "omega x the loading branch's xmax, $E (Figs. 19-21)",
              "map_cc": "omega x Cc, the envelope gear (where it is chaotic)",
              "map_ft": "omega x Ft, $E (where it is chaotic)"}
    marks = ctx.marks.get("map_cc", [])
    for r in runs:
        ds = r.result
        mk = marks if r.name == "map_cc" else None
        figs.append(Figure(ctx.figure(f"{r.name}.png",
                                      lambda p, ds=ds, mk=mk: P.regime_map(ds, p, marks=mk)),
                           "Regime map, " + titles[r.name], E_NOTE, [r],
                           explore=ctx.explorer(r.name, r, f"{r.name}.png")))
        figs.append(Figure(ctx.figure(f"{r.name}_lyapunov.png",
                                      lambda p, ds=ds: P.regime_map(ds, p, field="lyapunov")),
                           "Largest Lyapunov exponent, " + titles[r.name], "", [r]))
    mv, xm = runs[0].result, runs[1].result
    finds.append(Finding(
        "Sec. 3.3, Figs. 15-18: at omega = 8.2, growing load Mv turns 2P into "
        "quasi-periodic motion.", "twocar, $E: " + map_summary(mv),
        verdict_kinds({"nP", "quasi-periodic"}, kinds_found(mv)), "the omega x Mv map"))
    finds.append(Finding(
        "Sec. 3.3, Figs. 19-21: at omega = 9, growing xmax from 0.20 to 0.35 m gives 3P -> "
        "quasi-periodic -> chaos.", "$E: " + map_summary(xm),
        verdict_kinds({"nP", "quasi-periodic", "chaotic"}, kinds_found(xm)),
        "the omega x xmax map"))
    for r in runs[2:]:
        finds.append(Finding(f"Where the envelope gear is chaotic: {titles[r.name]}.",
                             map_summary(r.result), "no claim", "the map"))
    for r, claim, sign in ((runs[0], "chaos grows with the load Mv", 1),
                           (runs[3], "chaos grows with the forcing amplitude Ft", 1),
                           (runs[2], "chaos grows as the contact damping Cc falls", -1)):
        finds.append(_trend(r.result, claim, sign))
    return figs, finds, []


def _trend(ds, claim, sign) -> Finding:
    """Whether the converged chaotic share of a map's rows grows along ``y`` (``sign``
    +1) or as ``y`` falls (-1): reproduced if it does so row after row (never the other
    way, at least once), partly if it does on the whole (correlation above 0.3)."""
    ch = (ds["label"].values == "chaotic") & converged(ds)
    share = ch.mean(axis=1)
    ys = ds["y"].values
    steps = np.diff(share) * sign
    corr = float(np.corrcoef(ys, share)[0, 1]) * sign if len(ys) > 1 and share.std() > 0 \
        else 0.0
    verdict = ("reproduced" if (steps >= 0).all() and (steps > 0).any() else
               "partly" if corr > 0.3 else "not reproduced")
    name = ds["y"].attrs.get("parameter", "y")
    rows = ", ".join(f"{y:.4g}: {100 * v:.0f} %" for y, v in zip(ys, share))
    return Finding(f"Sec. 3: {claim}.", f"converged chaotic share of each {name} row: {rows}",
                   verdict, f"the omega x {name} map")


def map_summary(ds) -> str:
    lab = np.asarray([str(v) for v in ds["label"].values.ravel()])
    ok = converged(ds).ravel()
    parts = [f"{int(((lab == lb) & ok).sum())} {lb}" for lb in sorted(set(lab[ok]), key=_order)]
    bad = int((~ok).sum())
    x, y = ds["x"].attrs.get("parameter", "x"), ds["y"].attrs.get("parameter", "y")
    text = f"{', '.join(parts)} of {lab.size} points over {x} x {y}"
    if bad:
        text += f"; {bad} not converged (label changes at half the step)"
    cells = [(ds["x"].values[i], ds["y"].values[j]) for j, i in
             zip(*np.nonzero((ds["label"].values == "chaotic") & converged(ds)))]
    if cells:
        text += "; chaotic at " + ", ".join(f"({a:.4g}, {b:.4g})" for a, b in cells[:6])
    return text


# -- the Cc cascade -----------------------------------------------------------------------

E2 = {"gear_model": "envelope", "buffer.travel": 1.0, "omega": 4.1}


def _cascade_runs(mode):
    vals = np.linspace(3740.0, 3820.0, Q(mode, 5, 9))
    runs = [_orbit("cascade_cc", E2, "Cc", vals, transient=Q(mode, 40, 150),
                   record=Q(mode, 20, 60), seed="continue", direction="down",
                   check=mode != "quick", views=Q(mode, 0, 2))]
    if mode == "full":
        runs.append(Run("cascade_continuation", "continuation", E2, dict(
            param="Cc", start=3820.0, stop=3765.0, max_period=4, transient=150,
            locate_tol=1e-2)))
    return runs


def _cascade_build(runs, ctx):
    from .. import plot as P

    od = runs[0].result
    figs = [Figure(ctx.figure("cascade_cc.png", lambda p: P.orbit(od, p, coord="V2")),
                   "Orbit diagram over Cc at omega = 4.1 (the envelope gear), following the "
                   "attractor down", "seed continue, direction down", [runs[0]],
                   explore=ctx.explorer("cascade_cc", runs[0], "cascade_cc.png") if "view_t" in od
                   else None)]
    kinds = kinds_found(od)
    found = summary(od) + ("" if "label_changed" in od else
                           " (quick mode: no step check; the full report checks)")
    finds = [Finding("Sec. 3.1: period-doubling cascades (2P -> 8P, cascade into chaos).",
                     "over Cc at omega = 4.1, $E's gear: " + found,
                     "reproduced" if {"nP", "chaotic"} <= kinds else "partly" if "nP" in kinds
                     else "not reproduced", "the Cc orbit diagram")]
    found, verdict = halving(od, runs[0].options.get("direction", "up"))
    finds.append(Finding("Sec. 3.1: inverse period doubling (out of chaos, the period halving "
                         "to 2P).", "over Cc at omega = 4.1, $E's gear: " + found
                         + ("" if "label_changed" in od else " (quick mode: no step check)"),
                         verdict, "the Cc orbit diagram"))
    if len(runs) > 1:
        br = runs[1].result
        kind = br["special_kind"].values.astype(str)
        pd = br["special_param"].values[kind == "period-doubling"]
        figs.append(Figure(ctx.figure("cascade_branch.png", lambda p: P.branch(br, p)),
                           "The Cc cascade followed by continuation", "", [runs[1]]))
        ctx.marks["map_cc"] = [(4.1, float(v), "" if k else "period doublings (continuation): "
                                + ", ".join(f"{u:.1f}" for u in pd)) for k, v in enumerate(pd)]
        finds.append(Finding("The doublings' parameter values (the paper gives those over "
                             "omega only).", branch_found(br), "no claim", "the branch figure"))
    return figs, finds, []


def branch_found(br) -> str:
    """What a continuation found: its located doublings and its orbits' mirror symmetry."""
    from ..analysis.continuation import symmetry_summary

    kind = br["special_kind"].values.astype(str)
    pd = br["special_param"].values[kind == "period-doubling"]
    text = (f"period doublings located by continuation at {br.attrs['param']} = "
            + (_list(list(pd)) + f" {br['param'].attrs.get('units', '')}".rstrip()
               if len(pd) else "none"))
    if "asymmetry" in br:
        text += "; " + symmetry_summary(br)
    return text


# -- the paper's procedure ---------------------------------------------------------------

PAPER_LABELS = {5.654: "4P", 5.536: "2P", 5.452: "8P", 5.18: "3P", 4.34: "chaotic (crisis)",
                0.5: "quasi-periodic", 0.98: "phase locking", 1.384: "period doubling"}


def _proc_runs(mode):
    steps = Q(mode, [500, 1000, 2000], [500, 1000, 2000, 4000, 8000])
    runs = []
    for tag, ft, freqs in PROCEDURE_POINTS:
        vals = [f for f in freqs for _ in steps]
        per = [s for _ in freqs for s in steps]
        runs.append(_orbit(f"procedure_{tag.split()[-1]}", {"branch_switch": "sharp", "Ft": ft},
                           "omega", vals, transient=Q(mode, 40, 150),
                           record=Q(mode, 24, 60), steps=per, integrator="rk4", check=False,
                           views=0, kernel="core"))  # the compiled core: no compile of its own
    return runs


def _proc_build(runs, ctx):
    steps = None
    tables, finds = [], []
    for (tag, ft, freqs), r in zip(PROCEDURE_POINTS, runs):
        ds = r.result
        spp = ds["steps_per_period"].values
        steps = sorted(set(int(v) for v in spp))
        lab = [str(v) for v in ds["label"].values]
        head = "| omega | the paper | " + " | ".join(f"{s} steps/period" for s in steps) + \
            " | survives halving at |\n|---|---|" + "---|" * (len(steps) + 1)
        rows = []
        for k, f in enumerate(freqs):
            row = lab[k * len(steps):(k + 1) * len(steps)]
            same = [f"{steps[i + 1]}" for i in range(len(steps) - 1) if row[i] == row[i + 1]]
            rows.append(f"| {f:g} | {PAPER_LABELS.get(f, '-')} | " + " | ".join(row) +
                        f" | {', '.join(same) if same else 'none'} |")
            want = PAPER_LABELS.get(f)
            if want and want.endswith("P"):
                at = [steps[i] for i in range(len(steps)) if row[i] == want]
                stable = any(row[i] == want == row[i + 1] for i in range(len(steps) - 1))
                finds.append(Finding(
                    f"{want} at omega = {f:g}, Ft = {ft:g} N (the paper's procedure).",
                    f"sharp switch, plain RK4: {', '.join(f'{s}: {lb}' for s, lb in zip(steps, row))}",
                    "reproduced" if stable else ("artefact" if at else "not reproduced"),
                    f"the procedure table, {tag}"))
        said = [w for w in str(ds.attrs.get("run_warnings", "")).split("\n") if w]
        tables.append(f"**{tag} N**, sharp switch, plain RK4, every point from x0, "
                      f"{ds.attrs['transient_periods']} + {ds.attrs['record_periods']} forcing "
                      f"periods (`{r.command()}` with the steps per period of each column; "
                      "no step check: the columns are the check; "
                      f"{r.seconds:.0f} s{' (cached)' if r.cached else ''}"
                      f"{'; warnings: ' + ' / '.join(said) if said else ''}):"
                      "\n\n" + head + "\n" + "\n".join(rows))
    return [], finds, tables

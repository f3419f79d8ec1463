"""SIMD lanes: a block of sweep points integrated in lock step, one vector loop per step.

The scalar sweep (:func:`heavyhaul.integrate.sections.sweep`) integrates one
parameter point at a time; its step is as fast as plain C of the same model, and
no faster, because ``exp``, ``pow`` and ``tanh`` are library calls that do not
vectorise. Here the points of a sweep are packed in blocks of ``NL`` lanes (with Lyapunov twins, half of
them the twins), parameters, masses and states as quantity-by-lane arrays (structure
of arrays), and every RK4 step is one loop over the lanes whose body is the whole
step: state in registers, the element laws of ``models.elements`` (the same
source as the scalar path; ``lanemath.Lane`` makes them read a lane's column and
use the branch-free ``vexp``/``vpow``/``vtanh``), selects for branches. LLVM
turns that loop into vector code: 4 lanes of float64 per instruction on AVX2, 8 on
AVX-512 (where :mod:`heavyhaul._simd` turns LLVM's preference for 256-bit vectors
off). Each lane has its own step, steps per period and strobe phase (an omega
sweep at the default step has a different step at every point); a block runs as
long as its longest lane, so blocks are made of neighbours in steps per period.
The forcing ``Ft sin(omega t + phi)`` is read from a table of each lane's step grid
(an integer number of steps per period), so no lane computes a sine.

Events are handled apart: with ``rk4_event`` the vector step is the first try of
:func:`heavyhaul.integrate.kernels.event_step` (every element on its frozen
branch, the branch a float in the block, see ``eq8_force``); a lane whose step
ends off a branch, or holds a contact entry to record (``rk4``), or failed its
check, is flagged, and its step is redone by the scalar core's
:func:`heavyhaul.integrate.kernels.step` from the state the vector step started
from; the lane rejoins the block. Events are a few per hundred steps, so the
block runs at the vector loop's speed. The period ends (strobe, Lyapunov
renormalisation) run per lane through the scalar core's own functions.

What differs from the scalar path is the last bits of ``exp``/``pow``/``tanh``
(``lanemath``: a few ulp) and of the forcing (the table is exact on the grid),
so chaotic trajectories part after some periods:
``tests/test_lanes.py`` holds settled periodic points to 1e-9 (median), labels
equal on a test sweep and the mean chaotic exponent within 5 %.

A block's kernel is generated per chain structure, as for the plain-RK4
accelerator (:mod:`heavyhaul.integrate.codegen`, whose writer and cache it
shares), with the element kinds, nodes and offsets as literals.
"""

from __future__ import annotations

import functools
import inspect
import math
import re
from collections import namedtuple

import llvmlite.binding as llvm
import numpy as np
from numba import njit

from ..models import elements as el
from ..models.lanemath import LANE_STRIDE
from . import codegen
from . import kernels as K
from . import sections as sec
from ._cache import LOG, cold, guard

guard(__file__)

# The vector step reads and writes a dozen rows of lane arrays that LLVM cannot prove
# distinct (Numba has no restrict), so its vectoriser needs a runtime overlap check per
# pair of them, more than its default limit of 8. The option only lets loops vectorise
# behind such checks; with "contract" the only fast-math flag, no result changes.
for _opt in ("-runtime-memory-check-threshold=100000", "-vectorize-memory-check-threshold=100000"):
    llvm.set_option("", _opt)

NL = LANE_STRIDE  # lanes per block: points, or points and their Lyapunov twins (half each)
Layout = namedtuple("Layout", "p y t k ko s s2 h m f sn r rows")
MIN_POINTS = 16  # fewer points in a group: the scalar sweep (a new lane kernel compiles ~1.5 min)
GENERATOR_VERSION = 3  # 3: the commit's stores kept, element 0's end elongation not clobbered
REDO, FAIL_NONFINITE, FAIL_BOUND = 1, 2, 3  # lane flags after a vector step (0: fine)


def baked_slots(pk) -> list[int]:
    """The parameter slots that choose a law's form (the gears' branch switch and rate
    exponent, the contact's friction law and clipping): a block's kernel takes them as
    constants, so that the law's other forms are compiled out; the points of a block
    share them."""
    out = []
    for k, o in zip(pk.kind, pk.off):
        if k in (el.EQ8, el.ENVELOPE):
            out += [int(o) + el.Q_SWITCH, int(o) + el.Q_R]
        elif k == el.CONTACT:
            out += [int(o) + el.C_FMODE, int(o) + el.C_NOADH]
    return out


def zero_slots(pk) -> list[int]:
    """The parameter slots whose zero drops a term's exponential (the gears' rates g1,
    g2: ``lanemath.fexp_rate``): a block whose points all have a zero there takes it as
    a constant; a block with other values reads them from its lanes."""
    out = []
    for k, o in zip(pk.kind, pk.off):
        if k in (el.EQ8, el.ENVELOPE):
            out += [int(o) + q + g for q in (el.Q_LOAD, el.Q_UNLOAD) for g in (el.B_G1, el.B_G2)]
    return out


Same = namedtuple("Same", "slot")  # in a form: the slot reads the row of slot ``Same.slot``


def same_slots(pk) -> list[tuple[int, int]]:
    """Pairs ``(i, j)`` of parameter slots that name the same quantity of two branches:
    the gears' unloading reference stroke, stroke exponent and rates beside the loading
    branch's. A block whose points all hold equal values in a pair reads ``j``'s row for
    both, so that LLVM can compute what depends on them once: with one ``x_max`` (both
    presets) the logarithm of ``s / x_max`` in the two brackets that the smooth blend and
    the envelope gear evaluate."""
    out = []
    for k, o in zip(pk.kind, pk.off):
        if k in (el.EQ8, el.ENVELOPE):
            out += [(int(o) + el.Q_UNLOAD + b, int(o) + el.Q_LOAD + b)
                    for b in (el.B_XMAX, el.B_P, el.B_G1, el.B_G2)]
    return out


def form(pk, row, slots=None) -> tuple:
    """The law form a lane kernel is compiled for at the parameter row ``row``, as
    (slot, value) pairs: the values of the baked slots and the zero slots that are zero,
    then ``Same(j)`` for a slot ``i`` of ``same_slots`` that holds the value of ``j`` and
    is not already a constant; points of one form share a kernel (``dict(form(...))`` is
    its ``baked``)."""
    baked, zeros, sames = slots or (baked_slots(pk), zero_slots(pk), same_slots(pk))
    fixed = (tuple((i, float(row[i])) for i in baked)
             + tuple((i, 0.0) for i in zeros if row[i] == 0.0))
    taken = {i for i, _v in fixed}
    return fixed + tuple((i, Same(j)) for i, j in sames
                         if i not in taken and j not in taken and row[i] == row[j])


def _source(struct, baked: dict, event: bool) -> str:
    n, elems = struct
    m = 2 * n
    NP = max((o + el.BLOCK_SIZES[k] for k, _a, _b, o in elems), default=0)
    ys = [f"y{i}" for i in range(m)]
    Y = ", ".join(ys)
    harm = [e for e, (k, *_r) in enumerate(elems) if k == el.HARMONIC]
    soff = _state_offsets(elems)
    used = set()  # the laws the module calls

    def law(name, kind, **args):
        """The kind's own law ``name`` (inlined: that kind's code alone)."""
        own = el.law_call(name, kind, **{a: a for a in args})
        used.update(re.findall(r"\b([A-Za-z_]\w*)\(", own))
        return el.law_call(name, kind, **args)

    def uw(prefix, a, b):
        u = " - ".join(x for x in ([f"{prefix}{a}"] if a >= 0 else ["0.0"])
                       + ([f"{prefix}{b}"] if b >= 0 else []))
        w = " - ".join(x for x in ([f"{prefix}{n + a}"] if a >= 0 else ["0.0"])
                       + ([f"{prefix}{n + b}"] if b >= 0 else []))
        return u, w

    lay = layout(struct)
    W = lambda r: f"W[{r * NL} + l]"  # noqa: E731  (row r of lane l)
    read = {i: v.slot for i, v in baked.items() if isinstance(v, Same)}
    slots = [repr(float(baked[i])) if i in baked and i not in read else W(lay.p + read.get(i, i))
             for i in range(NP + n)]
    # in pieces of 25: CPython builds a longer tuple display through a list, which
    # Numba's bytecode reader does not take
    load_p = " + ".join(f"({', '.join(slots[i:i + 25])},)" for i in range(0, len(slots), 25))
    sn_stage = "".join(f"sn{h}, " for h in range(len(harm)))

    def rhs(event):
        """The right-hand side in a lane: natural laws, or with ``event`` each element's
        law on its frozen branch ``md{e}`` (a float: see ``eq8_force``)."""
        mds = "".join(f"md{e}, " for e in range(len(elems))) if event else ""
        body = []
        acc = {i: [] for i in range(n)}
        for e, (k, a, b, o) in enumerate(elems):
            if k == el.HARMONIC:
                body.append(f"    f{e} = lp[{o}] * sn{harm.index(e)}")
            else:
                u, w = uw("y", a, b)
                body.append(f"    u{e} = {u}")
                body.append(f"    w{e} = {w}")
                args = dict(p="lp", o=str(o), s="ls", so=str(soff[e]), u=f"u{e}", w=f"w{e}",
                            t="0.0")
                call = (law("force", k, **args, mode=f"md{e}") if event
                        else law("force_natural", k, **args))
                body.append(f"    f{e} = {call}")
            if a >= 0:
                acc[a].append(f"- f{e}")
            if b >= 0:
                acc[b].append(f"+ f{e}")
        body += [f"    a{i} = (0.0 {' '.join(acc[i])}) * lp[{NP + i}]" for i in range(n)]
        ret = ", ".join([f"y{n + i}" for i in range(n)] + [f"a{i}" for i in range(n)])
        return [
            '@njit(inline="always")',
            f"def rhs_{'event' if event else 'plain'}(lp, ls, {sn_stage}{mds}{Y}):",
            *body,
            f"    return {ret}",
            "",
            "",
        ]

    def vector_step(event):
        """The lanes' RK4 step over the lane block ``W`` (rows of ``NL`` lanes, see
        ``layout``): plain, or with ``event`` each element's branch frozen (the first
        try of ``kernels.event_step``; a lane whose end left a branch is flagged for the
        scalar event step). Each stage is one loop over the lanes that reads and
        writes rows at constant offsets, so that LLVM needs no runtime overlap checks to
        vectorise it; the stage's input and the copy of its slopes are small loops."""
        name = "event" if event else "plain"
        mds = "".join(f"md{e}, " for e in range(len(elems))) if event else ""
        ks = ", ".join(f"k{i}" for i in range(m))
        lines = [
            codegen.HOT_FLAGS,
            f"def step_{name}(W, u_bound):",
            '    """One RK4 step of every lane; the flag row: 0 done, REDO (an event, or a '
            'contact entry to record), FAIL_NONFINITE, FAIL_BOUND."""',
        ]
        lines += [
            "    for c in range(4):  # the stages",
            "        a = 0.0 if c == 0 else (1.0 if c == 3 else 0.5)",
            f"        fsn = {lay.sn * NL} + (0 if c == 0 else (2 if c == 3 else 1)) * {NL}",
            f"        kin = {lay.k * NL} + (c - 1 if c > 0 else 0) * {m * NL}",
            f"        kout = {lay.k * NL} + c * {m * NL}",
            f"        for l in range({NL}):  # the stage's point",
            *[f"            {W(lay.t + i)} = {W(lay.y + i)} if c == 0 else {W(lay.y + i)} + a * "
              f"{W(lay.h)} * W[kin + {i * NL} + l]" for i in range(m)],
            f"        for l in range({NL}):  # its slopes: the vector loop",
            f"            lp = {load_p}",
            f"            ls = Lane(W, {lay.s * NL} + l)",
            *[f"            sn{h} = W[fsn + {3 * h * NL} + l]" for h in range(len(harm))],
            *[f"            y{i} = {W(lay.t + i)}" for i in range(m)],
            *([f"            md{e} = {W(lay.m + e)}" for e in range(len(elems))] if event else []),
            f"            {ks} = rhs_{name}(lp, ls, {sn_stage}{mds}{Y})",
            *[f"            {W(lay.ko + i)} = k{i}" for i in range(m)],
        ]
        lines += [f"        for l in range({NL}):",
                  *[f"            W[kout + {i * NL} + l] = {W(lay.ko + i)}" for i in range(m)]]
        lines += [
            f"    for l in range({NL}):",
            f"        lp = {load_p}",
            f"        h = {W(lay.h)}",
            *[f"        y{i} = {W(lay.y + i)}" for i in range(m)],
            *[f"        z{i} = y{i} + h / 6.0 * ({W(lay.k + i)} + 2.0 * ({W(lay.k + m + i)} + "
              f"{W(lay.k + 2 * m + i)}) + {W(lay.k + 3 * m + i)})" for i in range(m)],
        ]
        lines.append("        redo = False")
        bound = []
        for e, (k, a, b, o) in enumerate(elems):
            if k == el.HARMONIC:
                continue
            u1, w1 = uw("z", a, b)
            lines += [f"        u{e} = {u1}", f"        w{e} = {w1}"]
            bound.append(f"abs(u{e}) <= u_bound")
            if event:
                lines.append(f"        md = {W(lay.m + e)}")
                for j in range(el.KINDS[k].switches):
                    g = law("switching", k, p="lp", o=str(o), u=f"u{e}", w=f"w{e}", mode="md",
                            k=str(j))
                    side = law("inside", k, mode="md", k=str(j))
                    lines.append(f"        redo = redo | ({g} * {side} < 0.0)")
            elif k == el.CONTACT:
                # the contact's elongation at the step's start, in a name of its own
                # (``u{e}`` are the elements' elongations at its end, committed below)
                ustart, _ = uw("y", a, b)
                lines += [f"        d = lp[{o + el.C_D}]",
                          f"        ustart = {ustart}",
                          f"        redo = redo | (({W(lay.r)} > 0.0) & (((ustart - d < 0.0) & (0.0 <= u{e} - d)) "
                          f"| ((-ustart - d < 0.0) & (0.0 <= -u{e} - d))))"]
        finite = " & ".join(f"(z{i} - z{i} == 0.0)" for i in range(m))
        lines += [
            # a flagged step goes to the scalar step whatever its end: an event located
            # there cuts the step before a frozen branch's extension blows up
            f"        fl = 0.0 if ({' & '.join(f'({b})' for b in bound) or 'True'}) "
            f"else {float(FAIL_BOUND)}",
            f"        fl = fl if ({finite}) else {float(FAIL_NONFINITE)}",
            f"        fl = {float(REDO)} if redo else fl",
            f"        {W(lay.f)} = fl",
        ]
        for e, (k, a, b, o) in enumerate(elems):
            if soff[e] >= 0:
                ns_e = len(el.KINDS[k].state)
                lines += [f"        {W(lay.s2 + soff[e] + i)} = {W(lay.s + soff[e] + i)}"
                          for i in range(ns_e)]
                lines.append("        " + law("commit_state", k, p="lp", o=str(o),
                                                s=f"Lane(W, {lay.s2 * NL} + l)",
                                                so=str(soff[e]), u=f"u{e}", w=f"w{e}"))
                lines += [f"        {W(lay.s + soff[e] + i)} = {W(lay.s + soff[e] + i)} if "
                          f"fl == {float(REDO)} else {W(lay.s2 + soff[e] + i)}" for i in range(ns_e)]
        lines += [f"        {W(lay.y + i)} = y{i} if fl == {float(REDO)} else z{i}" for i in range(m)]
        return lines + ["", ""]

    # one method a module: a sweep runs one, and each vector step is half the compile
    vstep = f"step_vector = step_{'event' if event else 'plain'}"
    steps = [*rhs(event), *vector_step(event), vstep, "", ""]
    lines = [
        '"""Generated by heavyhaul.integrate.lanes: do not edit."""',
        "from numba import njit, prange",
        f"from heavyhaul.models.elements import {', '.join(sorted(used))}",
        "from heavyhaul.models.lanemath import Lane",
        "import math",
        "",
        "import numpy as np",
        "from heavyhaul.integrate.lanes import K, NL, REDO, _chain, _fail, _finish, _put, _take, sec",
        "",
        "",
        *steps,
        codegen.FLAGS,
        inspect.getsource(run_block),
        "",
        '@njit(cache=True, parallel=True)',
        "def sweep(IDX, starts, pts, op, ch, out, HOFF, LAY):",
        '    """Every block of IDX (rows of point indices, -1: an empty lane), in parallel."""',
        "    for b in prange(IDX.shape[0]):",
        "        run_block(IDX[b], starts, pts, op, ch, out, HOFF, LAY)",
        "",
    ]
    return "\n".join(lines)


def layout(struct) -> Layout:
    """Rows of a block ``W`` (each ``NL`` lanes): parameters and inverse masses, state,
    a stage's point, the four stages' slopes, the current slopes, element state and its
    committed copy, step, branches, flag, the forcing's sines at the step's start, middle
    and end (three rows per harmonic element), whether contact entries are recorded."""
    n, elems = struct
    m = 2 * n
    NP = max((o + el.BLOCK_SIZES[k] for k, _a, _b, o in elems), default=0)
    ns = max(1, sum(len(el.KINDS[k].state) for k, *_r in elems))
    y = NP + n
    t = y + m
    k = t + m
    ko = k + 4 * m
    s = ko + m
    s2 = s + ns
    h = s2 + ns
    mr = h + 1
    f = mr + len(elems)
    sn = f + 1
    r = sn + 3 * sum(1 for k, *_r in elems if k == el.HARMONIC)
    return Layout(0, y, t, k, ko, s, s2, h, mr, f, sn, r, r + 1)


def _state_offsets(elems):
    out, at = [], 0
    for k, *_r in elems:
        size = len(el.KINDS[k].state)
        out.append(at if size else -1)
        at += size
    return out


def run_block(idx, starts, pts, op, ch, out, HOFF, LAY):
    """Integrate the points ``idx`` (-1: an empty lane) of a sweep in lock step.

    Same arguments as :func:`sections.sweep` for one block, plus the parameter offsets
    ``HOFF`` of the harmonic elements and the block's ``layout``. Every lane has its own
    step, steps per period and strobe phase; its forcing comes from a table of its step
    grid, ``sin(pi i / n_per + phi)``. Every output of a point is what
    ``sections.orbit_point`` writes for it; a point whose run ends (its last period, or
    a failure) is written out then, and its lanes run on unread until the block ends.

    A template: its source is written into each generated module beside the vector
    step ``step_vector`` it calls, the module's method's (``step_plain`` or
    ``step_event``: one method a module, so that a sweep compiles the one it runs;
    passed as arguments, compiled functions would keep it out of Numba's disk cache).
    """
    L = idx.shape[0]
    twin = op.d0 > 0
    n = ch.minv.shape[0]
    m = 2 * n
    ne = ch.kind.shape[0]
    NP = pts.PS.shape[1]
    nh = HOFF.shape[0]
    first = idx[0]
    ry, rs, rh, rm, rf, rsn, rr = LAY[1], LAY[5], LAY[7], LAY[8], LAY[9], LAY[10], LAY[11]
    W = np.zeros(LAY[12] * NL)
    live = np.zeros(NL, dtype=np.bool_)
    acc = np.zeros(L)
    RI = np.zeros((L, 4), dtype=np.int64)
    STAT = np.zeros((L, K.STAT_SIZE), dtype=np.int64)
    yb = np.empty(m)
    sb = np.empty(ch.n_state)
    zb = np.empty(m)
    zsb = np.empty(ch.n_state)
    wk = K.new_work(m, ne, STAT[0])
    norec = K.no_recorder(m)
    nl = 2 * L if twin else L
    NPER = np.empty(L, dtype=np.int64)
    NPRE = np.empty(L, dtype=np.int64)
    END = np.empty(L, dtype=np.int64)  # the lane's next period end (a step count)
    PK = np.empty(L, dtype=np.int64)  # and its number (-1: the end of the first n_pre steps)
    PH = np.zeros(L, dtype=np.int64)  # 2 k modulo 2 n_per: its place in its forcing table
    last = 0
    for l in range(L):
        j = idx[l] if idx[l] >= 0 else first
        NPER[l], NPRE[l] = pts.NPER[j], pts.NPRE[j]
        END[l] = NPRE[l] if NPRE[l] > 0 else NPER[l]
        PK[l] = -1 if NPRE[l] > 0 else 0
        if idx[l] >= 0:
            last = max(last, NPRE[l] + (op.n_trans + op.n_rec) * NPER[l])
    TAB = np.empty((nh, L, 2 * NPER.max()))
    for l in range(L):
        j = idx[l] if idx[l] >= 0 else first
        for hh in range(nh):
            phi = pts.PS[j, HOFF[hh] + 2]
            for i in range(2 * NPER[l]):
                TAB[hh, l, i] = math.sin(math.pi * i / NPER[l] + phi)
    for l in range(NL):
        j = idx[l % L] if l < nl else -1
        live[l] = j >= 0
        j = j if j >= 0 else first
        for i in range(NP):
            W[i * NL + l] = pts.PS[j, i]
        for i in range(n):
            W[(NP + i) * NL + l] = pts.MINV[j, i]
        W[rh * NL + l] = pts.H[j]
        chl = _chain(ch, pts, j)
        y0 = starts[j]
        for i in range(m):
            yb[i] = y0[i]
        for i in range(ch.n_state):
            sb[i] = y0[m + i] if m + i < y0.shape[0] else math.nan
        K.init_states(yb, sb, chl)
        if L <= l < nl:
            yb[0] += op.d0
        K.set_modes(yb, sb, chl, wk.modes)
        _put(W, ry, rs, rm, l, yb, sb, wk.modes)
    for l in range(L):
        j = idx[l]
        if j >= 0:
            out.res[j, :] = 0
            out.lam[j, 0] = math.nan
            RI[l, K.R_E] = op.contact_e
    for k in range(last):
        for l in range(nl):  # the lane's forcing over this step, its recording flag
            pl = l % L
            n2 = 2 * NPER[pl]
            for hh in range(nh):
                for c in range(3):
                    i = PH[pl] + c
                    W[(rsn + 3 * hh + c) * NL + l] = TAB[hh, pl, i if i < n2 else i - n2]
            rec = l < L and PK[pl] >= op.n_trans and op.contact_e >= 0
            W[rr * NL + l] = 1.0 if rec else 0.0
        for l in range(L):
            PH[l] = PH[l] + 2 if PH[l] + 2 < 2 * NPER[l] else PH[l] + 2 - 2 * NPER[l]
        step_vector(W, op.u_bound)  # the module's method's: op.method's
        for l in range(nl):
            fl = int(W[rf * NL + l])
            if fl == 0 or not live[l]:
                continue
            j = idx[l % L]
            if fl != REDO:
                if l < L:  # a twin is not checked (as in the scalar path): its distance is
                    _fail(out.res[j], live, l, fl - 1, k + 1)
                    _finish(idx, l, L, twin, live, RI, STAT, acc, op, NPER, W, LAY, yb, sb, wk, out)
                continue
            chl = _chain(ch, pts, j)
            _take(W, ry, rs, rm, l, yb, sb, wk.modes)
            w = K.Work(wk.k1, wk.k2, wk.k3, wk.k4, wk.tmp, wk.y1, wk.f1, wk.fe, wk.modes,
                       STAT[l % L])
            h = W[rh * NL + l]
            if l < L:
                RI[l, K.R_ON] = 1 if W[rr * NL + l] > 0.0 else 0
                r = K.Recorder(RI[l], out.rt[j], out.ry[j], out.rs[j])
                K.step(k * h, h, yb, sb, chl, w, r, op.method)
            else:
                K.step(k * h, h, yb, sb, chl, w, norec, op.method)
            K.commit_states(yb, sb, chl)
            _put(W, ry, rs, rm, l, yb, sb, wk.modes)
            st = K.check(yb, chl, op.u_bound)
            if st != 0 and l < L:
                _fail(out.res[j], live, l, st, k + 1)
                _finish(idx, l, L, twin, live, RI, STAT, acc, op, NPER, W, LAY, yb, sb, wk, out)
        kk = k + 1
        alive = False
        for l in range(L):
            if not live[l]:
                continue
            if kk == END[l]:  # a period end
                j = idx[l]
                pk = PK[l]
                PK[l] += 1
                END[l] = kk + NPER[l]
                if pk >= op.n_trans:
                    for i in range(m):
                        out.strobe[j, pk - op.n_trans, i] = W[(ry + i) * NL + l]
                if twin:
                    chl = _chain(ch, pts, j)
                    _take(W, ry, rs, rm, l, yb, sb, wk.modes)
                    _take(W, ry, rs, rm, l + L, zb, zsb, wk.modes)
                    ok, da = sec.twin_period(yb, sb, zb, zsb, chl, wk.modes, op.d0,
                                             pk >= op.n_trans, out.res[j])
                    if not ok:
                        _fail(out.res[j], live, l, K.NONFINITE, kk)
                        _finish(idx, l, L, twin, live, RI, STAT, acc, op, NPER, W, LAY, yb, sb,
                                wk, out)
                        continue
                    acc[l] += da
                    _put(W, ry, rs, rm, l + L, zb, zsb, wk.modes)
                if pk == op.n_trans + op.n_rec - 1:
                    _finish(idx, l, L, twin, live, RI, STAT, acc, op, NPER, W, LAY, yb, sb, wk, out)
                    continue
            alive = True
        if not alive:
            break


@njit(inline="always")
def _finish(idx, l, L, twin, live, RI, STAT, acc, op, NPER, W, LAY, yb, sb, wk, out):
    """The end of point lane ``l``'s run (its last period, or a failure): its counts,
    exponent and final state written out; it and its twin are not stepped again."""
    j = idx[l]
    res = out.res[j]
    res[sec.P_NIMP] = RI[l, K.R_COUNT]
    res[sec.P_LOST] = RI[l, K.R_LOST]
    res[sec.P_CHATTER] = STAT[l, K.S_CHATTER]
    if twin and res[sec.P_STATUS] == 0 and op.n_rec > 0:
        out.lam[j, 0] = acc[l] / (op.n_rec * NPER[l] * W[LAY[7] * NL + l])
    _take(W, LAY[1], LAY[5], LAY[8], l, yb, sb, wk.modes)
    K.save_row(out.yend[j], yb, sb)
    live[l] = False
    if twin:
        live[l + L] = False


@njit(inline="always")
def _chain(ch, pts, j):
    return K.Chain(pts.MINV[j], ch.a, ch.b, ch.kind, ch.off, ch.soff, pts.PS[j], ch.order,
                   ch.kstart, ch.n_state)


@njit(inline="always")
def _fail(res, live, l, status, step):
    res[sec.P_STATUS] = status
    res[sec.P_STEP] = step
    live[l] = False


@njit(inline="always")
def _take(W, ry, rs, rm, l, y, s, modes):
    for i in range(y.shape[0]):
        y[i] = W[(ry + i) * NL + l]
    for i in range(s.shape[0]):
        s[i] = W[(rs + i) * NL + l]
    for e in range(modes.shape[0]):
        modes[e] = int(W[(rm + e) * NL + l])


@njit(inline="always")
def _put(W, ry, rs, rm, l, y, s, modes):
    for i in range(y.shape[0]):
        W[(ry + i) * NL + l] = y[i]
    for i in range(s.shape[0]):
        W[(rs + i) * NL + l] = s[i]
    for e in range(modes.shape[0]):
        W[(rm + e) * NL + l] = modes[e]


def module(pk, baked: dict, method: int = K.RK4, note: bool = True):
    """The generated lane module for the structure of packed chain ``pk`` with the
    parameter slots ``baked`` (slot: value) as constants, for ``method`` (``K.RK4`` or
    ``K.RK4_EVENT``: its vector step is ``step_vector``). Loading it compiles nothing;
    with ``note`` it says, once per process, that its first call compiles where
    Numba's cache lacks it (``note=False``: looked up only, the note left for its use)."""
    src = _sources(codegen.structure(pk), tuple(baked.items()), method == K.RK4_EVENT)
    mod = codegen.load(src, "lanes", GENERATOR_VERSION)
    if note and mod not in _noted:
        if cold(mod.__file__):
            LOG.info("compiling the SIMD lane kernel for this chain, law form and method: "
                     "1-3 minutes, once; later runs load it from Numba's cache")
        _noted.add(mod)
    return mod


_noted = set()


@functools.lru_cache(maxsize=None)
def _sources(struct, baked: tuple, event: bool) -> str:
    """``_source`` once per process for each structure, law form and method: it reads
    the template ``run_block`` from its file, about 8 ms a call, which every batch of a
    sweep paid before its first step."""
    return _source(struct, dict(baked), event)


def usable(pk, method) -> bool:
    """True if the lane path takes this chain: at most ``codegen.MAX_MASSES`` masses
    (``rk4`` and ``rk4_event`` alike), no element whose switching reads its state (the
    located envelope gear: the scalar path runs it)."""
    return (method in (K.RK4, K.RK4_EVENT) and len(pk.minv) <= codegen.MAX_MASSES
            and not any(el.BRANCH_STATE[k] for k in pk.kind))


def takes(kernel: str, pk, method, n_points: int, min_points: int = MIN_POINTS) -> bool:
    """True if a sweep of ``n_points`` asked to run on ``kernel`` goes to the lanes: the
    lane kernel, a chain and method they take, at least ``min_points`` points."""
    return kernel == "lanes" and n_points >= min_points and usable(pk, method)


def harmonic_offsets(pk) -> np.ndarray:
    """The parameter offsets of the harmonic elements (their forcing is tabled)."""
    return np.array([int(o) for k, o in zip(pk.kind, pk.off) if k == el.HARMONIC],
                    dtype=np.int64)


def on_grid(pk, PS, H, nper) -> np.ndarray:
    """Per point: does every harmonic element's period hold ``n_per`` steps
    (``omega h n_per = 2 pi`` to 1e-12), so that its forcing is the table
    ``sin(pi i / n_per + phi)`` of the step grid?"""
    ok = np.ones(len(H), dtype=bool)
    for o in harmonic_offsets(pk):
        ok &= np.abs(PS[:, o + 1] * H * nper - 2 * math.pi) <= 1e-12 * 2 * math.pi
    return ok


def sweep(pk, pts, op, ch, out, min_points: int = MIN_POINTS) -> np.ndarray:
    """Run the points of ``pts`` (as :func:`sections.sweep`) in lane blocks where they
    can go: groups of at least ``min_points`` on their forcing's step grid that share
    a law form (:func:`form`), in blocks of neighbours in steps per period (a block
    runs as long as its longest lane). Returns a mask of the points it ran (the
    rest are for the scalar sweep)."""
    npts = pts.PS.shape[0]
    ran = np.zeros(npts, dtype=bool)
    slots = baked_slots(pk), zero_slots(pk), same_slots(pk)
    grid = on_grid(pk, pts.PS, pts.H, pts.NPER)
    groups = {}
    for j in np.flatnonzero(grid):
        groups.setdefault(form(pk, pts.PS[j], slots), []).append(j)
    LAY = np.array(layout(codegen.structure(pk)), dtype=np.int64)
    for key, group in groups.items():
        if len(group) < min_points:
            continue
        g = np.asarray(group)
        work = pts.NPRE[g] + (op.n_trans + op.n_rec) * pts.NPER[g]
        width = NL // 2 if op.d0 > 0 else NL  # points per block
        module(pk, dict(key), op.method).sweep(blocks(g, work, width), pts.Y0, pts, op, ch,
                                               out, harmonic_offsets(pk), LAY)
        ran[g] = True
    return ran


def blocks(g, work, width) -> np.ndarray:
    """The points ``g`` as rows of ``width`` (-1: an empty lane), neighbours in ``work``
    (steps), the costliest first: a block runs as long as its longest lane, and the last
    one, which may be partly empty, then holds the cheapest points (in rising order it
    held the costliest point alone: a 17-point sweep over omega in [0.5, 2.5] on one
    thread took 8.2-8.8 s against 6.1-6.2 s, ``benchmarks/uneven.py``)."""
    g = np.asarray(g)[np.argsort(-np.asarray(work), kind="stable")]
    nb = -(-len(g) // width)
    IDX = np.full(nb * width, -1, dtype=np.int64)
    IDX[:len(g)] = g
    return IDX.reshape(nb, width)

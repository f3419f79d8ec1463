"""Fixed-step RK4 kernels over a packed chain: one source, compiled once, cached on disk.

Two methods share one loop:

``RK4`` (0)
    The paper's classical fixed-step RK4, step for step: the right-hand side
    reads each element's branch from the state at every stage, with no
    treatment of the switching surfaces. First order across a step that holds
    a switch (docs/integration.md, The step).
``RK4_EVENT`` (1)
    The same grid, but each element's branch is frozen over a step (its force
    law extended smoothly past the surface). When a switching function leaves
    the branch's side during the step, the crossing is located on the step's
    cubic Hermite interpolant, the step is split there, the branch changes and
    the rest of the step is taken: fourth order again. A step with ``MAX_EVENTS``
    or more crossings (a gear sticking on the sharp switch, where the
    branches push the velocity back and forth across zero) is finished by a
    plain RK4 stage and counted as a chattering step.

The kernels take a few bundled arguments (Numba namedtuples):

``Chain``
    The packed model: inverse masses, element nodes and kinds, parameter and
    state offsets, the parameter array ``p`` (read only) and the elements
    ordered by kind (``order``, ``kstart``), so that the right-hand side runs
    one loop per kind with the kind known inside it.
``Work``
    One trajectory's buffers: RK4 stages, the end of a step and its slope, the
    element forces, the elements' branches and the status counters.
``Recorder``
    Where contact entries are written (the impact section).

Element state (the envelope gear's force and elongation) is a vector ``s``
beside the mechanical state ``y``: set from ``y`` where it is nan, committed
after every accepted step, saved after ``y`` in each output row. A kind whose
branches read their state (the located envelope gear, whose locked branch moves
from an anchor) has it committed on its branch as well, at each of its events
and at the end of every event step (:func:`commit_branches`).

The hot loops run without reference counting (``_nrt=False``): with it, every
call that passes the bundles costs a pair of atomic operations per array, which
measured 3/4 of the step time. Only the outer functions, which allocate the
buffers, use Numba's runtime.

Status codes (``stat[S_STATUS]``): ``OK``, ``NONFINITE``, ``BOUND`` (an element's
elongation beyond ``u_bound``).
"""

from collections import namedtuple

import numpy as np
from numba import njit

from ._cache import guard
from ..models import elements as el
from ..models.elements import C_D, FREE, HARMONIC, MAX_SWITCHES, N_KINDS, _uw
from .laws import (commit_branch, commit_state, element_forces, force, force_natural, init_state,
                   natural_mode, switching, switching_state, transition)
from .laws import inside as _inside

guard(__file__)

RK4, RK4_EVENT, DP5 = 0, 1, 2
# every integrator a sweep takes (the one list: validation and the stored attribute);
# dp5 (heavyhaul.integrate.dp5, adaptive) runs orbit sweeps only, never these kernels
METHODS = {"rk4": RK4, "rk4_event": RK4_EVENT, "dp5": DP5}
FIXED_STEP = ("rk4", "rk4_event")
OK, NONFINITE, BOUND = 0, 1, 2
MAX_EVENTS = 8
# stat layout
S_STATUS, S_NSAVED, S_STEP, S_EVENTS, S_CHATTER = range(5)
STAT_SIZE = 5
# Impact recorder: ri = [element, on, count, lost]; rt, ry, rs = time, state, side.
R_E, R_ON, R_COUNT, R_LOST = range(4)

Chain = namedtuple("Chain", "minv a b kind off soff p order kstart n_state")
Work = namedtuple("Work", "k1 k2 k3 k4 tmp y1 f1 fe modes stat")
Recorder = namedtuple("Recorder", "ri rt ry rs")
# A run of integrate: start step, step size, saving schedule, method, bound.
Plan = namedtuple("Plan", "step0 h n_skip n_save save_every n_tail method u_bound")

STATE_SIZE = tuple(el.STATE_SIZES[k] for k in range(N_KINDS))  # by kind
# by kind, as arrays (constants of the compiled code, indexed without building a tuple)
BRANCH_STATE = np.array(el.BRANCH_STATE, dtype=np.bool_)
NEEDS_ACCEL = np.array(el.NEEDS_ACCEL, dtype=np.bool_)
BRANCH_KINDS = tuple(k for k in range(N_KINDS) if el.BRANCH_STATE[k])  # (a chain's elements
# of a kind are ch.order[ch.kstart[k]:ch.kstart[k + 1]]: none, for most chains)

FLAGS = dict(cache=True, fastmath={"contract"}, error_model="numpy")
HOT = dict(FLAGS, _nrt=False)


@njit(**FLAGS)
def new_work(m, ne, stat):
    """Buffers for one trajectory of ``m`` state components and ``ne`` elements,
    counting into ``stat``."""
    return Work(np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m),
                np.empty(m), np.empty(ne), np.zeros(ne, dtype=np.int64), stat)


@njit(**FLAGS)
def no_recorder(m):
    """A recorder that records nothing."""
    ri = np.zeros(4, dtype=np.int64)
    ri[R_E] = -1
    return Recorder(ri, np.empty(0), np.empty((0, m)), np.empty(0))


@njit(**HOT)
def rec_add(rec, t, y, side):
    """Record a contact entry (side +1 buff, -1 draft) if recording is on."""
    ri = rec.ri
    if ri[R_ON] == 0:
        return
    c = ri[R_COUNT]
    if c < rec.rt.shape[0]:
        rec.rt[c] = t
        for i in range(y.shape[0]):
            rec.ry[c, i] = y[i]
        rec.rs[c] = side
        ri[R_COUNT] = c + 1
    else:
        ri[R_LOST] += 1


@njit(**HOT)
def rhs(t, y, s, ch, wk, frozen, dy):
    """dy = f(t, y) of the chain; branches from ``wk.modes`` if ``frozen``.

    The element forces come from ``elements.element_forces``, one loop per element
    kind calling that kind's law directly (a run-time switch on the kind inside one
    loop measured 1.5x slower per step), written from the registry; they are summed
    onto the masses in element order."""
    n = ch.minv.shape[0]
    fe = wk.fe
    element_forces(t, y, s, ch, fe, wk.modes, frozen)
    for i in range(n):
        dy[i] = y[n + i]
        dy[n + i] = 0.0
    for e in range(fe.shape[0]):
        if ch.a[e] >= 0:
            dy[n + ch.a[e]] -= fe[e]
        if ch.b[e] >= 0:
            dy[n + ch.b[e]] += fe[e]
    for i in range(n):
        dy[n + i] *= ch.minv[i]


@njit(**HOT)
def rk4_step(t, h, y, s, ch, wk, frozen, out):
    """One classical RK4 step of size h from (t, y) into ``out``; wk.k1 holds f(t, y)."""
    m = y.shape[0]
    tmp = wk.tmp
    rhs(t, y, s, ch, wk, frozen, wk.k1)
    hh = 0.5 * h
    for i in range(m):
        tmp[i] = y[i] + hh * wk.k1[i]
    rhs(t + hh, tmp, s, ch, wk, frozen, wk.k2)
    for i in range(m):
        tmp[i] = y[i] + hh * wk.k2[i]
    rhs(t + hh, tmp, s, ch, wk, frozen, wk.k3)
    for i in range(m):
        tmp[i] = y[i] + h * wk.k3[i]
    rhs(t + h, tmp, s, ch, wk, frozen, wk.k4)
    h6 = h / 6.0
    for i in range(m):
        out[i] = y[i] + h6 * (wk.k1[i] + 2.0 * (wk.k2[i] + wk.k3[i]) + wk.k4[i])


@njit(inline="always")
def hermite(j, th, h, y0, f0, y1, f1):
    """Cubic Hermite interpolant of component j at fraction th of a step h."""
    t2 = th * th
    t3 = t2 * th
    return ((2 * t3 - 3 * t2 + 1) * y0[j] + (t3 - 2 * t2 + th) * h * f0[j]
            + (-2 * t3 + 3 * t2) * y1[j] + (t3 - t2) * h * f1[j])


@njit(inline="always")
def _uw_hermite(th, h, y0, f0, y1, f1, n, ai, bi):
    u = 0.0
    w = 0.0
    if ai >= 0:
        u += hermite(ai, th, h, y0, f0, y1, f1)
        w += hermite(n + ai, th, h, y0, f0, y1, f1)
    if bi >= 0:
        u -= hermite(bi, th, h, y0, f0, y1, f1)
        w -= hermite(n + bi, th, h, y0, f0, y1, f1)
    return u, w


@njit(**HOT)
def plain_impacts(t, h, y, s, ch, wk, rec):
    """Locate contact entries of a plain RK4 step (from y, slope wk.k1, to wk.y1) on
    its Hermite interpolant."""
    e = rec.ri[R_E]
    n = ch.minv.shape[0]
    u0, _ = _uw(y, n, ch.a[e], ch.b[e])
    u1, _ = _uw(wk.y1, n, ch.a[e], ch.b[e])
    d = ch.p[ch.off[e] + C_D]
    for side in (1.0, -1.0):
        if side * u0 - d < 0.0 <= side * u1 - d:
            rhs(t + h, wk.y1, s, ch, wk, False, wk.f1)
            lo = 0.0
            hi = 1.0
            for _ in range(52):
                mid = 0.5 * (lo + hi)
                um, _ = _uw_hermite(mid, h, y, wk.k1, wk.y1, wk.f1, n, ch.a[e], ch.b[e])
                if side * um - d < 0.0:
                    lo = mid
                else:
                    hi = mid
            for i in range(y.shape[0]):
                wk.tmp[i] = hermite(i, hi, h, y, wk.k1, wk.y1, wk.f1)
            rec_add(rec, t + hi * h, wk.tmp, side)


@njit(**HOT)
def set_modes(y, s, ch, modes):
    """Natural branch of every element at state y."""
    n = ch.minv.shape[0]
    for e in range(ch.kind.shape[0]):
        u, w = _uw(y, n, ch.a[e], ch.b[e])
        modes[e] = natural_mode(ch.kind[e], ch.p, ch.off[e], s, ch.soff[e], u, w)


@njit(inline="always")
def _rate_hermite(th, h, y0, f0, y1, f1, n, ai, bi):
    """The time derivative of the rate ``w`` on the step's Hermite interpolant."""
    t2 = th * th
    c0 = (6.0 * t2 - 6.0 * th) / h
    c1 = 3.0 * t2 - 4.0 * th + 1.0
    c3 = 3.0 * t2 - 2.0 * th
    a = 0.0
    if ai >= 0:
        j = n + ai
        a += c0 * (y0[j] - y1[j]) + c1 * f0[j] + c3 * f1[j]
    if bi >= 0:
        j = n + bi
        a -= c0 * (y0[j] - y1[j]) + c1 * f0[j] + c3 * f1[j]
    return a


@njit(inline="always")
def _g(ke, p, o, s, so, u, w, a, mode, k):
    """Switching function k of an element of kind ke: its state-reading form where the
    kind has one (the stateless form's call is the cheaper: fewer arguments)."""
    if BRANCH_STATE[ke]:
        return switching_state(ke, p, o, s, so, u, w, a, mode, k)
    return switching(ke, p, o, u, w, mode, k)


@njit(inline="always")
def first_crossing(tc, rem, y, s, ch, wk):
    """The earliest switching surface the step just taken (``y`` to ``wk.y1`` over
    ``rem``, slope ``wk.k1``, branches ``wk.modes``) crosses: ``(fraction, element, k)``,
    element -1 for none. Each crossing is bisected on the step's cubic Hermite
    interpolant (``wk.f1`` is the end slope, evaluated only when something crossed, or
    at once for a kind whose switching reads the rate's derivative ``a``: it is taken
    from the interpolant; the others are given 0)."""
    n = y.shape[0] // 2
    modes = wk.modes
    first = 2.0
    fe = -1
    fk = 0
    have_f1 = False
    for e in range(ch.kind.shape[0]):
        ke = ch.kind[e]
        ai = ch.a[e]
        bi = ch.b[e]
        so = ch.soff[e]
        accel = NEEDS_ACCEL[ke]
        u1, w1 = _uw(wk.y1, n, ai, bi)
        a1 = 0.0
        if accel:
            if not have_f1:
                rhs(tc + rem, wk.y1, s, ch, wk, True, wk.f1)
                have_f1 = True
            a1 = _rate_hermite(1.0, rem, y, wk.k1, wk.y1, wk.f1, n, ai, bi)
        for k in range(MAX_SWITCHES):
            s_in = _inside(ke, modes[e], k)
            g1 = _g(ke, ch.p, ch.off[e], s, so, u1, w1, a1, modes[e], k)
            if not (g1 * s_in < 0.0):  # still inside (or no such surface)
                continue
            if not have_f1:
                rhs(tc + rem, wk.y1, s, ch, wk, True, wk.f1)
                have_f1 = True
            lo = 0.0
            hi = 1.0
            for _it in range(52):  # bisection: lo inside, hi outside
                mid = 0.5 * (lo + hi)
                um, wm = _uw_hermite(mid, rem, y, wk.k1, wk.y1, wk.f1, n, ai, bi)
                am = _rate_hermite(mid, rem, y, wk.k1, wk.y1, wk.f1, n, ai, bi) if accel else 0.0
                if _g(ke, ch.p, ch.off[e], s, so, um, wm, am, modes[e], k) * s_in >= 0.0:
                    lo = mid
                else:
                    hi = mid
            if hi < first:
                first = hi
                fe = e
                fk = k
    return first, fe, fk


@njit(**HOT)
def event_step(t, h, y, s, ch, wk, rec):
    """One event-aware RK4 step of size h from (t, y), in place; updates ``wk.modes``.

    Contact element ``rec.ri[R_E]`` entering buff or draft contact is recorded
    (:func:`rec_add`) at its located crossing.
    """
    m = y.shape[0]
    modes = wk.modes
    tc = t
    rem = h
    for _ in range(MAX_EVENTS):
        rk4_step(tc, rem, y, s, ch, wk, True, wk.y1)
        first, fe, fk = first_crossing(tc, rem, y, s, ch, wk)
        if fe < 0:
            for i in range(m):
                y[i] = wk.y1[i]
            commit_branches(y, s, ch, modes)
            return
        hc = first * rem
        if first < 1.0:
            rk4_step(tc, hc, y, s, ch, wk, True, wk.y1)
        for i in range(m):
            y[i] = wk.y1[i]
        if fe == rec.ri[R_E] and modes[fe] == FREE:
            rec_add(rec, tc + hc, y, 1.0 if fk == 0 else -1.0)
        commit_one(y, s, ch, fe, modes[fe])
        modes[fe] = transition(ch.kind[fe], modes[fe], fk)
        wk.stat[S_EVENTS] += 1
        tc += hc
        rem -= hc
        if rem <= 1e-12 * h:
            commit_branches(y, s, ch, modes)
            return
    # Too many crossings in one step: finish with the plain method, resync branches;
    # a contact entry in that remainder is still located (on its Hermite interpolant).
    wk.stat[S_CHATTER] += 1
    rk4_step(tc, rem, y, s, ch, wk, False, wk.y1)
    if rec.ri[R_E] >= 0 and rec.ri[R_ON] == 1:
        plain_impacts(tc, rem, y, s, ch, wk, rec)
    for i in range(m):
        y[i] = wk.y1[i]
    set_modes(y, s, ch, modes)


@njit(**HOT)
def step(t, h, y, s, ch, wk, rec, method):
    """One step of ``method`` from (t, y) in place, impacts recorded; then the element
    states are committed. The one step every loop takes."""
    if method == RK4:
        rk4_step(t, h, y, s, ch, wk, False, wk.y1)
        if rec.ri[R_ON] == 1:
            plain_impacts(t, h, y, s, ch, wk, rec)
        for i in range(y.shape[0]):
            y[i] = wk.y1[i]
    else:
        event_step(t, h, y, s, ch, wk, rec)


@njit(**HOT)
def init_states(y, s, ch):
    """Initial state of every stateful element that has none (nan)."""
    n = ch.minv.shape[0]
    for e in range(ch.kind.shape[0]):
        if ch.soff[e] >= 0:
            u, w = _uw(y, n, ch.a[e], ch.b[e])
            init_state(ch.kind[e], ch.p, ch.off[e], s, ch.soff[e], u, w)


@njit(**HOT)
def commit_one(y, s, ch, e, mode):
    """On the event path: the state of element e, if its branches read it, committed at
    y from branch ``mode`` (the located envelope gear's anchor: where it leaves an
    envelope, the envelope's force there)."""
    if BRANCH_STATE[ch.kind[e]]:
        u, w = _uw(y, ch.minv.shape[0], ch.a[e], ch.b[e])
        commit_branch(ch.kind[e], ch.p, ch.off[e], s, ch.soff[e], u, w, mode)


@njit(**HOT)
def commit_branches(y, s, ch, modes):
    """``commit_one`` of every element at the end of an event step (its state then agrees
    with its branch, which the natural commit after the step keeps)."""
    for k in BRANCH_KINDS:
        for j in range(ch.kstart[k], ch.kstart[k + 1]):
            e = ch.order[j]
            commit_one(y, s, ch, e, modes[e])


@njit(**HOT)
def commit_states(y, s, ch):
    """Commit the state of every stateful element after a step to ``y``."""
    n = ch.minv.shape[0]
    for e in range(ch.kind.shape[0]):
        if ch.soff[e] >= 0:
            u, w = _uw(y, n, ch.a[e], ch.b[e])
            commit_state(ch.kind[e], ch.p, ch.off[e], s, ch.soff[e], u, w)


@njit(**HOT)
def check(y, ch, u_bound):
    """``OK``, or why the state y is not acceptable."""
    n = ch.minv.shape[0]
    for i in range(2 * n):
        if not (y[i] - y[i] == 0.0):
            return NONFINITE
    for e in range(ch.kind.shape[0]):
        if ch.kind[e] == HARMONIC:
            continue
        u, w = _uw(y, n, ch.a[e], ch.b[e])
        if not (abs(u) <= u_bound):
            return BOUND
    return OK


@njit(**HOT)
def save_row(row, y, s):
    """``row = [y, s]`` (as much of s as the row has room for)."""
    m = y.shape[0]
    for i in range(m):
        row[i] = y[i]
    for i in range(min(s.shape[0], row.shape[0] - m)):
        row[m + i] = s[i]


@njit(**HOT)
def _integrate(y, s, plan, ch, wk, rec, out, ylast):
    m = y.shape[0]
    stat = wk.stat
    set_modes(y, s, ch, wk.modes)
    init_states(y, s, ch)
    for i in range(m):
        ylast[i] = y[i]
    k = 0
    for j in range(plan.n_save + 1):
        if j == 0:
            count = plan.n_skip
        elif j < plan.n_save:
            count = plan.save_every
        else:
            count = plan.n_tail
        for _ in range(count):
            t = (plan.step0 + k) * plan.h
            step(t, plan.h, y, s, ch, wk, rec, plan.method)
            k += 1
            st = check(y, ch, plan.u_bound)
            if st != OK:
                stat[S_STATUS] = st
                stat[S_STEP] = k
                return
            commit_states(y, s, ch)
            for i in range(m):
                ylast[i] = y[i]
        if j < plan.n_save:
            save_row(out[j], y, s)
            stat[S_NSAVED] = j + 1
    stat[S_STEP] = k


@njit(**FLAGS)
def integrate(y0, s, plan, ch, out, ylast, stat):
    """Integrate ``n_skip + (n_save-1)*save_every + n_tail`` steps of size h from y0 at
    step ``step0`` (time ``step0*h``: an integer, so that a run cut into chunks is the
    same run); ``s`` is the element state, updated in place.

    Row ``j`` of ``out`` receives ``[y, s]`` after ``n_skip + j*save_every`` steps;
    ``ylast`` the final state. On a fault, ``stat`` gives its status and step,
    ``ylast`` (and ``s``) the last state that passed the check, and the rows saved so
    far stay valid.
    """
    m = y0.shape[0]
    stat[:] = 0
    wk = new_work(m, ch.kind.shape[0], stat)
    _integrate(y0.copy(), s, plan, ch, wk, no_recorder(m), out, ylast)


@njit(**FLAGS)
def element_kinematics(ys, ch, U, W):
    """Elongation and rate of every element at saved rows ``[y, ...]``: no force law."""
    n = ch.minv.shape[0]
    for j in range(ys.shape[0]):
        for e in range(ch.kind.shape[0]):
            u, w = _uw(ys[j], n, ch.a[e], ch.b[e])
            U[j, e] = u
            W[j, e] = w


@njit(**FLAGS)
def element_outputs(ys, ts, ch, U, W, F):
    """Elongation, rate and force of every element at saved rows ``[y, s]`` (natural
    branches; stateful elements with the state saved in the row)."""
    element_kinematics(ys, ch, U, W)
    n = ch.minv.shape[0]
    for j in range(ys.shape[0]):
        s = ys[j, 2 * n:]
        for e in range(ch.kind.shape[0]):
            F[j, e] = force_natural(ch.kind[e], ch.p, ch.off[e], s, ch.soff[e], U[j, e],
                                    W[j, e], ts[j])


@njit(**FLAGS)
def rhs_frozen(t, y, s, ch, modes):
    """f(t, y) with branches ``modes`` frozen (for the adaptive reference)."""
    dy = np.empty_like(y)
    wk = new_work(y.shape[0], ch.kind.shape[0], np.zeros(STAT_SIZE, dtype=np.int64))
    wk.modes[:] = modes
    rhs(t, y, s, ch, wk, True, dy)
    return dy


@njit(**FLAGS)
def modes_of(y, s, ch):
    """Natural branch of every element at state y."""
    modes = np.zeros(ch.kind.shape[0], dtype=np.int64)
    set_modes(y, s, ch, modes)
    return modes


@njit(**FLAGS)
def switch_value(y, ch, modes, e, k):
    """Signed switching function k of element e: positive inside its branch."""
    u, w = _uw(y, ch.minv.shape[0], ch.a[e], ch.b[e])
    g = switching(ch.kind[e], ch.p, ch.off[e], u, w, modes[e], k)
    return g * _inside(ch.kind[e], modes[e], k)


@njit(**FLAGS)
def next_mode(kind, mode, k):
    return transition(kind, mode, k)


@njit(**FLAGS)
def drive_element(kind, p, u, w, f):
    """Force ``f[i]`` of one element (block ``p``) driven along the elongations ``u[i]``
    at rates ``w[i]``, its state (if it has one) committed at each point."""
    s = np.full(max(1, STATE_SIZE[kind]), np.nan)
    for i in range(u.shape[0]):
        init_state(kind, p, 0, s, 0, u[i], w[i])
        f[i] = force_natural(kind, p, 0, s, 0, u[i], w[i], 0.0)
        commit_state(kind, p, 0, s, 0, u[i], w[i])


@njit(**FLAGS)
def element_force(kind, p, s, u, w, t):
    """Force of one element (block ``p``, state ``s``) on its natural branch, by the
    dispatcher with the branch read first (the event path's route)."""
    return force(kind, p, 0, s, 0, u, w, t, natural_mode(kind, p, 0, s, 0, u, w))


@njit(**FLAGS)
def element_force_natural(kind, p, s, u, w, t):
    """The same by the one-pass natural law (the plain RK4 path's route)."""
    return force_natural(kind, p, 0, s, 0, u, w, t)


def chain_of(pk) -> Chain:
    """The kernel bundle of a packed chain (:class:`heavyhaul.models.chain.Packed`)."""
    return Chain(pk.minv, pk.a, pk.b, pk.kind, pk.off, pk.soff, pk.p, pk.order, pk.kstart,
                 int(pk.n_state))


def with_point(ch: Chain, minv, p) -> Chain:
    """``ch`` with another point's masses and parameters (same structure)."""
    return ch._replace(minv=minv, p=p)


def plan(step0, h, n_skip, n_save, save_every, n_tail, method, u_bound) -> Plan:
    return Plan(int(step0), float(h), int(n_skip), int(n_save), int(save_every), int(n_tail),
                int(method), float(u_bound))

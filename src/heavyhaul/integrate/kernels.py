"""Fixed-step RK4 kernels over a packed chain (compiled once, cached on disk).

Two methods share one loop:

``RK4`` (0)
    The paper's classical fixed-step RK4, step for step: the right-hand side
    reads each element's branch from the state at every stage, with no
    treatment of the switching surfaces. First order across a step that holds
    a switch (model-spec.md section 5).
``RK4_EVENT`` (1)
    The same grid, but each element's branch is frozen over a step (its force
    law extended smoothly past the surface). When a switching function leaves
    the branch's side during the step, the crossing is located on the step's
    cubic Hermite interpolant, the step is split there, the branch changes and
    the rest of the step is taken: fourth order again. A step with ``MAX_EVENTS``
    or more crossings (a gear sticking on the sharp switch, where the
    branches push the velocity back and forth across zero) is finished by a
    plain RK4 stage and counted as a chattering step.

Stateful elements (the envelope gear) keep their state in their block of
``p``: it is set from the initial state where it is nan, committed after every
step, and, when ``out`` has more columns than the state, saved after it with
each row (force and elongation of each stateful element in turn).

Status codes (``stat[0]``): ``OK``, ``NONFINITE``, ``BOUND`` (an element's
elongation beyond ``u_bound``).
"""

import numpy as np
from numba import njit

from ._cache import guard
from ..models.elements import (
    C_D, CONTACT, E_F, E_U, ENVELOPE, EQ8, HARMONIC, FREE,
    commit_state, force, init_state, natural_mode, switching, transition,
)
from ..models.elements import inside as _inside

guard(__file__)

RK4, RK4_EVENT = 0, 1
METHODS = {"rk4": RK4, "rk4_event": RK4_EVENT}
OK, NONFINITE, BOUND = 0, 1, 2
MAX_EVENTS = 8
# stat layout
S_STATUS, S_NSAVED, S_STEP, S_EVENTS, S_CHATTER = range(5)


# Impact recorder: ri = [element, on, count, lost]; rt, ry, rs = time, state, side.
R_E, R_ON, R_COUNT, R_LOST = range(4)


@njit(cache=True)
def rec_add(ri, rt, ry, rs, t, y, side):
    """Record a contact entry (side +1 buff, -1 draft) if recording is on."""
    if ri[R_ON] == 0:
        return
    c = ri[R_COUNT]
    if c < rt.shape[0]:
        rt[c] = t
        for i in range(y.shape[0]):
            ry[c, i] = y[i]
        rs[c] = side
        ri[R_COUNT] = c + 1
    else:
        ri[R_LOST] += 1


@njit(cache=True)
def rhs(t, y, n, minv, kind, a, b, off, p, modes, frozen, dy):
    """dy = f(t, y) of the chain; branches from ``modes`` if ``frozen``."""
    for i in range(n):
        dy[i] = y[n + i]
        dy[n + i] = 0.0
    for e in range(kind.shape[0]):
        ai = a[e]
        bi = b[e]
        u = 0.0
        w = 0.0
        if ai >= 0:
            u += y[ai]
            w += y[n + ai]
        if bi >= 0:
            u -= y[bi]
            w -= y[n + bi]
        k = kind[e]
        m = modes[e] if frozen else natural_mode(k, p, off[e], u, w)
        f = force(k, p, off[e], u, w, t, m)
        if ai >= 0:
            dy[n + ai] -= f
        if bi >= 0:
            dy[n + bi] += f
    for i in range(n):
        dy[n + i] *= minv[i]


@njit(cache=True)
def rk4_step(t, h, y, out, n, minv, kind, a, b, off, p, modes, frozen, k1, k2, k3, k4, tmp):
    """One classical RK4 step of size h from (t, y) into ``out``; k1 holds f(t, y)."""
    m = 2 * n
    rhs(t, y, n, minv, kind, a, b, off, p, modes, frozen, k1)
    hh = 0.5 * h
    for i in range(m):
        tmp[i] = y[i] + hh * k1[i]
    rhs(t + hh, tmp, n, minv, kind, a, b, off, p, modes, frozen, k2)
    for i in range(m):
        tmp[i] = y[i] + hh * k2[i]
    rhs(t + hh, tmp, n, minv, kind, a, b, off, p, modes, frozen, k3)
    for i in range(m):
        tmp[i] = y[i] + h * k3[i]
    rhs(t + h, tmp, n, minv, kind, a, b, off, p, modes, frozen, k4)
    h6 = h / 6.0
    for i in range(m):
        out[i] = y[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@njit(cache=True)
def _uw(y, n, ai, bi):
    u = 0.0
    w = 0.0
    if ai >= 0:
        u += y[ai]
        w += y[n + ai]
    if bi >= 0:
        u -= y[bi]
        w -= y[n + bi]
    return u, w


@njit(cache=True)
def _hermite(j, th, h, y0, f0, y1, f1):
    """Cubic Hermite interpolant of component j at fraction th of a step h."""
    t2 = th * th
    t3 = t2 * th
    return ((2 * t3 - 3 * t2 + 1) * y0[j] + (t3 - 2 * t2 + th) * h * f0[j]
            + (-2 * t3 + 3 * t2) * y1[j] + (t3 - t2) * h * f1[j])


@njit(cache=True)
def _uw_hermite(th, h, y0, f0, y1, f1, n, ai, bi):
    u = 0.0
    w = 0.0
    if ai >= 0:
        u += _hermite(ai, th, h, y0, f0, y1, f1)
        w += _hermite(n + ai, th, h, y0, f0, y1, f1)
    if bi >= 0:
        u -= _hermite(bi, th, h, y0, f0, y1, f1)
        w -= _hermite(n + bi, th, h, y0, f0, y1, f1)
    return u, w


@njit(cache=True)
def plain_impacts(t, h, y, k1, y1, f1, n, minv, kind, a, b, off, p, modes, ri, rt, ry, rs, tmp):
    """Locate contact entries of a plain RK4 step on its Hermite interpolant."""
    e = ri[R_E]
    u0, w0 = _uw(y, n, a[e], b[e])
    u1, w1 = _uw(y1, n, a[e], b[e])
    d = p[off[e] + C_D]
    for side in (1.0, -1.0):
        g0 = side * u0 - d
        g1 = side * u1 - d
        if g0 < 0.0 <= g1:
            rhs(t + h, y1, n, minv, kind, a, b, off, p, modes, False, f1)
            lo = 0.0
            hi = 1.0
            for _ in range(52):
                mid = 0.5 * (lo + hi)
                um = 0.0
                if a[e] >= 0:
                    um += _hermite(a[e], mid, h, y, k1, y1, f1)
                if b[e] >= 0:
                    um -= _hermite(b[e], mid, h, y, k1, y1, f1)
                if side * um - d < 0.0:
                    lo = mid
                else:
                    hi = mid
            for i in range(y.shape[0]):
                tmp[i] = _hermite(i, hi, h, y, k1, y1, f1)
            rec_add(ri, rt, ry, rs, t + hi * h, tmp, side)


@njit(cache=True)
def event_step(t, h, y, n, minv, kind, a, b, off, p, modes, k1, k2, k3, k4, tmp, y1, f1, stat,
               ri, rt, ry, rs):
    """One event-aware RK4 step of size h from (t, y), in place; updates ``modes``.

    Contact element ``ri[R_E]`` entering buff or draft contact is recorded
    (:func:`rec_add`) at its located crossing.
    """
    m = 2 * n
    tc = t
    rem = h
    for _ in range(MAX_EVENTS):
        rk4_step(tc, rem, y, y1, n, minv, kind, a, b, off, p, modes, True, k1, k2, k3, k4, tmp)
        first = 2.0
        fe = -1
        fk = 0
        have_f1 = False
        for e in range(kind.shape[0]):
            ke = kind[e]
            if ke != EQ8 and ke != CONTACT:
                continue
            ai = a[e]
            bi = b[e]
            u1, w1 = _uw(y1, n, ai, bi)
            for k in range(2):
                g1 = switching(ke, p, off[e], u1, w1, modes[e], k)
                s_in = _inside(ke, modes[e], k)
                if not (g1 * s_in < 0.0):  # still inside (or no such surface)
                    continue
                if not have_f1:
                    rhs(tc + rem, y1, n, minv, kind, a, b, off, p, modes, True, f1)
                    have_f1 = True
                lo = 0.0
                hi = 1.0
                for _it in range(52):  # bisection: lo inside, hi outside
                    mid = 0.5 * (lo + hi)
                    um, wm = _uw_hermite(mid, rem, y, k1, y1, f1, n, ai, bi)
                    if switching(ke, p, off[e], um, wm, modes[e], k) * s_in >= 0.0:
                        lo = mid
                    else:
                        hi = mid
                if hi < first:
                    first = hi
                    fe = e
                    fk = k
        if fe < 0:
            for i in range(m):
                y[i] = y1[i]
            return
        hc = first * rem
        if first < 1.0:
            rk4_step(tc, hc, y, y1, n, minv, kind, a, b, off, p, modes, True, k1, k2, k3, k4, tmp)
        for i in range(m):
            y[i] = y1[i]
        if fe == ri[R_E] and modes[fe] == FREE:
            rec_add(ri, rt, ry, rs, tc + hc, y, 1.0 if fk == 0 else -1.0)
        modes[fe] = transition(kind[fe], modes[fe], fk)
        stat[S_EVENTS] += 1
        tc += hc
        rem -= hc
        if rem <= 1e-12 * h:
            return
    # Too many crossings in one step: finish with the plain method, resync branches;
    # a contact entry in that remainder is still located (on its Hermite interpolant).
    stat[S_CHATTER] += 1
    rk4_step(tc, rem, y, y1, n, minv, kind, a, b, off, p, modes, False, k1, k2, k3, k4, tmp)
    if ri[R_E] >= 0 and ri[R_ON] == 1:
        plain_impacts(tc, rem, y, k1, y1, f1, n, minv, kind, a, b, off, p, modes, ri, rt, ry,
                      rs, k2)
    for i in range(m):
        y[i] = y1[i]
    for e in range(kind.shape[0]):
        u, w = _uw(y, n, a[e], b[e])
        modes[e] = natural_mode(kind[e], p, off[e], u, w)


@njit(cache=True)
def init_all(y, n, kind, a, b, off, p):
    """Initial state of every stateful element that has none."""
    for e in range(kind.shape[0]):
        if kind[e] == ENVELOPE:
            u, w = _uw(y, n, a[e], b[e])
            init_state(kind[e], p, off[e], u, w)


@njit(cache=True)
def commit_all(y, n, kind, a, b, off, p):
    """Commit the state of every stateful element after a step to ``y``."""
    for e in range(kind.shape[0]):
        if kind[e] == ENVELOPE:
            u, w = _uw(y, n, a[e], b[e])
            commit_state(kind[e], p, off[e], u, w)


@njit(cache=True)
def save_state(row, m, kind, off, p):
    """Copy the stateful elements' states into ``row[m:]`` (if it has room)."""
    c = m
    for e in range(kind.shape[0]):
        if kind[e] == ENVELOPE and c + 1 < row.shape[0]:
            row[c] = p[off[e] + E_F]
            row[c + 1] = p[off[e] + E_U]
            c += 2


@njit(cache=True)
def load_state(row, m, kind, off, p):
    """The inverse of :func:`save_state`."""
    c = m
    for e in range(kind.shape[0]):
        if kind[e] == ENVELOPE and c + 1 < row.shape[0]:
            p[off[e] + E_F] = row[c]
            p[off[e] + E_U] = row[c + 1]
            c += 2


@njit(cache=True)
def _check(y, n, kind, a, b, u_bound):
    for i in range(2 * n):
        if not (y[i] - y[i] == 0.0):
            return NONFINITE
    for e in range(kind.shape[0]):
        if kind[e] == HARMONIC:
            continue
        u, w = _uw(y, n, a[e], b[e])
        if not (abs(u) <= u_bound):
            return BOUND
    return OK


@njit(cache=True)
def integrate(y0, s0, h, n_skip, n_save, save_every, n_tail, method, u_bound,
              minv, kind, a, b, off, p, out, ylast, stat):
    """Integrate ``n_skip + (n_save-1)*save_every + n_tail`` steps of size h from y0 at
    step ``s0`` (time ``s0*h``: an integer, so that a run cut into chunks is the same run).

    Row ``j`` of ``out`` receives the state after ``n_skip + j*save_every``
    steps; ``ylast`` the final state. On a fault, ``stat`` gives its status and
    step, ``ylast`` the last state that passed the check, and the rows saved so
    far stay valid.
    """
    n = minv.shape[0]
    m = 2 * n
    y = y0.copy()
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    tmp = np.empty(m)
    y1 = np.empty(m)
    f1 = np.empty(m)
    modes = np.zeros(kind.shape[0], dtype=np.int64)
    stateful = False
    for e in range(kind.shape[0]):
        u, w = _uw(y, n, a[e], b[e])
        modes[e] = natural_mode(kind[e], p, off[e], u, w)
        stateful = stateful or kind[e] == ENVELOPE
    if stateful:
        init_all(y, n, kind, a, b, off, p)
    for i in range(m):
        ylast[i] = y[i]
    ri = np.zeros(4, dtype=np.int64)
    ri[R_E] = -1
    rt = np.empty(0)
    ry = np.empty((0, m))
    rs = np.empty(0)
    stat[:] = 0
    step = 0
    for j in range(n_save + 1):
        if j == 0:
            count = n_skip
        elif j < n_save:
            count = save_every
        else:
            count = n_tail
        for _ in range(count):
            t = (s0 + step) * h
            if method == RK4:
                rk4_step(t, h, y, y1, n, minv, kind, a, b, off, p, modes, False,
                         k1, k2, k3, k4, tmp)
                for i in range(m):
                    y[i] = y1[i]
            else:
                event_step(t, h, y, n, minv, kind, a, b, off, p, modes,
                           k1, k2, k3, k4, tmp, y1, f1, stat, ri, rt, ry, rs)
            step += 1
            s = _check(y, n, kind, a, b, u_bound)
            if s != OK:
                stat[S_STATUS] = s
                stat[S_STEP] = step
                return
            if stateful:
                commit_all(y, n, kind, a, b, off, p)
            for i in range(m):
                ylast[i] = y[i]
        if j < n_save:
            for i in range(m):
                out[j, i] = y[i]
            if stateful:
                save_state(out[j], m, kind, off, p)
            stat[S_NSAVED] = j + 1
    stat[S_STEP] = step


@njit(cache=True)
def element_outputs(ys, ts, minv, kind, a, b, off, p, U, W, F):
    """Elongation, rate and force of every element at saved states (natural branches;
    stateful elements from the states saved after each row, see :func:`save_state`)."""
    n = minv.shape[0]
    for j in range(ys.shape[0]):
        load_state(ys[j], 2 * n, kind, off, p)
        for e in range(kind.shape[0]):
            u, w = _uw(ys[j], n, a[e], b[e])
            mo = natural_mode(kind[e], p, off[e], u, w)
            U[j, e] = u
            W[j, e] = w
            F[j, e] = force(kind[e], p, off[e], u, w, ts[j], mo)


@njit(cache=True)
def rhs_frozen(t, y, minv, kind, a, b, off, p, modes):
    """f(t, y) with branches ``modes`` frozen (for the adaptive reference)."""
    dy = np.empty_like(y)
    rhs(t, y, minv.shape[0], minv, kind, a, b, off, p, modes, True, dy)
    return dy


@njit(cache=True)
def modes_of(y, minv, kind, a, b, off, p):
    """Natural branch of every element at state y."""
    n = minv.shape[0]
    modes = np.zeros(kind.shape[0], dtype=np.int64)
    for e in range(kind.shape[0]):
        u, w = _uw(y, n, a[e], b[e])
        modes[e] = natural_mode(kind[e], p, off[e], u, w)
    return modes


@njit(cache=True)
def switch_value(y, minv, kind, a, b, off, p, modes, e, k):
    """Signed switching function k of element e: positive inside its branch."""
    n = minv.shape[0]
    u, w = _uw(y, n, a[e], b[e])
    g = switching(kind[e], p, off[e], u, w, modes[e], k)
    return g * _inside(kind[e], modes[e], k)


@njit(cache=True)
def next_mode(kind, mode, k):
    return transition(kind, mode, k)


@njit(cache=True)
def drive_element(kind, p, u, w, f):
    """Force ``f[i]`` of one element (block ``p``, its state kept in it) driven along the
    elongations ``u[i]`` at rates ``w[i]``, its state committed at each point."""
    for i in range(u.shape[0]):
        init_state(kind, p, 0, u[i], w[i])
        f[i] = force(kind, p, 0, u[i], w[i], 0.0, natural_mode(kind, p, 0, u[i], w[i]))
        commit_state(kind, p, 0, u[i], w[i])


@njit(cache=True)
def element_force(kind, p, u, w, t):
    """Force of one element (parameter block ``p``) on its natural branch."""
    return force(kind, p, 0, u, w, t, natural_mode(kind, p, 0, u, w))

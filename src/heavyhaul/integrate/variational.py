"""The chain's flow and its derivative across events: variational equations with saltation.

The state of the map is ``z = [y, s]``: the mechanical state ``y = [x, v]`` and the
element states ``s`` (the envelope gear's force and elongation after the last step),
which the numerical map carries from step to step. :func:`flow` takes the same
event-aware RK4 steps as :func:`heavyhaul.integrate.kernels.event_step` (the same
branch freezing, the same crossings located on the same Hermite interpolants: the
trajectory is bit for bit the one the sections integrate) and carries a tangent matrix
``V = dz/dz0`` along:

* **between events**, the variational equations ``V' = J(t, y) V`` taken with the
  same RK4 stages as the trajectory (the stage states rebuilt from the step's slopes),
  with ``J`` from the elements' partial derivatives (``elements.partials``) on the
  frozen branches; this is the derivative of the RK4 map itself;
* **at an event** (an element's switching function ``g`` crossing zero at the located
  time), the saltation matrix ``S = I + (f+ - f-) grad(g)^T / (grad(g) . f-)``, with
  ``f-`` and ``f+`` the right-hand side on the old and the new branch at the crossing:
  the jump of the flow's derivative where the vector field is discontinuous (Aizerman
  & Gantmakher 1958; di Bernardo et al., *Piecewise-smooth Dynamical Systems*, 2008,
  ch. 2). ``grad(g) . f-`` is the rate at which the trajectory crosses the surface; it
  goes to zero at a grazing, where the derivative does not exist, so its smallest
  value over the run is returned (``info``);
* **after a step**, a stateful element's state update (the envelope gear: its force at
  the step's end and that elongation) differentiated, with its ``partials`` in the state.

A step that chatters (``MAX_EVENTS`` crossings: the sharp switch sticking, a Filippov
sliding motion the event step does not resolve) is finished by plain RK4 and its
tangent by the plain Jacobian; such steps are counted, and the matrix of a run with
them is not the derivative of a sliding flow.

The stateless kinds' switching functions are linear in ``(u, w)`` (the element protocol
says so), so their gradient is taken as a difference of unit steps, exact to rounding. A
kind whose branches read its state (the located envelope gear) has a continuous force
across its surfaces: its saltation is the identity, and its state's update at the event
is differentiated instead (:func:`event_tangent`).
"""

import math
from collections import namedtuple

import numpy as np
from numba import njit

from ..models.elements import E_KLOCK, ENVELOPE, ES_F, ES_U, MAX_STATE, MAX_SWITCHES
from .laws import envelope_bounds, located_rate, partials, switching, transition
from .laws import inside as _inside
from ._cache import guard
from .kernels import (BRANCH_KINDS, BRANCH_STATE, FLAGS, HOT, MAX_EVENTS, NONFINITE, OK,
                      S_CHATTER, S_EVENTS, S_STATUS, S_STEP, STATE_SIZE, _g, _uw, check, commit_one,
                      commit_states, first_crossing, init_states, new_work, rhs, rk4_step,
                      set_modes)

guard(__file__)

# info layout: the slowest crossing of a switching surface (|dg/dt|, in the units of g
# per second: m/s for a contact edge), its time, element and surface
I_RATE, I_TIME, I_ELEMENT, I_SURFACE = range(4)
# and the log of the mechanical phase volume's growth: the integral of the divergence of
# the right-hand side (RK4's quadrature over the stages) and the logs of the saltation
# determinants (grad(g) . f+) / (grad(g) . f-)
I_DIVERGENCE, I_LOG_SALTATION = 4, 5
INFO_SIZE = 6
# per surface (element, branch, k): crossings, the smallest inside margin g at a step's
# end while on that branch (in g's units), the slowest crossing rate |dg/dt|
SF_COUNT, SF_MARGIN, SF_RATE = range(3)
MAX_MODES = 8
# The envelope gear declares no switching function, but its lock and clip episodes have
# edges all the same: counted in the last branch slot of its element, surface 0 from
# locked to clipped and 1 back (margin and rate of the locked prediction against the
# envelope, in N and N/s), so that a change of the pattern reads as a grazing.
CLIP_SLOT = MAX_MODES - 1

# Tangent work: the four stage products J V, a stage tangent, a stage state, the partials,
# f- and f+ at an event.
TWork = namedtuple("TWork", "K1 K2 K3 K4 W tmp d fm fp tr")


@njit(**FLAGS)
def new_twork(m, q, nc):
    return TWork(np.empty((m, nc)), np.empty((m, nc)), np.empty((m, nc)), np.empty((m, nc)),
                 np.empty((q, nc)), np.empty(m), np.empty(2 + MAX_STATE), np.empty(m),
                 np.empty(m), np.zeros(1))


@njit(inline="always")
def _column_uw(V, c, n, a, b):
    """Tangent column c's elongation and rate of an element between nodes a and b."""
    du = 0.0
    dw = 0.0
    if a >= 0:
        du += V[a, c]
        dw += V[n + a, c]
    if b >= 0:
        du -= V[b, c]
        dw -= V[n + b, c]
    return du, dw


@njit(**HOT)
def jv(t, y, s, ch, modes, V, K, d, tr):
    """``K = J V``: the right-hand side's derivative in ``z = [y, s]`` on the branches
    ``modes``, applied to the tangent columns ``V`` (rows ``[y, s]``; ``K`` rows ``y``:
    the element states do not move within a step); ``tr[0]``: the trace of its
    mechanical part (the divergence of the right-hand side)."""
    n = ch.minv.shape[0]
    m = 2 * n
    nc = V.shape[1]
    for c in range(nc):
        for i in range(n):
            K[i, c] = V[n + i, c]
            K[n + i, c] = 0.0
    tr[0] = 0.0
    for e in range(ch.kind.shape[0]):
        ke = ch.kind[e]
        a = ch.a[e]
        b = ch.b[e]
        so = ch.soff[e]
        u, w = _uw(y, n, a, b)
        partials(ke, ch.p, ch.off[e], s, so, u, w, t, modes[e], d)
        # the divergence: d(accel_a)/d(v_a) = -dF/dw / m_a, likewise for b
        if a >= 0:
            tr[0] -= d[1] * ch.minv[a]
        if b >= 0:
            tr[0] -= d[1] * ch.minv[b]
        for c in range(nc):
            du, dw = _column_uw(V, c, n, a, b)
            df = d[0] * du + d[1] * dw
            if so >= 0:
                for i in range(STATE_SIZE[ke]):
                    df += d[2 + i] * V[m + so + i, c]
            if a >= 0:
                K[n + a, c] -= df
            if b >= 0:
                K[n + b, c] += df
    for c in range(nc):
        for i in range(n):
            K[n + i, c] *= ch.minv[i]


@njit(**HOT)
def tangent_rk4(t, h, y, s, ch, wk, tw, V, natural, info):
    """Advance ``V`` by the derivative of the RK4 step ``rk4_step(t, h, y, ...)`` just
    taken (its slopes in ``wk.k1..k4``); branches frozen (``wk.modes``) or, with
    ``natural``, read from each stage's state, as the plain step reads them."""
    m = y.shape[0]
    q = V.shape[0]
    nc = V.shape[1]
    hh = 0.5 * h
    div = 0.0
    for stage in range(4):
        if stage == 0:
            for i in range(m):
                tw.tmp[i] = y[i]
            for c in range(nc):
                for i in range(q):
                    tw.W[i, c] = V[i, c]
            ts, K = t, tw.K1
        else:
            c_h = hh if stage < 3 else h
            kp = wk.k1 if stage == 1 else (wk.k2 if stage == 2 else wk.k3)
            Kp = tw.K1 if stage == 1 else (tw.K2 if stage == 2 else tw.K3)
            for i in range(m):
                tw.tmp[i] = y[i] + c_h * kp[i]
            for c in range(nc):
                for i in range(m):
                    tw.W[i, c] = V[i, c] + c_h * Kp[i, c]
            ts = t + c_h
            K = tw.K2 if stage == 1 else (tw.K3 if stage == 2 else tw.K4)
        if natural:
            set_modes(tw.tmp, s, ch, wk.modes)
        jv(ts, tw.tmp, s, ch, wk.modes, tw.W, K, tw.d, tw.tr)
        div += tw.tr[0] * (2.0 if stage == 1 or stage == 2 else 1.0)
    h6 = h / 6.0
    info[I_DIVERGENCE] += h6 * div
    for c in range(nc):
        for i in range(m):
            V[i, c] += h6 * (tw.K1[i, c] + 2.0 * (tw.K2[i, c] + tw.K3[i, c]) + tw.K4[i, c])


@njit(inline="always")
def _rate_of(f, n, a, b):
    """The element's ``dw/dt`` from the right-hand side ``f``."""
    r = 0.0
    if a >= 0:
        r += f[n + a]
    if b >= 0:
        r -= f[n + b]
    return r


@njit(**HOT)
def saltation(t, y, s, ch, wk, tw, V, e, k, info, surf):
    """Switch element ``e`` across its surface ``k`` at the crossing ``(t, y)`` and apply
    the saltation matrix to ``V``; note the crossing's rate if it is the slowest yet."""
    n = ch.minv.shape[0]
    m = 2 * n
    a = ch.a[e]
    b = ch.b[e]
    ke = ch.kind[e]
    o = ch.off[e]
    mode = wk.modes[e]
    so = ch.soff[e]
    rhs(t, y, s, ch, wk, True, tw.fm)
    wk.modes[e] = transition(ke, mode, k)
    rhs(t, y, s, ch, wk, True, tw.fp)
    u, w = _uw(y, n, a, b)
    if BRANCH_STATE[ke]:  # the located envelope gear: its force is continuous
        surf[SF_COUNT, e, mode, k] += 1.0
        rate = located_rate(ch.p, o, s, so, u, w, _rate_of(tw.fm, n, a, b), mode, k)
        surf[SF_RATE, e, mode, k] = min(surf[SF_RATE, e, mode, k], abs(rate))
        if abs(rate) < info[I_RATE]:
            info[I_RATE], info[I_TIME], info[I_ELEMENT], info[I_SURFACE] = abs(rate), t, e, k
        return  # across, f+ = f-: the saltation is the identity
    g0 = switching(ke, ch.p, o, u, w, mode, k)
    gu = 0.5 * (switching(ke, ch.p, o, u + 1.0, w, mode, k)
                - switching(ke, ch.p, o, u - 1.0, w, mode, k))
    gw = 0.5 * (switching(ke, ch.p, o, u, w + 1.0, mode, k)
                - switching(ke, ch.p, o, u, w - 1.0, mode, k))
    rate = 0.0
    if a >= 0:
        rate += gu * tw.fm[a] + gw * tw.fm[n + a]
    if b >= 0:
        rate -= gu * tw.fm[b] + gw * tw.fm[n + b]
    surf[SF_COUNT, e, mode, k] += 1.0
    surf[SF_RATE, e, mode, k] = min(surf[SF_RATE, e, mode, k], abs(rate))
    if abs(rate) < info[I_RATE]:
        info[I_RATE] = abs(rate)
        info[I_TIME] = t
        info[I_ELEMENT] = e
        info[I_SURFACE] = k
    if rate == 0.0 or g0 != g0:  # tangential (a grazing): no derivative; V left as is
        return
    plus = 0.0
    if a >= 0:
        plus += gu * tw.fp[a] + gw * tw.fp[n + a]
    if b >= 0:
        plus -= gu * tw.fp[b] + gw * tw.fp[n + b]
    info[I_LOG_SALTATION] += math.log(abs(plus / rate)) if plus != 0.0 else -math.inf
    for c in range(V.shape[1]):
        du, dw = _column_uw(V, c, n, a, b)
        fac = (gu * du + gw * dw) / rate
        for i in range(m):
            V[i, c] += (tw.fp[i] - tw.fm[i]) * fac


@njit(**HOT)
def tangent_event_step(t, h, y, s, ch, wk, tw, V, info, surf):
    """``kernels.event_step`` (no recorder) with the tangent ``V`` carried along."""
    m = y.shape[0]
    modes = wk.modes
    tc = t
    rem = h
    for _ in range(MAX_EVENTS):
        rk4_step(tc, rem, y, s, ch, wk, True, wk.y1)
        first, fe, fk = first_crossing(tc, rem, y, s, ch, wk)
        if fe < 0:
            tangent_rk4(tc, rem, y, s, ch, wk, tw, V, False, info)
            for i in range(m):
                y[i] = wk.y1[i]
            tangent_branches(y, s, ch, tw, V, modes)
            return
        hc = first * rem
        if first < 1.0:
            rk4_step(tc, hc, y, s, ch, wk, True, wk.y1)
        tangent_rk4(tc, hc, y, s, ch, wk, tw, V, False, info)
        for i in range(m):
            y[i] = wk.y1[i]
        if BRANCH_STATE[ch.kind[fe]]:  # its state committed at the event, as event_step does
            event_tangent(tc + hc, fe, fk, y, s, ch, wk, tw, V)
            commit_one(y, s, ch, fe, modes[fe])
        saltation(tc + hc, y, s, ch, wk, tw, V, fe, fk, info, surf)
        wk.stat[S_EVENTS] += 1
        tc += hc
        rem -= hc
        if rem <= 1e-12 * h:
            tangent_branches(y, s, ch, tw, V, modes)
            return
    wk.stat[S_CHATTER] += 1
    rk4_step(tc, rem, y, s, ch, wk, False, wk.y1)
    tangent_rk4(tc, rem, y, s, ch, wk, tw, V, True, info)
    for i in range(m):
        y[i] = wk.y1[i]
    set_modes(y, s, ch, modes)


@njit(**HOT)
def margins(y, s, ch, modes, surf):
    """Note every surface's inside margin at the state y (on the current branches; a
    surface that needs the rate's derivative is not noted)."""
    n = ch.minv.shape[0]
    for e in range(ch.kind.shape[0]):
        ke = ch.kind[e]
        mode = modes[e]
        u, w = _uw(y, n, ch.a[e], ch.b[e])
        for k in range(MAX_SWITCHES):
            g = _g(ke, ch.p, ch.off[e], s, ch.soff[e], u, w, math.nan, mode,
                   k) * _inside(ke, mode, k)
            if g == g and g < surf[SF_MARGIN, e, mode, k]:
                surf[SF_MARGIN, e, mode, k] = g


@njit(**HOT)
def clip_watch(y, s, ch, h, cstate, surf, count):
    """Before a step's commit: each envelope gear's locked prediction against its
    envelopes (0 locked, 1 on the upper, -1 on the lower), with a change counted (when
    ``count``) and the margins and rates noted (see ``CLIP_SLOT``)."""
    n = ch.minv.shape[0]
    for e in range(ch.kind.shape[0]):
        if ch.kind[e] != ENVELOPE:
            continue
        o = ch.off[e]
        so = ch.soff[e]
        u, w = _uw(y, n, ch.a[e], ch.b[e])
        lo, hi = envelope_bounds(ch.p, o, u, w)
        f = s[so + ES_F] + ch.p[o + E_KLOCK] * (u - s[so + ES_U])
        new = 1 if f > hi else (-1 if f < lo else 0)
        if new == 0:
            surf[SF_MARGIN, e, CLIP_SLOT, 0] = min(surf[SF_MARGIN, e, CLIP_SLOT, 0],
                                                   min(f - lo, hi - f))
        else:
            surf[SF_MARGIN, e, CLIP_SLOT, 1] = min(surf[SF_MARGIN, e, CLIP_SLOT, 1],
                                                   f - hi if new > 0 else lo - f)
        if count and new != cstate[e]:
            k = 0 if new != 0 else 1
            surf[SF_COUNT, e, CLIP_SLOT, k] += 1.0
            over = (f - hi if new > 0 else lo - f) if new != 0 else min(f - lo, hi - f)
            surf[SF_RATE, e, CLIP_SLOT, k] = min(surf[SF_RATE, e, CLIP_SLOT, k], abs(over) / h)
        cstate[e] = new


@njit(**HOT)
def tangent_commit(y, s, ch, tw, V, modes):
    """The derivative of the element states' update after a step (before ``s`` is
    committed): the envelope gear's new force is its force at the step's end (partials in
    u, w and its old state), its new elongation the step's end's."""
    for e in range(ch.kind.shape[0]):
        if ch.soff[e] >= 0:
            commit_tangent(e, y, s, ch, tw, V, modes[e])


@njit(**HOT)
def tangent_branches(y, s, ch, tw, V, modes):
    """``kernels.commit_branches`` with its derivative."""
    for k in BRANCH_KINDS:
        for j in range(ch.kstart[k], ch.kstart[k + 1]):
            e = ch.order[j]
            commit_tangent(e, y, s, ch, tw, V, modes[e])
            commit_one(y, s, ch, e, modes[e])


@njit(**HOT)
def event_tangent(t, e, k, y, s, ch, wk, tw, V):
    """``commit_tangent`` of element e at its event across surface k, with the term in
    the crossing time: the new state is the old branch's force at the crossing, and the
    branch after it moves at its own rate, so a crossing later by ``dt`` changes the
    force after it by ``(dF_old/dt - dF_new/dt) dt``. At a smooth zero of the located
    gear's exit function that difference is zero (the rates are equal there); at the
    cusp of its envelope at ``w = 0`` (the rate factor's ``|w|``), where the exit
    function jumps through zero, it is not, and ``dt = -dw/(dw/dt)``."""
    n = ch.minv.shape[0]
    m = 2 * n
    a = ch.a[e]
    b = ch.b[e]
    so = ch.soff[e]
    mode = wk.modes[e]
    u, w = _uw(y, n, a, b)
    rhs(t, y, s, ch, wk, True, tw.fm)
    acc = _rate_of(tw.fm, n, a, b)
    d = tw.d
    partials(ch.kind[e], ch.p, ch.off[e], s, so, u, w, t, transition(ch.kind[e], mode, k), d)
    rate_new = d[0] * w + d[1] * acc
    commit_tangent(e, y, s, ch, tw, V, mode)  # leaves the old branch's partials in d
    jump = d[0] * w + d[1] * acc - rate_new
    if acc == 0.0 or jump == 0.0:
        return
    for c in range(V.shape[1]):
        _, dw = _column_uw(V, c, n, a, b)
        V[m + so + ES_F, c] -= jump * dw / acc


@njit(**HOT)
def commit_tangent(e, y, s, ch, tw, V, mode):
    """``tangent_commit`` of element e alone, on branch ``mode``. At the located gear's
    exit from an envelope the new anchor is the envelope's force there: its derivative
    takes no term in the crossing time's, for the locked and the envelope's rates are
    equal where the exit function is zero."""
    n = ch.minv.shape[0]
    m = 2 * n
    d = tw.d
    so = ch.soff[e]
    a = ch.a[e]
    b = ch.b[e]
    u, w = _uw(y, n, a, b)
    partials(ch.kind[e], ch.p, ch.off[e], s, so, u, w, 0.0, mode, d)
    for c in range(V.shape[1]):
        du, dw = _column_uw(V, c, n, a, b)
        df = (d[0] * du + d[1] * dw + d[2 + ES_F] * V[m + so + ES_F, c]
              + d[2 + ES_U] * V[m + so + ES_U, c])
        V[m + so + ES_F, c] = df
        V[m + so + ES_U, c] = du


@njit(**FLAGS)
def flow(z, step0, h, n_steps, every, ch, V, u_bound, rows, info, stat, surf):
    """Integrate ``n_steps`` event RK4 steps of size ``h`` from ``z = [y, s]`` at step
    ``step0`` (time ``step0 h``), in place, with the tangent ``V`` (rows ``[y, s]``, any
    number of columns; none: the trajectory only). Every ``every`` steps (0: never) the
    state is saved into the next row of ``rows``. ``stat``: status, steps, events,
    chattering steps; ``info``: the slowest crossing (see ``I_*``); ``surf``: per surface
    (see ``SF_*``), for locating a grazing from either side."""
    n = ch.minv.shape[0]
    m = 2 * n
    y = z[:m].copy()
    s = z[m:].copy()
    stat[:] = 0
    info[I_RATE] = math.inf
    info[I_TIME] = math.nan
    info[I_ELEMENT] = -1.0
    info[I_SURFACE] = -1.0
    info[I_DIVERGENCE] = 0.0
    info[I_LOG_SALTATION] = 0.0
    surf[SF_COUNT] = 0.0
    surf[SF_MARGIN] = math.inf
    surf[SF_RATE] = math.inf
    wk = new_work(m, ch.kind.shape[0], stat)
    tw = new_twork(m, z.shape[0], V.shape[1])
    set_modes(y, s, ch, wk.modes)
    init_states(y, s, ch)
    cstate = np.zeros(ch.kind.shape[0], dtype=np.int64)
    clip_watch(y, s, ch, h, cstate, surf, False)  # where the run starts
    surf[SF_MARGIN] = math.inf
    tangent = V.shape[1] > 0
    r = 0
    stat[S_STEP] = n_steps
    for k in range(n_steps):
        t = (step0 + k) * h
        tangent_event_step(t, h, y, s, ch, wk, tw, V, info, surf)
        margins(y, s, ch, wk.modes, surf)
        st = check(y, ch, u_bound)
        if st != OK:
            stat[S_STATUS] = st
            stat[S_STEP] = k + 1
            break
        clip_watch(y, s, ch, h, cstate, surf, True)
        if tangent:
            tangent_commit(y, s, ch, tw, V, wk.modes)
        commit_states(y, s, ch)
        if every > 0 and (k + 1) % every == 0 and r < rows.shape[0]:
            for i in range(m):
                rows[r, i] = y[i]
            for i in range(s.shape[0]):
                rows[r, m + i] = s[i]
            r += 1
    for i in range(m):
        z[i] = y[i]
    for i in range(s.shape[0]):
        z[m + i] = s[i]
    for c in range(V.shape[1]):
        for i in range(V.shape[0]):
            if not (V[i, c] - V[i, c] == 0.0):
                stat[S_STATUS] = NONFINITE

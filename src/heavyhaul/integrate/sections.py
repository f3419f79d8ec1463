"""Section kernels: stroboscopic and impact sections and the largest Lyapunov exponent.

One forced trajectory is integrated period by period (an integer number of
steps per forcing period), with

* the state at the end of every recorded period (the stroboscopic section at
  phase ``phi0``, which the driver puts on the step grid),
* every entry into buff (``Y = d``, ``Ydot > 0``) or draft (``Y = -d``,
  ``Ydot < 0``) contact during the record (the impact section, paper Eq. 10),
  located inside the step: by the event-aware step itself, or for plain RK4 on
  the step's cubic Hermite interpolant,
* optionally a second trajectory ``d0`` away, renormalised to ``d0`` at the end
  of every period (Benettin's method); the mean log growth over the record is the
  largest Lyapunov exponent (1/s). Each copy keeps its own branches, so the
  estimate is valid across impacts and branch switches. A twin that merges with
  the trajectory to rounding (strong contraction) counts as a contraction to
  ``MERGED`` times the state's size and is started again.

``sweep`` runs many parameter sets (same chain structure, stacked parameter
arrays) in parallel with ``prange``; each point is independent, so the result
equals the serial run.

Stateful elements (the envelope gear) keep their state in an element state
vector, one for the trajectory and one for its twin; the state is part of the
separation (scaled to a length by ``elements.state_scale``: the force over the
locked stiffness) and is rescaled with it at every renormalisation. A start row
carries the element states after the mechanical state (nan: set from the
mechanical state), and ``yend`` returns them the same way, so continuation
carries the gear's force state too.

The step is :func:`heavyhaul.integrate.kernels.step`, the same one
``kernels.integrate`` takes.
"""

import math
from collections import namedtuple

import numpy as np
from numba import njit, prange

from .laws import state_scale
from ._cache import guard
from .kernels import (FLAGS, HOT, R_COUNT, R_E, R_LOST, R_ON, S_CHATTER, STAT_SIZE, STATE_SIZE,
                      Chain, Recorder, _uw, check, commit_states, init_states, new_work, no_recorder,
                      save_row, set_modes, step)

guard(__file__)

P_STATUS, P_STEP, P_NIMP, P_LOST, P_CHATTER, P_MERGED = range(6)
RES_SIZE = 6

MERGED = 1e-14  # twin closer than this times the state's size: merged to rounding

# One point's run: step, steps per period, steps before the first period (phase),
# transient and recorded periods, method, bound, twin distance (0: no exponent), and
# the contact element whose entries make the impact section (-1: none).
Orbit = namedtuple("Orbit", "h n_per n_pre n_trans n_rec method u_bound d0 contact_e")
# One point's outputs (stacked over points for a sweep).
Sections = namedtuple("Sections", "strobe rt ry rs res lam yend")
# What differs between the points of a sweep.
Points = namedtuple("Points", "Y0 H NPER NPRE MINV PS")


@njit(inline="always")
def _scale(y):
    s = 1e-300
    for i in range(y.shape[0]):
        s = max(s, abs(y[i]))
    return s


@njit(**HOT)
def _distance(y, z, s, zs, ch):
    """Separation of the twin (z, zs) from the trajectory (y, s), element states as
    lengths."""
    d = 0.0
    for i in range(y.shape[0]):
        d += (z[i] - y[i]) ** 2
    for e in range(ch.kind.shape[0]):
        so = ch.soff[e]
        if so < 0:
            continue
        for i in range(STATE_SIZE[ch.kind[e]]):
            c = state_scale(ch.kind[e], ch.p, ch.off[e], i)
            if c != 0.0:
                d += ((zs[so + i] - s[so + i]) * c) ** 2
    return math.sqrt(d)


@njit(**HOT)
def _renormalise(y, z, s, zs, ch, factor, d0):
    """The twin moved to the trajectory plus ``factor`` times its separation (the
    element states with it, at the twin's new elongations); with ``factor = 0`` it
    starts again ``d0`` away in the first coordinate."""
    for i in range(y.shape[0]):
        z[i] = y[i] + (z[i] - y[i]) * factor
    z[0] += d0
    n = ch.minv.shape[0]
    for e in range(ch.kind.shape[0]):
        so = ch.soff[e]
        if so < 0:
            continue
        u, _ = _uw(z, n, ch.a[e], ch.b[e])
        for i in range(STATE_SIZE[ch.kind[e]]):
            if state_scale(ch.kind[e], ch.p, ch.off[e], i) != 0.0:
                zs[so + i] = s[so + i] + (zs[so + i] - s[so + i]) * factor
            else:
                zs[so + i] = u


@njit(**HOT)
def _orbit(y, s, z, zs, op, ch, wk, wz, rec, norec, out):
    m = y.shape[0]
    res = out.res
    acc = 0.0
    k = 0
    total = op.n_pre + (op.n_trans + op.n_rec) * op.n_per
    twin = op.d0 > 0
    while k < total:
        period = (k - op.n_pre) // op.n_per if k >= op.n_pre else -1
        rec.ri[R_ON] = 1 if (period >= op.n_trans and op.contact_e >= 0) else 0
        t = k * op.h
        step(t, op.h, y, s, ch, wk, rec, op.method)
        commit_states(y, s, ch)
        if twin:
            step(t, op.h, z, zs, ch, wz, norec, op.method)
            commit_states(z, zs, ch)
        k += 1
        st = check(y, ch, op.u_bound)
        if st != 0:
            res[P_STATUS] = st
            res[P_STEP] = k
            return acc
        if k >= op.n_pre and (k - op.n_pre) % op.n_per == 0:
            kk = (k - op.n_pre) // op.n_per - 1
            if kk >= op.n_trans:
                for i in range(m):
                    out.strobe[kk - op.n_trans, i] = y[i]
            if twin:
                ok, da = twin_period(y, s, z, zs, ch, wz.modes, op.d0, kk >= op.n_trans, res)
                if not ok:
                    res[P_STATUS] = 1
                    res[P_STEP] = k
                    return acc
                acc += da
    return acc


@njit(**HOT)
def twin_period(y, s, z, zs, ch, zmodes, d0, recorded, res):
    """The end of a period for the twin (z, zs) of (y, s): its log growth (counted if
    ``recorded``) and its renormalisation to ``d0``; False if the separation is not
    finite."""
    dist = _distance(y, z, s, zs, ch)
    if not (dist < 1e300):
        return False, 0.0
    da = 0.0
    floor = MERGED * _scale(y)
    if dist <= floor:
        # the twin merged with the trajectory to rounding: a contraction of at least
        # d0/floor this period; start it again d0 away
        if recorded:
            da = math.log(floor / d0)
            res[P_MERGED] += 1
        _renormalise(y, z, s, zs, ch, 0.0, d0)
    else:
        if recorded:
            da = math.log(dist / d0)
        _renormalise(y, z, s, zs, ch, d0 / dist, 0.0)
    set_modes(z, zs, ch, zmodes)
    return True, da


@njit(**HOT)
def start_point(y0, y, s, z, zs, op, ch, wk, wz):
    """The start of one point into given buffers: the trajectory ``(y, s)`` from the row
    ``y0 = [y, s]`` (element states nan where the row has none, then set from ``y``), its
    twin ``(z, zs)`` ``op.d0`` away in the first coordinate, the branches of both in
    ``wk.modes`` and ``wz.modes``. ``orbit_point`` allocates the buffers; the CUDA
    kernel (:mod:`heavyhaul.integrate.gpu`) passes its thread's own."""
    m = y.shape[0]
    for i in range(m):
        y[i] = y0[i]
    for i in range(s.shape[0]):
        s[i] = math.nan
    for i in range(min(s.shape[0], y0.shape[0] - m)):
        s[i] = y0[m + i]
    init_states(y, s, ch)
    for i in range(m):
        z[i] = y[i]
    for i in range(s.shape[0]):
        zs[i] = s[i]
    if op.d0 > 0:
        z[0] += op.d0
    set_modes(y, s, ch, wk.modes)
    set_modes(z, zs, ch, wz.modes)


@njit(**HOT)
def run_point(y, s, z, zs, op, ch, wk, wz, rec, norec, out):
    """The periods of one point started by ``start_point`` and its outputs into the
    ``Sections`` ``out`` (see ``orbit_point``); ``rec`` records the impact section,
    ``norec`` is the twin's recorder that records nothing."""
    for i in range(out.res.shape[0]):
        out.res[i] = 0
    out.lam[0] = math.nan
    acc = _orbit(y, s, z, zs, op, ch, wk, wz, rec, norec, out)
    out.res[P_NIMP] = rec.ri[R_COUNT]
    out.res[P_LOST] = rec.ri[R_LOST]
    out.res[P_CHATTER] = wk.stat[S_CHATTER]
    if op.d0 > 0 and out.res[P_STATUS] == 0 and op.n_rec > 0:
        out.lam[0] = acc / (op.n_rec * op.n_per * op.h)
    save_row(out.yend, y, s)


@njit(**FLAGS)
def orbit_point(y0, op, ch, out):
    """Integrate one parameter set from ``y0 = [y, s]``; fill the ``Sections`` ``out``.

    ``op.n_pre`` steps are taken first to put the strobe at its phase. ``out.res``
    receives [status, failing step, impacts recorded, impacts lost, chattering
    steps of the event method, recorded periods in which the twin merged (then
    ``lam`` is an upper bound)]; ``out.lam[0]`` the largest Lyapunov exponent if
    ``op.d0 > 0`` (else nan); ``out.yend`` the final ``[y, s]``.
    """
    m = 2 * ch.minv.shape[0]
    ne = ch.kind.shape[0]
    y = np.empty(m)
    s = np.empty(ch.n_state)
    z = np.empty(m)
    zs = np.empty(ch.n_state)
    stat = np.zeros(STAT_SIZE, dtype=np.int64)
    wk = new_work(m, ne, stat)
    wz = new_work(m, ne, stat)
    start_point(y0, y, s, z, zs, op, ch, wk, wz)
    ri = np.zeros(4, dtype=np.int64)
    ri[R_E] = op.contact_e
    run_point(y, s, z, zs, op, ch, wk, wz, Recorder(ri, out.rt, out.ry, out.rs), no_recorder(m),
              out)


@njit(cache=True, parallel=True)
def sweep(pts, op, ch, out):
    """``orbit_point`` for every point of ``pts`` (same structure ``ch``, its own masses
    and parameters), in parallel; ``op`` gives the shared settings (its ``h``,
    ``n_per``, ``n_pre`` are taken per point from ``pts``)."""
    for j in prange(pts.PS.shape[0]):
        opj = Orbit(pts.H[j], pts.NPER[j], pts.NPRE[j], op.n_trans, op.n_rec, op.method,
                    op.u_bound, op.d0, op.contact_e)
        chj = Chain(pts.MINV[j], ch.a, ch.b, ch.kind, ch.off, ch.soff, pts.PS[j], ch.order,
                    ch.kstart, ch.n_state)
        outj = Sections(out.strobe[j], out.rt[j], out.ry[j], out.rs[j], out.res[j], out.lam[j],
                        out.yend[j])
        orbit_point(pts.Y0[j], opj, chj, outj)


def orbit(h, n_per, n_pre, n_trans, n_rec, method, u_bound, d0, contact_e) -> Orbit:
    return Orbit(float(h), int(n_per), int(n_pre), int(n_trans), int(n_rec), int(method),
                 float(u_bound), float(d0), int(contact_e))

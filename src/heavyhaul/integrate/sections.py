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

Stateful elements (the envelope gear) keep their state in a private copy of
the parameter block, one for the trajectory and one for its twin; the force
state is part of the separation (over the locked stiffness, in m) and is
rescaled with it at every renormalisation. A start row longer than the
mechanical state carries the element states after it (the layout of
``kernels.save_state``; nan: set from the mechanical state), and ``yend``
returns them the same way, so continuation carries the gear's force state too.
"""

import math

import numpy as np
from numba import njit, prange

from ..models.elements import E_F, E_KLOCK, E_U, ENVELOPE, natural_mode
from ._cache import guard
from .kernels import (RK4, R_COUNT, R_E, R_LOST, R_ON, S_CHATTER, _check, _uw, commit_all,
                      event_step, init_all, load_state, plain_impacts, rk4_step, save_state)

guard(__file__)

P_STATUS, P_STEP, P_NIMP, P_LOST, P_CHATTER, P_MERGED = range(6)
RES_SIZE = 6


MERGED = 1e-14  # twin closer than this times the state's size: merged to rounding


@njit(cache=True)
def _scale(y):
    s = 1e-300
    for i in range(y.shape[0]):
        s = max(s, abs(y[i]))
    return s


@njit(cache=True)
def _norm(y1, y2):
    s = 0.0
    for i in range(y1.shape[0]):
        s += (y2[i] - y1[i]) ** 2
    return math.sqrt(s)


@njit(cache=True)
def _state_gap2(kind, off, p, pz):
    """Squared distance of the twin's element states, force over the locked stiffness (m)."""
    s = 0.0
    for e in range(kind.shape[0]):
        if kind[e] == ENVELOPE:
            s += ((pz[off[e] + E_F] - p[off[e] + E_F]) / p[off[e] + E_KLOCK]) ** 2
    return s


@njit(cache=True)
def _rescale_state(z, n, kind, a, b, off, p, pz, factor):
    """The twin's element states after renormalisation: their offsets from the
    trajectory's scaled by ``factor`` like the rest of the state, at the twin's new
    elongations."""
    for e in range(kind.shape[0]):
        if kind[e] == ENVELOPE:
            o = off[e]
            pz[o + E_F] = p[o + E_F] + (pz[o + E_F] - p[o + E_F]) * factor
            u, w = _uw(z, n, a[e], b[e])
            pz[o + E_U] = u


@njit(cache=True)
def orbit_point(y0, h, n_per, n_pre, n_trans, n_rec, method, u_bound, minv, kind, a, b, off, p,
                contact_e, d0, strobe, rt, ry, rs, res, lam, yend):
    """Integrate one parameter set; fill ``strobe`` (n_rec, 2n), impacts, ``lam``, ``yend``.

    ``n_pre`` steps are taken first to put the strobe at its phase. ``res``
    receives [status, failing step, impacts recorded, impacts lost, chattering
    steps of the event method, recorded periods in which the twin merged (then
    ``lam`` is an upper bound)]; ``lam[0]``
    the largest Lyapunov exponent if ``d0 > 0`` (else nan).
    """
    n = minv.shape[0]
    m = 2 * n
    y = y0[:m].copy()
    z = y0[:m].copy()
    p = p.copy()
    load_state(y0, m, kind, off, p)
    init_all(y, n, kind, a, b, off, p)
    pz = p.copy()
    stateful = False
    for e in range(kind.shape[0]):
        stateful = stateful or kind[e] == ENVELOPE
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    tmp = np.empty(m)
    y1 = np.empty(m)
    f1 = np.empty(m)
    ne = kind.shape[0]
    modes = np.zeros(ne, dtype=np.int64)
    zmodes = np.zeros(ne, dtype=np.int64)
    stat = np.zeros(5, dtype=np.int64)
    ri = np.zeros(4, dtype=np.int64)
    ri[R_E] = contact_e
    nori = np.zeros(4, dtype=np.int64)
    nori[R_E] = -1
    if d0 > 0:
        z[0] += d0
    for e in range(ne):
        u, w = _uw(y, n, a[e], b[e])
        modes[e] = natural_mode(kind[e], p, off[e], u, w)
        u, w = _uw(z, n, a[e], b[e])
        zmodes[e] = natural_mode(kind[e], p, off[e], u, w)
    res[:] = 0
    lam[0] = math.nan
    acc = 0.0
    step = 0
    total = n_pre + (n_trans + n_rec) * n_per
    while step < total:
        k = (step - n_pre) // n_per if step >= n_pre else -1
        ri[R_ON] = 1 if (k >= n_trans and contact_e >= 0) else 0
        t = step * h
        if method == RK4:
            rk4_step(t, h, y, y1, n, minv, kind, a, b, off, p, modes, False, k1, k2, k3, k4, tmp)
            if ri[R_ON] == 1:
                plain_impacts(t, h, y, k1, y1, f1, n, minv, kind, a, b, off, p, modes,
                               ri, rt, ry, rs, tmp)
            for i in range(m):
                y[i] = y1[i]
        else:
            event_step(t, h, y, n, minv, kind, a, b, off, p, modes, k1, k2, k3, k4, tmp, y1, f1,
                       stat, ri, rt, ry, rs)
        if stateful:
            commit_all(y, n, kind, a, b, off, p)
        if d0 > 0:
            if method == RK4:
                rk4_step(t, h, z, y1, n, minv, kind, a, b, off, pz, zmodes, False,
                         k1, k2, k3, k4, tmp)
                for i in range(m):
                    z[i] = y1[i]
            else:
                event_step(t, h, z, n, minv, kind, a, b, off, pz, zmodes, k1, k2, k3, k4, tmp,
                           y1, f1, stat, nori, rt, ry, rs)
            if stateful:
                commit_all(z, n, kind, a, b, off, pz)
        step += 1
        s = _check(y, n, kind, a, b, u_bound)
        if s != 0:
            res[P_STATUS] = s
            res[P_STEP] = step
            break
        if step >= n_pre and (step - n_pre) % n_per == 0:
            kk = (step - n_pre) // n_per - 1
            if kk >= n_trans:
                for i in range(m):
                    strobe[kk - n_trans, i] = y[i]
            if d0 > 0:
                dist = _norm(y, z)
                if stateful:
                    dist = math.sqrt(dist * dist + _state_gap2(kind, off, p, pz))
                if not (dist < 1e300):
                    res[P_STATUS] = 1
                    res[P_STEP] = step
                    break
                floor = MERGED * _scale(y)
                if dist <= floor:
                    # the twin merged with the trajectory to rounding: a contraction of
                    # at least d0/floor this period; start it again d0 away
                    if kk >= n_trans:
                        acc += math.log(floor / d0)
                        res[P_MERGED] += 1
                    for i in range(m):
                        z[i] = y[i]
                    z[0] += d0
                    if stateful:
                        _rescale_state(z, n, kind, a, b, off, p, pz, 0.0)
                else:
                    if kk >= n_trans:
                        acc += math.log(dist / d0)
                    for i in range(m):
                        z[i] = y[i] + (z[i] - y[i]) * (d0 / dist)
                    if stateful:
                        _rescale_state(z, n, kind, a, b, off, p, pz, d0 / dist)
                for e in range(ne):
                    u, w = _uw(z, n, a[e], b[e])
                    zmodes[e] = natural_mode(kind[e], p, off[e], u, w)
    res[P_NIMP] = ri[R_COUNT]
    res[P_LOST] = ri[R_LOST]
    res[P_CHATTER] = stat[S_CHATTER]
    if d0 > 0 and res[P_STATUS] == 0 and n_rec > 0:
        lam[0] = acc / (n_rec * n_per * h)
    for i in range(m):
        yend[i] = y[i]
    save_state(yend, m, kind, off, p)


@njit(cache=True, parallel=True)
def sweep(Y0, H, NPER, NPRE, n_trans, n_rec, method, u_bound, minv, kind, a, b, off, PS,
          contact_e, d0, STROBE, RT, RY, RS, RES, LAM, YEND):
    """``orbit_point`` for every row of the stacked inputs, in parallel."""
    for j in prange(PS.shape[0]):
        orbit_point(Y0[j], H[j], NPER[j], NPRE[j], n_trans, n_rec, method, u_bound, minv[j],
                    kind, a, b, off, PS[j], contact_e, d0, STROBE[j], RT[j], RY[j], RS[j],
                    RES[j], LAM[j], YEND[j])


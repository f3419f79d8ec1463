"""Adaptive Dormand-Prince 5(4) with event location, for orbit sweeps.

``orbit_diagram(..., integrator="dp5", rtol=...)`` and ``--integrator dp5`` run it
(``sweep.local`` calls :func:`dp5_sweep` per batch). It came from issue 13, goal 5
("time to a trustworthy answer"): an embedded adaptive pair reaches step-converged
labels in about 1.9x less CPU time than fixed-step ``rk4_event`` checked at half its
step, the gain being the check (half the tolerance costs about 5 % more evaluations,
half the step 100 %) (benchmarks/dp5.py, benchmarks/results/dp5.md).

The method
    Dormand-Prince 5(4) (the tableau of scipy's ``RK45``), first same as last,
    local extrapolation, error norm ``rms(err_i / (atol + rtol max(|y0_i|, |y1_i|)))``
    and Hairer's PI step control (``DOPRI5``: exponents 0.17 and 0.04, factors in
    [0.2, 10], safety 0.9), a largest step ``hmax``.

Events (the semantics of ``kernels.event_step``)
    Every element's branch is frozen over a step (its law extended smoothly past its
    surfaces, ``kernels.rhs(..., frozen=True)``), so the error estimate sees smooth
    pieces only. After an accepted step every switching function of the current
    branch is evaluated on the step's quartic dense output (Shampine's, scipy's
    ``RK45.P``) at ``nsample`` equally spaced fractions (the last is the step's end
    itself): a sign change that leaves the branch's inside is located by bisection
    between the last sample inside and the first outside, the earliest crossing over
    all elements (and both copies, with the Lyapunov twin) is taken, the step is
    redone from its start to that time on the frozen branches, the branch switches
    (``elements.transition``) and the integration restarts there (first stage
    recomputed on the new branch). A contact entry from the free slack is recorded
    there (the impact section). Sampling the inside of the step as well as its end
    catches a contact that opens and closes within one (long) step, which the
    end-of-step check alone would miss; episodes shorter than ``h / nsample`` can
    still be missed.

Strobe points
    The steps are clipped so that each period end ``t = t_pre + k T`` is hit exactly
    (a clipped step does not shrink the next period's first step).

The Lyapunov twin runs in lock step: the same steps (the error norm is the larger
of the two copies'), each copy with its own branches; a crossing of either copy
splits the step of both. So the twin's separation holds no step-selection noise;
it is renormalised at every period end by ``sections.twin_period``, as the fixed-
step sweep does.

Not handled (the limits): sliding on the sharp switch (a run of
``MAX_STALL`` crossings without progress stops with status ``CHATTER``, the point
labelled diverged); the envelope gear, refused: its force state is committed after
every accepted step, so with adaptive steps the hysteresis law itself depends on the
step (measured: strobe points that do not converge in rtol, aperiodic where
rk4_event finds 1P). A contact that opens and closes within ``h / nsample`` is
missed. No SIMD lanes.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, prange

from ..models.elements import FREE, MAX_SWITCHES
from .laws import inside as _inside
from .laws import switching, transition
from ._cache import guard
from .kernels import (FLAGS, HOT, R_COUNT, R_E, R_LOST, R_ON, STAT_SIZE, Chain, Recorder, _uw,
                      check, commit_states, init_states, new_work, no_recorder, rec_add, rhs,
                      save_row, set_modes)
from .sections import P_MERGED, RES_SIZE, twin_period

guard(__file__)

# Dormand-Prince 5(4), as scipy's RK45 (the tableau is written out in ``stages``).
# Shampine's quartic continuous extension: y(th) = y0 + h sum_l K_l sum_c P[l, c] th^(c+1)
_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408,
     701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423]])

SAFETY, FAC_MIN, FAC_MAX = 0.9, 0.2, 10.0
EXPO1, BETA = 0.2 - 0.04 * 0.75, 0.04  # Hairer's DOPRI5 PI control
MAX_STALL = 16  # crossings in a row, each within STALL_DT of the last: chattering
STALL_DT = 1e-13  # (relative to the period)
BISECT = 52
REFINE_ITERS, REFINE_TOL = 3, 1e-14  # Newton on the crossing of the step's own solution

OK, NONFINITE, BOUND, CHATTER, TOO_SMALL = 0, 1, 2, 3, 4
# counters: accepted steps, rejected steps, events, rhs evaluations
C_STEPS, C_REJECT, C_EVENTS, C_RHS = range(4)
N_COUNT = 4

# One copy of the state being integrated: kernels.Work (modes, forces, stat) and the
# stages K (7, m), the step's end y1, a stage argument tmp, the dense coefficients Q (m, 4).
Copy = namedtuple("Copy", "y s wk K y1 tmp Q")
# Control: ctl = [h proposal, previous error norm, 1 if the last try was rejected];
# the settings in Tol (u_bound: the elongation bound checked after every step;
# stiff_cap: the largest h * rho, rho the stiffness estimate of ``stiffness``).
Tol = namedtuple("Tol", "rtol atol hmax nsample u_bound stiff_cap")


@njit(**FLAGS)
def new_copy(y, s, ne):
    m = y.shape[0]
    wk = new_work(m, ne, np.zeros(STAT_SIZE, dtype=np.int64))
    return Copy(y, s, wk, np.zeros((7, m)), np.empty(m), np.empty(m), np.zeros((m, 4)))


@njit(**HOT)
def first_stage(t, c, ch, cnt):
    """K[0] = f(t, y) on the copy's frozen branches."""
    rhs(t, c.y, c.s, ch, c.wk, True, c.K[0])
    cnt[C_RHS] += 1


# the tableau's entries as literals, so that the stage sums compile to constants
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1, E3, E4, E5, E6, E7 = (-71 / 57600, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525,
                          1 / 40)
assert abs(B1 + B3 + B4 + B5 + B6 - 1) < 1e-15 and abs(E1 + E3 + E4 + E5 + E6 + E7) < 1e-15
assert np.allclose(_P.sum(axis=1), [B1, 0, B3, B4, B5, B6, 0])  # the extension ends at y1


@njit(**HOT)
def stages(t, h, c, ch, cnt):
    """Stages 2..7 of a step h from (t, c.y) (K[0] given); the 5th-order end in c.y1 and
    its slope in K[6] (first same as last)."""
    m = c.y.shape[0]
    K = c.K
    y = c.y
    tmp = c.tmp
    s = c.s
    wk = c.wk
    for i in range(m):
        tmp[i] = y[i] + h * (A21 * K[0, i])
    rhs(t + h / 5, tmp, s, ch, wk, True, K[1])
    for i in range(m):
        tmp[i] = y[i] + h * (A31 * K[0, i] + A32 * K[1, i])
    rhs(t + 0.3 * h, tmp, s, ch, wk, True, K[2])
    for i in range(m):
        tmp[i] = y[i] + h * (A41 * K[0, i] + A42 * K[1, i] + A43 * K[2, i])
    rhs(t + 0.8 * h, tmp, s, ch, wk, True, K[3])
    for i in range(m):
        tmp[i] = y[i] + h * (A51 * K[0, i] + A52 * K[1, i] + A53 * K[2, i] + A54 * K[3, i])
    rhs(t + h * (8 / 9), tmp, s, ch, wk, True, K[4])
    for i in range(m):
        tmp[i] = y[i] + h * (A61 * K[0, i] + A62 * K[1, i] + A63 * K[2, i] + A64 * K[3, i]
                             + A65 * K[4, i])
    rhs(t + h, tmp, s, ch, wk, True, K[5])
    for i in range(m):
        c.y1[i] = y[i] + h * (B1 * K[0, i] + B3 * K[2, i] + B4 * K[3, i] + B5 * K[4, i]
                              + B6 * K[5, i])
    rhs(t + h, c.y1, s, ch, wk, True, K[6])
    cnt[C_RHS] += 6


@njit(**HOT)
def error_norm(h, c, rtol, atol):
    """RMS of the embedded error estimate over atol + rtol max(|y0|, |y1|)."""
    m = c.y.shape[0]
    K = c.K
    acc = 0.0
    for i in range(m):
        e = (E1 * K[0, i] + E3 * K[2, i] + E4 * K[3, i] + E5 * K[4, i] + E6 * K[5, i]
             + E7 * K[6, i])
        sc = atol + rtol * max(abs(c.y[i]), abs(c.y1[i]))
        r = h * e / sc
        acc += r * r
    return math.sqrt(acc / m)


@njit(**HOT)
def stiffness(c):
    """Hairer's estimate of the local stiffness rho (1/s): stages 6 and 7 are both taken
    at t + h, from tmp (stage 6's argument) and y1, so ``|K7 - K6| / |y1 - tmp|`` is a
    difference quotient of f along the direction where the error lives: the dominant
    eigenvalue's size when the step is stability-limited (DOPRI5's stiffness test)."""
    m = c.y.shape[0]
    num = 0.0
    den = 0.0
    for i in range(m):
        a = c.K[6, i] - c.K[5, i]
        b = c.y1[i] - c.tmp[i]
        num += a * a
        den += b * b
    if den > 0.0:
        return math.sqrt(num / den)
    return 0.0


@njit(**HOT)
def dense_coefficients(c):
    m = c.y.shape[0]
    for i in range(m):
        for q in range(4):
            acc = 0.0
            for l in range(7):
                acc += c.K[l, i] * _P[l, q]
            c.Q[i, q] = acc


@njit(inline="always")
def _dense(c, i, th, h):
    Q = c.Q
    return c.y[i] + h * th * (Q[i, 0] + th * (Q[i, 1] + th * (Q[i, 2] + th * Q[i, 3])))


@njit(inline="always")
def _uw_dense(c, n, ai, bi, th, h):
    u = 0.0
    w = 0.0
    if ai >= 0:
        u += _dense(c, ai, th, h)
        w += _dense(c, n + ai, th, h)
    if bi >= 0:
        u -= _dense(c, bi, th, h)
        w -= _dense(c, n + bi, th, h)
    return u, w


@njit(**HOT)
def first_crossing(h, c, ch, nsample):
    """(fraction, element, surface) of the earliest crossing out of a frozen branch in
    the accepted step (c.y to c.y1) on its dense output; fraction 2 if none."""
    n = ch.minv.shape[0]
    modes = c.wk.modes
    first = 2.0
    fe = -1
    fk = 0
    dense_done = False
    for e in range(ch.kind.shape[0]):
        ke = ch.kind[e]
        ai = ch.a[e]
        bi = ch.b[e]
        for k in range(MAX_SWITCHES):
            s_in = _inside(ke, modes[e], k)
            u1, w1 = _uw(c.y1, n, ai, bi)
            g1 = switching(ke, ch.p, ch.off[e], u1, w1, modes[e], k)
            if not (g1 == g1):  # no such surface on this branch
                continue
            if not dense_done:
                dense_coefficients(c)
                dense_done = True
            lo = 0.0
            hi = -1.0
            for j in range(1, nsample + 1):
                if j == nsample:
                    g = g1
                else:
                    th = j / nsample
                    um, wm = _uw_dense(c, n, ai, bi, th, h)
                    g = switching(ke, ch.p, ch.off[e], um, wm, modes[e], k)
                if g * s_in < 0.0:
                    hi = j / nsample
                    break
                lo = j / nsample
            if hi < 0.0 or lo >= first:
                continue
            for _it in range(BISECT):  # lo inside, hi outside
                mid = 0.5 * (lo + hi)
                um, wm = _uw_dense(c, n, ai, bi, mid, h)
                if switching(ke, ch.p, ch.off[e], um, wm, modes[e], k) * s_in >= 0.0:
                    lo = mid
                else:
                    hi = mid
                if hi - lo < 1e-16:
                    break
            if hi < first:
                first = hi
                fe = e
                fk = k
    return first, fe, fk


@njit(inline="always")
def _g_dense(c, ch, e, k, th, h):
    """Switching function k of element e of copy c, signed positive inside, on the
    step's dense output."""
    u, w = _uw_dense(c, ch.minv.shape[0], ch.a[e], ch.b[e], th, h)
    mode = c.wk.modes[e]
    return switching(ch.kind[e], ch.p, ch.off[e], u, w, mode, k) * _inside(ch.kind[e], mode, k)


@njit(**HOT)
def refine_crossing(t, h, th, A, B, twin, C, e, k, ch, cnt):
    """Newton on the redone step's end: the crossing located on the dense output (of
    quartic accuracy) misses the surface of the step's own fifth-order solution by the
    dense output's error; at the contact edge, where the damping force ``Cc Ydot``
    switches on, that error in the switching time moves the state by ``Cc dg / m``, and
    differently for the Lyapunov twin, whose crossing may be located on another step's
    dense output: a kick in the twin's separation that is not O(d0). Iterating on
    ``g(y(t + th h)) = 0`` with the redone steps puts every switch on the surface of the
    solution itself (to ``REFINE_TOL`` in th), a smooth function of the state. The
    slope is the dense output's. The steps of A (and B) end at th h; returns th."""
    n = ch.minv.shape[0]
    for _ in range(REFINE_ITERS):
        u1, w1 = _uw(C.y1, n, ch.a[e], ch.b[e])
        mode = C.wk.modes[e]
        g = switching(ch.kind[e], ch.p, ch.off[e], u1, w1, mode, k) * _inside(ch.kind[e],
                                                                               mode, k)
        dt = 1e-6
        dg = (_g_dense(C, ch, e, k, min(th + dt, 1.0), h)
              - _g_dense(C, ch, e, k, max(th - dt, 0.0), h)) / (min(th + dt, 1.0)
                                                                 - max(th - dt, 0.0))
        if not (dg < 0.0):  # leaving the inside: g falls; else give up refining
            return th
        step = -g / dg
        if abs(step) <= REFINE_TOL:
            return th
        thn = min(max(th + step, 0.5 * th), 1.0)
        if thn == th:
            return th
        th = thn
        stages(t, th * h, A, ch, cnt)
        if twin:
            stages(t, th * h, B, ch, cnt)
    return th


@njit(**HOT)
def _accept(c):
    """The copy moves to the step's end; its last slope becomes the next first stage."""
    m = c.y.shape[0]
    for i in range(m):
        c.y[i] = c.y1[i]
        c.K[0, i] = c.K[6, i]


@njit(**HOT)
def advance(t, t_end, A, B, twin, ch, tol, ctl, cnt, rec, cfirst):
    """Integrate the copy A (and the twin B if ``twin``) from t to t_end exactly.

    ``ctl = [h proposal, previous error norm, last try rejected]``; ``cnt`` the
    counters; ``rec`` records A's contact entries. Returns (status, time reached)."""
    stall = 0
    t_last_event = -1e300
    tiny = 1e-15 * max(abs(t_end), 1.0)
    while t < t_end:
        h = min(ctl[0], tol.hmax)
        last = False
        if t + 1.01 * h >= t_end:
            h = t_end - t
            last = True
        if h <= tiny:
            return TOO_SMALL, t
        stages(t, h, A, ch, cnt)
        err = error_norm(h, A, tol.rtol, tol.atol)
        if twin:
            stages(t, h, B, ch, cnt)
            err = max(err, error_norm(h, B, tol.rtol, tol.atol))
        if not (err <= 1.0):  # rejected (or not finite)
            if err == err:
                ctl[0] = h * max(FAC_MIN, SAFETY * err ** -EXPO1)
            else:
                ctl[0] = 0.2 * h
            ctl[2] = 1.0
            cnt[C_REJECT] += 1
            continue
        # proposal for the next step (PI control)
        if err == 0.0:
            fac = FAC_MAX
        else:
            fac = SAFETY * err ** -EXPO1 * max(ctl[1], 1e-4) ** BETA
            fac = min(FAC_MAX, max(FAC_MIN, fac))
        if ctl[2] != 0.0:
            fac = min(fac, 1.0)
        hn = h * fac
        # Optional: keep h rho below stiff_cap (DP5 is stable to h rho of about 3.3,
        # |R(-2.5)| = 0.24), instead of letting the controller ride the stability bound
        # in the stiff stretches. Off by default: measured, it cost 18 % more
        # evaluations and did not change the labels or the exponents.
        rho = stiffness(A)
        if twin:
            rho = max(rho, stiffness(B))
        if rho * hn > tol.stiff_cap:
            hn = max(tol.stiff_cap / rho, FAC_MIN * h)
        # events: the earliest over both copies
        th, fe, fk = first_crossing(h, A, ch, tol.nsample)
        on_b = False
        if twin:
            thb, feb, fkb = first_crossing(h, B, ch, tol.nsample)
            if thb < th:
                th, fe, fk, on_b = thb, feb, fkb, True
        cnt[C_STEPS] += 1
        if fe < 0:
            _accept(A)
            if twin:
                _accept(B)
            t = t_end if last else t + h
            ctl[1] = err
            ctl[2] = 0.0
            if not last or hn < ctl[0]:
                ctl[0] = hn
        else:
            C = B if on_b else A
            if th < 1.0:  # redo the step to the crossing (shorter: its error is smaller)
                stages(t, th * h, A, ch, cnt)
                if twin:
                    stages(t, th * h, B, ch, cnt)
                th = refine_crossing(t, h, th, A, B, twin, C, fe, fk, ch, cnt)
            hc = th * h
            _accept(A)
            if twin:
                _accept(B)
            if not on_b and fe == rec.ri[R_E] and C.wk.modes[fe] == FREE:
                rec_add(rec, t + hc, A.y, 1.0 if fk == 0 else -1.0)
            C.wk.modes[fe] = transition(ch.kind[fe], C.wk.modes[fe], fk)
            t = t + hc if th < 1.0 or not last else t_end
            first_stage(t, C, ch, cnt)
            cnt[C_EVENTS] += 1
            ctl[1] = err
            ctl[2] = 0.0
            if not last or hn < ctl[0]:
                ctl[0] = hn
            if t - t_last_event <= STALL_DT * cfirst:
                stall += 1
                if stall >= MAX_STALL:
                    return CHATTER, t
            else:
                stall = 0
            t_last_event = t
        commit_states(A.y, A.s, ch)
        st = check(A.y, ch, tol.u_bound)
        if st != OK:
            return st, t
        if twin:
            commit_states(B.y, B.s, ch)
    return OK, t


# One point's run: forcing period, time of the first strobe phase, transient and
# recorded periods, bound, twin distance (0: no exponent), contact element of the
# impact section (-1: none).
DPOrbit = namedtuple("DPOrbit", "T t_pre n_trans n_rec u_bound d0 contact_e")
# What comes back per point (as sections.Sections, with the counters).
DPSections = namedtuple("DPSections", "strobe rt ry rs res lam yend cnt")


@njit(**HOT)
def _dp_orbit(A, B, op, tol, ch, rec, norec, out, ctl):
    res = out.res
    cnt = out.cnt
    twin = op.d0 > 0
    m = A.y.shape[0]
    acc = 0.0
    t = 0.0
    total = op.n_trans + op.n_rec
    first_stage(0.0, A, ch, cnt)
    if twin:
        first_stage(0.0, B, ch, cnt)
    for k in range(-1, total):
        t_end = op.t_pre + (k + 1) * op.T if k >= 0 else op.t_pre
        if t_end <= t:
            continue
        rec.ri[R_ON] = 1 if (k >= op.n_trans and op.contact_e >= 0) else 0
        st, t = advance(t, t_end, A, B, twin, ch, tol, ctl, cnt, rec, op.T)
        if st == OK:
            st = check(A.y, ch, op.u_bound)
        if st != OK:
            res[0] = st
            res[1] = cnt[C_STEPS]
            return acc
        if k < 0:
            continue
        if k >= op.n_trans:
            for i in range(m):
                out.strobe[k - op.n_trans, i] = A.y[i]
        if twin:
            ok, da = twin_period(A.y, A.s, B.y, B.s, ch, B.wk.modes, op.d0, k >= op.n_trans,
                                 res)
            if not ok:
                res[0] = NONFINITE
                res[1] = cnt[C_STEPS]
                return acc
            acc += da
            first_stage(t, B, ch, cnt)  # the twin moved
    return acc


@njit(**FLAGS)
def dp5_orbit_point(y0, op, tol, ch, out):
    """One parameter set from ``y0 = [y, s]``: fills ``out`` (``DPSections``) as
    ``sections.orbit_point`` fills ``Sections``; ``out.cnt`` the step counters."""
    m = 2 * ch.minv.shape[0]
    ne = ch.kind.shape[0]
    y = y0[:m].copy()
    s = np.full(ch.n_state, np.nan)
    for i in range(min(s.shape[0], y0.shape[0] - m)):
        s[i] = y0[m + i]
    init_states(y, s, ch)
    z = y.copy()
    zs = s.copy()
    if op.d0 > 0:
        z[0] += op.d0
    A = new_copy(y, s, ne)
    B = new_copy(z, zs, ne)
    set_modes(A.y, A.s, ch, A.wk.modes)
    set_modes(B.y, B.s, ch, B.wk.modes)
    ri = np.zeros(4, dtype=np.int64)
    ri[R_E] = op.contact_e
    rec = Recorder(ri, out.rt, out.ry, out.rs)
    out.res[:] = 0
    out.cnt[:] = 0
    out.lam[0] = math.nan
    ctl = np.zeros(3)
    ctl[0] = min(tol.hmax, 1e-4 * op.T)
    ctl[1] = 1e-4
    acc = _dp_orbit(A, B, op, tol, ch, rec, no_recorder(m), out, ctl)
    out.res[2] = ri[R_COUNT]
    out.res[3] = ri[R_LOST]
    if op.d0 > 0 and out.res[0] == 0 and op.n_rec > 0:
        out.lam[0] = acc / (op.n_rec * op.T)
    save_row(out.yend, A.y, A.s)


# What differs between the points of a sweep.
DPPoints = namedtuple("DPPoints", "Y0 T TPRE MINV PS")


@njit(cache=True, parallel=True)
def dp5_sweep(pts, op, tol, ch, out):
    """``dp5_orbit_point`` for every point of ``pts``, in parallel (``op.T`` and
    ``op.t_pre`` per point from ``pts``)."""
    for j in prange(pts.PS.shape[0]):
        opj = DPOrbit(pts.T[j], pts.TPRE[j], op.n_trans, op.n_rec, op.u_bound, op.d0,
                      op.contact_e)
        chj = Chain(pts.MINV[j], ch.a, ch.b, ch.kind, ch.off, ch.soff, pts.PS[j], ch.order,
                    ch.kstart, ch.n_state)
        outj = DPSections(out.strobe[j], out.rt[j], out.ry[j], out.rs[j], out.res[j],
                          out.lam[j], out.yend[j], out.cnt[j])
        dp5_orbit_point(pts.Y0[j], opj, tol, chj, outj)


@njit(**FLAGS)
def dp5_integrate(y0, t_out, tol, ch, out, cnt):
    """States at the increasing times ``t_out`` (from 0; each hit exactly) into the rows of
    ``out``; ``cnt`` the counters. Returns the status (``OK`` ...)."""
    m = 2 * ch.minv.shape[0]
    ne = ch.kind.shape[0]
    y = y0[:m].copy()
    s = np.full(ch.n_state, np.nan)
    init_states(y, s, ch)
    A = new_copy(y, s, ne)
    set_modes(A.y, A.s, ch, A.wk.modes)
    rec = no_recorder(m)
    ctl = np.zeros(3)
    ctl[0] = min(tol.hmax, 1e-6)
    ctl[1] = 1e-4
    cnt[:] = 0
    first_stage(0.0, A, ch, cnt)
    t = 0.0
    for j in range(t_out.shape[0]):
        if t_out[j] > t:
            st, t = advance(t, t_out[j], A, A, False, ch, tol, ctl, cnt, rec, 1.0)
            if st != OK:
                return st
        for i in range(m):
            out[j, i] = A.y[i]
    return OK


def refuse_state(pk):
    """Refuse a chain with element states (the envelope gear): see the module's limits."""
    if pk.has_state:
        from ..errors import ParameterError
        raise ParameterError(
            "gear_model", "'envelope' and 'envelope_located' are not taken by "
            "integrator='dp5': they keep a force state "
            "that is committed after every step; "
            "with adaptive steps the hysteresis itself changes with the step (measured: no "
            "convergence in rtol, aperiodic where rk4_event finds 1P)", "envelope",
            "use integrator='rk4_event' for the envelope gears")


def tolerances(rtol: float, atol: float | None = None, hmax: float = math.inf,
               nsample: int = 4, u_bound: float = 1.0, stiff_cap: float = math.inf) -> Tol:
    """The settings bundle; ``atol`` defaults to ``rtol * 1e-3`` (m, m/s);
    ``stiff_cap = inf`` leaves the step to the error control alone."""
    return Tol(float(rtol), float(rtol * 1e-3 if atol is None else atol), float(hmax),
               int(nsample), float(u_bound), float(stiff_cap))


def integrate_model(model, t_out, tol: Tol, x0=None):
    """States of ``model`` (a Model or preset) at times ``t_out`` by dp5 from ``x0``:
    (rows, counters, status)."""
    from ..model import as_model
    model = as_model(model)
    pk = model.chain.pack()
    refuse_state(pk)
    ch = pk.kernel()
    y0 = np.asarray(model.initial(x0), dtype=np.float64)
    t_out = np.asarray(t_out, dtype=np.float64)
    out = np.full((len(t_out), y0.size), np.nan)
    cnt = np.zeros(N_COUNT, dtype=np.int64)
    st = dp5_integrate(y0, t_out, tol, ch, out, cnt)
    return out, cnt, int(st)


def orbit_sweep(params, param: str, values, *, transient: int = 300, record: int = 100,
                rtol: float = 1e-8, atol: float | None = None, hmax: float = math.inf,
                nsample: int = 4, stiff_cap: float = math.inf, phi0: float = 0.0, x0=None,
                lyapunov: bool = True,
                d0: float = 1e-8, tol: float = 1e-6, max_period: int = 32,
                lyap_tol: float = 0.02, max_impacts_per_period: int = 16,
                u_bound: float = 1.0) -> dict:
    """The points of an orbit diagram by dp5, labelled as ``orbit_diagram`` labels them
    (``analysis.orbit.classify``): a dict of ``period`` (codes), ``label``, ``lyapunov``,
    ``strobe``, ``impacts_per_period``, ``status`` and ``counts`` (accepted, rejected,
    events, rhs evaluations per point). ``phi0`` is the exact strobe phase (not rounded
    to a grid: there is none). Fixed seed, points in parallel on Numba threads."""
    from ..analysis.orbit import classify, label_text
    from ..model import as_model
    model = as_model(params)
    values = np.asarray(values, dtype=np.float64).ravel()
    pts = [model.at(param, float(v)) for v in values]
    packs = [P.chain.pack() for P in pts]
    ref = packs[0]
    refuse_state(ref)
    y0 = np.concatenate([model.initial(x0), ref.state0()])
    m = 2 * model.chain.n
    T = np.array([2 * math.pi / P.omega for P in pts])
    tpre = (phi0 % (2 * math.pi)) / (2 * math.pi) * T
    nv = len(values)
    cap = max_impacts_per_period * record
    out = DPSections(np.full((nv, record, m), np.nan), np.full((nv, cap), np.nan),
                     np.full((nv, cap, m), np.nan), np.zeros((nv, cap)),
                     np.zeros((nv, RES_SIZE), dtype=np.int64), np.full((nv, 1), np.nan),
                     np.full((nv, y0.size), np.nan), np.zeros((nv, N_COUNT), dtype=np.int64))
    dpts = DPPoints(np.repeat(y0[None], nv, axis=0), T, tpre,
                    np.stack([pk.minv for pk in packs]), np.stack([pk.p for pk in packs]))
    op = DPOrbit(0.0, 0.0, int(transient), int(record), float(u_bound),
                 float(d0 if lyapunov else 0.0), int(model.contact_element))
    dp5_sweep(dpts, op, tolerances(rtol, atol, hmax, nsample, u_bound, stiff_cap), ref.kernel(),
              out)
    period = np.zeros(nv, dtype=np.int64)
    status = []
    for j in range(nv):
        st = int(out.res[j, 0])
        if st != OK:
            period[j] = -1
            status.append({NONFINITE: "non-finite", BOUND: "beyond u_bound", CHATTER: "chatter",
                           TOO_SMALL: "step too small"}[st])
            continue
        status.append("ok")
        period[j] = classify(out.strobe[j], out.lam[j, 0] if lyapunov else math.nan, T[j], tol,
                             max_period, lyap_tol)
    return dict(period=period, label=[label_text(p) for p in period], lyapunov=out.lam[:, 0],
                strobe=out.strobe, impacts_per_period=out.res[:, 2] / record, status=status,
                counts=out.cnt, merged=out.res[:, P_MERGED], yend=out.yend)

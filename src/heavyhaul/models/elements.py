"""Force elements of the longitudinal chain, compiled with Numba.

Every element acts between two nodes ``a`` and ``b`` of the chain (``-1`` is
the ground). Its coordinate is the elongation ``u = x[a] - x[b]`` with rate
``w = v[a] - v[b]``; it returns a force ``F`` that is applied as ``-F`` on
``a`` and ``+F`` on ``b`` (a restoring force for ``F`` growing with ``u``).
An excitation is an element from the ground (``a = -1``) whose ``F`` pushes
``b`` in the positive direction.

Non-smooth elements have a *mode*: a small integer naming the smooth branch
the state is on (free flight or contact; the quadrant of the draft gear).
``natural_mode`` reads it from the state; ``force`` evaluates a given mode's
branch, extended smoothly beyond its switching surface, so that the
event-aware integrator can freeze the mode over a step and split the step
where a switching function changes sign (docs/integration.md, The step).

Parameter blocks (offset ``o`` into the run-time array ``p``) are packed by
:mod:`heavyhaul.models.chain`; derived constants (``Kc/cos(psi)``,
``mu*sin(psi)``) are packed once there, so the kernels never recompute them.
All quantities SI.
"""

import math
import re
from typing import Callable, NamedTuple

from numba import njit
from .lanemath import fexp, fexp_rate, fexp_rate0, fpow, fpowexp, ftanh

SPRING = 0  # spring-damper, optionally cubic (Duffing): [k, c, k3]
CONTACT = 1  # coupler slack contact, paper Eqs. 4-7
EQ8 = 2  # draft gear, paper Eq. 8
HARMONIC = 3  # excitation Ft*sin(omega*t + phi), paper Eq. 3
ENVELOPE = 4  # draft gear: force state clipped between Eq. 8 envelopes
ENVELOPE_LOCATED = 5  # the same gear, its lock/clip transitions located as events

KIND_NAMES = {SPRING: "spring", CONTACT: "contact", EQ8: "eq8", HARMONIC: "harmonic",
              ENVELOPE: "envelope", ENVELOPE_LOCATED: "envelope_located"}
# (and KINDS, the registry, at the end)
SPRING_SIZE = 3
HARMONIC_SIZE = 3

# Contact block layout.
C_KN, C_CC, C_D, C_COS, C_MUSIN, C_NOADH, C_FMODE, C_EPS = range(8)
CONTACT_SIZE = 8
# Contact modes.
FREE, BUFF, DRAFT, BUFF_CLIPPED, DRAFT_CLIPPED = 0, 1, 2, 3, 4

# Eq. 8 block layout: two branches of 9 numbers, then shared numbers.
B_F0, B_F1, B_F2, B_F3, B_F4, B_G1, B_G2, B_XMAX, B_P = range(9)
BRANCH_SIZE = 9
Q_LOAD = 0
Q_UNLOAD = BRANCH_SIZE
Q_G3, Q_VMAX, Q_R, Q_SWITCH, Q_VEPS, Q_TRAVEL, Q_KSOLID = range(2 * BRANCH_SIZE,
                                                              2 * BRANCH_SIZE + 7)
EQ8_SIZE = 2 * BRANCH_SIZE + 7
# Envelope block: an Eq. 8 block (its two brackets are the envelopes), then the locked
# stiffness. Its state (in the state vector ``s``, at the element's offset ``so``): the
# force and the elongation after the last accepted step.
E_KLOCK = EQ8_SIZE
ENVELOPE_SIZE = EQ8_SIZE + 1
ES_F, ES_U = 0, 1
ENVELOPE_STATE = 2
# Located envelope modes: locked (the force moves by K_lock from its anchor, the state),
# on the upper envelope, on the lower one.
LOCK, ON_UPPER, ON_LOWER = 0, 1, 2
SWITCH_SHARP, SWITCH_SMOOTH = 0, 1
# Eq. 8 modes: bit 1 set when X >= 0, bit 0 set when V >= 0.

# Number of switching functions an element may have (see ``switching``), and of state
# numbers (see ``partials``).
MAX_SWITCHES = 2
MAX_STATE = 2


@njit(inline="always")
def _spow(p, x, e):
    """Sign-preserving power: the smooth extension of x**e below zero (``fpow`` of
    the carrier ``p``: see ``lanemath``).

    ``e = 1`` (the rate exponent r of the paper preset) skips the library call;
    pow(x, 1) is x exactly, so results do not change, and an RK4 step of the paper
    preset makes 8 pow calls instead of 16 (sharp switch) or 16 instead of 24
    (smooth) (benchmarks/bench.py)."""
    if e == 1.0:
        return x
    a = fpow(p, abs(x), e)
    return a if x >= 0.0 else -a


@njit(inline="always")
def _branch(p, q, s, dyn, y):
    """The bracket of Eq. 8 on the branch starting at p[q], with the rate factor
    ``dyn = e^y`` (the lanes take the power and ``e^y`` as one exponential)."""
    return (
        p[q + B_F0]
        + p[q + B_F1] * fexp_rate(p, p[q + B_G1], s)
        + p[q + B_F2] * fexp_rate0(p, p[q + B_G2], s)
        + p[q + B_F3]
        + fpowexp(p, p[q + B_F4], s / p[q + B_XMAX], p[q + B_P], dyn, y)
    )


@njit(inline="always")
def _branch_either(p, c, ql, qu, s, dyn, y):
    """``_branch`` at ``ql`` where ``c``, else at ``qu``, with the coefficients chosen
    before the bracket is evaluated: a lane kernel selects them per lane (both offsets
    are constants) and evaluates one bracket, where a choice between two brackets' values
    would have it evaluate both. The scalar path's values and operations are the same."""
    f0 = p[ql + B_F0] if c else p[qu + B_F0]
    f1 = p[ql + B_F1] if c else p[qu + B_F1]
    f2 = p[ql + B_F2] if c else p[qu + B_F2]
    f3 = p[ql + B_F3] if c else p[qu + B_F3]
    f4 = p[ql + B_F4] if c else p[qu + B_F4]
    g1 = p[ql + B_G1] if c else p[qu + B_G1]
    g2 = p[ql + B_G2] if c else p[qu + B_G2]
    xmax = p[ql + B_XMAX] if c else p[qu + B_XMAX]
    e = p[ql + B_P] if c else p[qu + B_P]
    return (f0 + f1 * fexp_rate(p, g1, s) + f2 * fexp_rate0(p, g2, s) + f3
            + fpowexp(p, f4, s / xmax, e, dyn, y))


@njit(inline="always")
def _solid(p, o, s):
    """The solid gear beyond its travel: ``K_solid (s - travel)`` (0 before it)."""
    over = s - p[o + Q_TRAVEL]
    return p[o + Q_KSOLID] * over if over > 0.0 else 0.0


@njit(inline="always")
def _uw(y, n, ai, bi):
    """Elongation ``u = x_a - x_b`` and rate ``w = v_a - v_b`` of an element between
    nodes ``ai`` and ``bi`` (-1: the ground) of the state ``y = [x, v]`` of ``n`` masses."""
    u = 0.0
    w = 0.0
    if ai >= 0:
        u += y[ai]
        w += y[n + ai]
    if bi >= 0:
        u -= y[bi]
        w -= y[n + bi]
    return u, w


@njit(inline="always")
def eq8_force(p, o, u, w, mode):
    """Draft-gear force of paper Eq. 8 on the branch ``mode``.

    ``F = sgn(X) [F0 + F1 e^(g1 s) + F2 e^(g2 s) + F3 + F4 (s/xmax)^p e^(-g3 |V/vmax|^r)]``
    with ``s = |X|``; loading when ``X V >= 0`` (sharp switch) or the tanh
    blend of docs/model.md, Draft gears (smooth switch). Beyond ``travel`` the
    solid stiffness ``K_solid (s - travel)`` adds to both branches (``travel``
    infinite: Eq. 8 as printed).
    """
    # the bits read by comparison, so that a lane kernel may hold the mode as a float
    # (an integer compared with several constants becomes a switch, which LLVM's
    # vectoriser does not take)
    return _eq8(p, o, u, w, 1.0 if mode >= 2 else -1.0, 1.0 if mode == 1 or mode == 3 else -1.0)


@njit(inline="always")
def _eq8(p, o, u, w, sx, sv):
    """Eq. 8 with the signs of X and V of the branch given as +-1."""
    s = sx * u
    y = -p[o + Q_G3] * _spow(p, sv * w / p[o + Q_VMAX], p[o + Q_R])
    dyn = fexp(p, y)
    solid = _solid(p, o, s)
    if p[o + Q_SWITCH] == SWITCH_SHARP:
        return sx * (_branch_either(p, sx == sv, o + Q_LOAD, o + Q_UNLOAD, s, dyn, y) + solid)
    bl = _branch(p, o + Q_LOAD, s, dyn, y)
    bu = _branch(p, o + Q_UNLOAD, s, dyn, y)
    wgt = 0.5 * (1.0 + ftanh(p, sx * w / p[o + Q_VEPS]))
    return sx * (bu + (bl - bu) * wgt + solid)


@njit(inline="always")
def envelope_bounds(p, o, u, w):
    """(lower, upper) envelope of the gear at elongation u and rate w.

    For compression ``u >= 0`` the unloading and loading brackets of Eq. 8 (with
    its rate factor and the solid stop); mirrored for ``u < 0``.
    """
    s = abs(u)
    y = -p[o + Q_G3] * _spow(p, abs(w) / p[o + Q_VMAX], p[o + Q_R])
    dyn = fexp(p, y)
    solid = _solid(p, o, s)
    bl = _branch(p, o + Q_LOAD, s, dyn, y) + solid
    bu = _branch(p, o + Q_UNLOAD, s, dyn, y) + solid
    if u >= 0.0:
        return bu, bl
    return -bl, -bu


@njit(inline="always")
def envelope_force(p, o, s, so, u, w):
    """Envelope gear: the force state moved by the locked stiffness from its last
    value, clipped between the envelopes (``F_unload <= F <= F_load`` in buff).

    ``F = clip(F_prev + K_lock (u - u_prev), lower(u), upper(u))`` with
    ``(F_prev, u_prev) = s[so:so + 2]``: continuous in the state within a step, so it
    switches branches without chatter; the kernels commit ``(F, u)`` as the new
    state after every accepted step (:func:`commit_state`).
    """
    lo, hi = envelope_bounds(p, o, u, w)
    f = s[so + ES_F] + p[o + E_KLOCK] * (u - s[so + ES_U])
    if f > hi:
        return hi
    if f < lo:
        return lo
    return f


@njit(inline="always")
def envelope_init(p, o, s, so, u, w):
    """The envelope gear's initial state if it has none (nan): as if locked from zero
    force at u = 0."""
    if not (s[so + ES_U] == s[so + ES_U]):
        s[so + ES_F] = 0.0
        s[so + ES_U] = 0.0
        f = envelope_force(p, o, s, so, u, w)
        s[so + ES_F] = f
        s[so + ES_U] = u


@njit(inline="always")
def envelope_commit(p, o, s, so, u, w):
    """After an accepted step at (u, w): the force it ended with and that elongation."""
    f = envelope_force(p, o, s, so, u, w)
    s[so + ES_F] = f
    s[so + ES_U] = u


@njit(inline="always")
def envelope_state_scale(p, o, i):
    """The force state counts as a length over the locked stiffness; the stored
    elongation (0) is set to the copy's own."""
    if i == ES_F:
        return 1.0 / p[o + E_KLOCK]
    return 0.0


@njit(inline="always")
def contact_force(p, o, u, w, mode):
    """Coupler contact force of paper Eqs. 4-7 on the branch ``mode``.

    ``N = Kc (Y -+ d)/cos(psi) + Cc Ydot`` in contact, ``F_eq = cos(psi) N + F_f``
    with the printed friction ``F_f = mu sin(psi) N`` or, with the Coulomb
    option, ``F_f = mu sin(psi) |N| tanh(Ydot/eps)``.
    """
    if mode == FREE or mode == BUFF_CLIPPED or mode == DRAFT_CLIPPED:
        return 0.0
    d = p[o + C_D]
    if mode == BUFF:
        n = p[o + C_KN] * (u - d) + p[o + C_CC] * w
    else:
        n = p[o + C_KN] * (u + d) + p[o + C_CC] * w
    if p[o + C_FMODE] == 0.0:
        return (p[o + C_COS] + p[o + C_MUSIN]) * n
    return p[o + C_COS] * n + p[o + C_MUSIN] * abs(n) * ftanh(p, w / p[o + C_EPS])


@njit(inline="always")
def contact_force_natural(p, o, u, w):
    """``contact_force`` on the branch the state is on, in one pass."""
    d = p[o + C_D]
    if u >= d:
        n = p[o + C_KN] * (u - d) + p[o + C_CC] * w
        if n < 0.0 and p[o + C_NOADH] != 0.0:
            return 0.0
    elif u <= -d:
        n = p[o + C_KN] * (u + d) + p[o + C_CC] * w
        if n > 0.0 and p[o + C_NOADH] != 0.0:
            return 0.0
    else:
        return 0.0
    if p[o + C_FMODE] == 0.0:
        return (p[o + C_COS] + p[o + C_MUSIN]) * n
    return p[o + C_COS] * n + p[o + C_MUSIN] * abs(n) * ftanh(p, w / p[o + C_EPS])


@njit(inline="always")
def eq8_mode(u, w):
    """Quadrant of the gear: bit 1 for X >= 0, bit 0 for V > 0 (or V = 0 with X >= 0),
    so that ``X V >= 0`` is loading on either side, as the spec says."""
    sx = 2 if u >= 0.0 else 0
    if w > 0.0:
        return sx + 1
    if w < 0.0:
        return sx
    return sx + (1 if sx else 0)


@njit(inline="always")
def eq8_force_natural(p, o, u, w):
    """``eq8_force`` on the branch the state is on (as ``eq8_mode`` reads it)."""
    sx = 1.0 if u >= 0.0 else -1.0
    sv = 1.0 if w > 0.0 else (-1.0 if w < 0.0 else sx)
    return _eq8(p, o, u, w, sx, sv)


@njit(inline="always")
def spring_force(p, o, u, w):
    """``F = k u + k3 u^3 + c w`` (N; k in N/m, k3 in N/m^3, c in N s/m)."""
    return (p[o] + p[o + 2] * u * u) * u + p[o + 1] * w


@njit(inline="always")
def harmonic_force(p, o, t):
    return p[o] * math.sin(p[o + 1] * t + p[o + 2])


@njit(inline="always")
def contact_mode(p, o, u, w):
    """The contact's branch at (u, w): free in the slack, buff or draft beyond it
    (clipped where ``no_adhesion`` and the normal force pulls)."""
    d = p[o + C_D]
    if u >= d:
        if p[o + C_NOADH] != 0.0 and p[o + C_KN] * (u - d) + p[o + C_CC] * w < 0.0:
            return BUFF_CLIPPED
        return BUFF
    if u <= -d:
        if p[o + C_NOADH] != 0.0 and p[o + C_KN] * (u + d) + p[o + C_CC] * w > 0.0:
            return DRAFT_CLIPPED
        return DRAFT
    return FREE


@njit(inline="always")
def contact_switching(p, o, u, w, mode, k):
    """The contact's surfaces: ``u -+ d`` (k = 0), and with ``no_adhesion`` the zero of
    the normal force (k = 1; from the free slack, the other edge)."""
    d = p[o + C_D]
    noadh = p[o + C_NOADH] != 0.0
    if mode == FREE:
        return u - d if k == 0 else u + d
    if mode == BUFF or mode == BUFF_CLIPPED:
        if k == 0:
            return u - d
        return p[o + C_KN] * (u - d) + p[o + C_CC] * w if noadh else math.nan
    if k == 0:
        return u + d
    return p[o + C_KN] * (u + d) + p[o + C_CC] * w if noadh else math.nan


@njit(inline="always")
def contact_transition(mode, k):
    if mode == FREE:
        return BUFF if k == 0 else DRAFT
    if mode == BUFF:
        return FREE if k == 0 else BUFF_CLIPPED
    if mode == BUFF_CLIPPED:
        return FREE if k == 0 else BUFF
    if mode == DRAFT:
        return FREE if k == 0 else DRAFT_CLIPPED
    return FREE if k == 0 else DRAFT


@njit(inline="always")
def contact_inside(mode, k):
    if mode == FREE:
        return -1.0 if k == 0 else 1.0
    if mode == BUFF:
        return 1.0
    if mode == BUFF_CLIPPED:
        return 1.0 if k == 0 else -1.0
    if mode == DRAFT:
        return -1.0
    return -1.0 if k == 0 else 1.0  # DRAFT_CLIPPED


@njit(inline="always")
def eq8_switching(u, w, k):
    """The gear's surfaces: X = 0 (k = 0), V = 0 (k = 1)."""
    return u if k == 0 else w


@njit(inline="always")
def eq8_transition(mode, k):
    return mode ^ (2 if k == 0 else 1)


@njit(inline="always")
def eq8_inside(mode, k):
    if k == 0:
        return 1.0 if mode >= 2 else -1.0
    return 1.0 if mode == 1 or mode == 3 else -1.0


@njit(inline="always")
def _dspow(x, e):
    """Derivative of ``_spow(p, x, e)`` in x: ``e |x|^(e-1)``."""
    if e == 1.0:
        return 1.0
    return e * abs(x) ** (e - 1.0)


@njit(inline="always")
def _branch_ds(p, q, s, dyn):
    """d/ds of the bracket ``_branch`` at fixed rate factor."""
    xm = p[q + B_XMAX]
    return (p[q + B_F1] * p[q + B_G1] * fexp(p, p[q + B_G1] * s)
            + p[q + B_F2] * p[q + B_G2] * fexp(p, p[q + B_G2] * s)
            + p[q + B_F4] * _dspow(s / xm, p[q + B_P]) / xm * dyn)


@njit(inline="always")
def _branch_ddyn(p, q, s):
    """d/d(dyn) of the bracket: its rate-dependent term without the factor."""
    return p[q + B_F4] * _spow(p, s / p[q + B_XMAX], p[q + B_P])


@njit(inline="always")
def _solid_ds(p, o, s):
    return p[o + Q_KSOLID] if s - p[o + Q_TRAVEL] > 0.0 else 0.0


@njit(inline="always")
def _eq8_partials(p, o, u, w, sx, sv, d):
    """(dF/du, dF/dw) of ``_eq8`` into d[0], d[1]."""
    s = sx * u
    z = sv * w / p[o + Q_VMAX]
    y = -p[o + Q_G3] * _spow(p, z, p[o + Q_R])
    dyn = fexp(p, y)
    dyn_w = -p[o + Q_G3] * dyn * _dspow(z, p[o + Q_R]) * sv / p[o + Q_VMAX]
    solid_s = _solid_ds(p, o, s)
    if p[o + Q_SWITCH] == SWITCH_SHARP:
        q = o + (Q_LOAD if sx == sv else Q_UNLOAD)
        d[0] = _branch_ds(p, q, s, dyn) + solid_s
        d[1] = sx * _branch_ddyn(p, q, s) * dyn_w
        return
    ql, qu = o + Q_LOAD, o + Q_UNLOAD
    th = ftanh(p, sx * w / p[o + Q_VEPS])
    wgt = 0.5 * (1.0 + th)
    wgt_w = 0.5 * (1.0 - th * th) * sx / p[o + Q_VEPS]
    bl_s, bu_s = _branch_ds(p, ql, s, dyn), _branch_ds(p, qu, s, dyn)
    bl_w, bu_w = _branch_ddyn(p, ql, s) * dyn_w, _branch_ddyn(p, qu, s) * dyn_w
    d[0] = bu_s + (bl_s - bu_s) * wgt + solid_s
    d[1] = sx * (bu_w + (bl_w - bu_w) * wgt
                 + (_branch(p, ql, s, dyn, y) - _branch(p, qu, s, dyn, y)) * wgt_w)


@njit(inline="always")
def _envelope_partials(p, o, s, so, u, w, d):
    """Partials of ``envelope_force``: on an envelope those of the envelope (the state
    does not enter), between them ``K_lock`` in u and 1, -K_lock in the state (F, u)."""
    lo, hi = envelope_bounds(p, o, u, w)
    f = s[so + ES_F] + p[o + E_KLOCK] * (u - s[so + ES_U])
    if lo <= f <= hi:
        d[0], d[1], d[2 + ES_F], d[2 + ES_U] = p[o + E_KLOCK], 0.0, 1.0, -p[o + E_KLOCK]
        return
    d[0], d[1] = envelope_slopes(p, o, u, w, f > hi)
    d[2 + ES_F] = 0.0
    d[2 + ES_U] = 0.0


@njit(inline="always")
def envelope_slopes(p, o, u, w, upper):
    """(dF/du, dF/dw) of the upper envelope at (u, w) (``upper``), else the lower."""
    sg = 1.0 if u >= 0.0 else -1.0
    sw = 1.0 if w > 0.0 else (-1.0 if w < 0.0 else 0.0)
    a = abs(u)
    z = abs(w) / p[o + Q_VMAX]
    dyn = fexp(p, -p[o + Q_G3] * _spow(p, z, p[o + Q_R]))
    dyn_w = -p[o + Q_G3] * dyn * _dspow(z, p[o + Q_R]) * sw / p[o + Q_VMAX]
    # buff: lower = unloading, upper = loading; draft: -loading, -unloading (mirrored)
    q = o + (Q_LOAD if upper == (sg > 0.0) else Q_UNLOAD)
    return _branch_ds(p, q, a, dyn) + _solid_ds(p, o, a), sg * _branch_ddyn(p, q, a) * dyn_w


@njit(inline="always")
def _locked(p, o, s, so, u):
    """The locked force: the anchor ``(F, u) = s[so:so + 2]`` moved by ``K_lock``."""
    return s[so + ES_F] + p[o + E_KLOCK] * (u - s[so + ES_U])


@njit(inline="always")
def located_force(p, o, s, so, u, w, mode):
    """The located envelope gear on branch ``mode``: locked (not clipped: the branch
    extended past its surfaces, as every frozen branch is), or on an envelope."""
    if mode == LOCK:
        return _locked(p, o, s, so, u)
    lo, hi = envelope_bounds(p, o, u, w)
    return hi if mode == ON_UPPER else lo


@njit(inline="always")
def located_commit(p, o, s, so, u, w, mode):
    """The anchor moved to (u, w) on branch ``mode``: where the gear leaves an envelope,
    the envelope's force there."""
    f = located_force(p, o, s, so, u, w, mode)
    s[so + ES_F] = f
    s[so + ES_U] = u


@njit(inline="always")
def located_partials(p, o, s, so, u, w, mode, d):
    if mode == LOCK:
        d[0], d[1], d[2 + ES_F], d[2 + ES_U] = p[o + E_KLOCK], 0.0, 1.0, -p[o + E_KLOCK]
        return
    d[0], d[1] = envelope_slopes(p, o, u, w, mode == ON_UPPER)
    d[2 + ES_F] = 0.0
    d[2 + ES_U] = 0.0


@njit(inline="always")
def located_mode(p, o, s, so, u, w):
    """Locked where the locked force lies between the envelopes, else on the one it
    is clipped to (``envelope_force``'s choice)."""
    lo, hi = envelope_bounds(p, o, u, w)
    f = _locked(p, o, s, so, u)
    if f > hi:
        return ON_UPPER
    if f < lo:
        return ON_LOWER
    return LOCK


@njit(inline="always")
def located_switching(p, o, s, so, u, w, a, mode, k):
    """Locked: the margins to the envelopes, ``upper - F_lock`` (k = 0) and
    ``F_lock - lower`` (k = 1). On an envelope: the locked rate less the envelope's,
    ``K_lock w - dF_env/dt`` (``a = dw/dt``), which changes sign where the locked
    force would leave the envelope into the band (k = 0; k = 1 none)."""
    if mode == LOCK:
        lo, hi = envelope_bounds(p, o, u, w)
        f = _locked(p, o, s, so, u)
        return hi - f if k == 0 else f - lo
    if k != 0:
        return math.nan
    fu, fw = envelope_slopes(p, o, u, w, mode == ON_UPPER)
    return p[o + E_KLOCK] * w - (fu * w + fw * a)


@njit(inline="always")
def located_rate(p, o, s, so, u, w, a, mode, k):
    """``dg/dt`` of ``located_switching`` where the gear is locked (N/s): how fast a
    locked episode reaches an envelope, zero where it only touches it. inf on an envelope
    (the exit function's own rate is not taken)."""
    if mode != LOCK:
        return math.inf
    fu, fw = envelope_slopes(p, o, u, w, k == 0)
    rel = fu * w + fw * a - p[o + E_KLOCK] * w
    return rel if k == 0 else -rel


@njit(inline="always")
def located_transition(mode, k):
    if mode == LOCK:
        return ON_UPPER if k == 0 else ON_LOWER
    return LOCK


@njit(inline="always")
def located_inside(mode, k):
    if mode == LOCK:
        return 1.0
    if k != 0:
        return 0.0
    return 1.0 if mode == ON_UPPER else -1.0


@njit(inline="always")
def _contact_partials(p, o, u, w, mode, d):
    if mode == FREE or mode == BUFF_CLIPPED or mode == DRAFT_CLIPPED:
        d[0], d[1] = 0.0, 0.0
        return
    kn, cc = p[o + C_KN], p[o + C_CC]
    if p[o + C_FMODE] == 0.0:
        c = p[o + C_COS] + p[o + C_MUSIN]
        d[0], d[1] = c * kn, c * cc
        return
    n = kn * (u - p[o + C_D] if mode == BUFF else u + p[o + C_D]) + cc * w
    sg = 1.0 if n > 0.0 else (-1.0 if n < 0.0 else 0.0)
    th = ftanh(p, w / p[o + C_EPS])
    ms = p[o + C_MUSIN]
    d[0] = p[o + C_COS] * kn + ms * sg * kn * th
    d[1] = p[o + C_COS] * cc + ms * (sg * cc * th + abs(n) * (1.0 - th * th) / p[o + C_EPS])


@njit(inline="always")
def eq8_partials(p, o, u, w, mode, d):
    _eq8_partials(p, o, u, w, 1.0 if mode & 2 else -1.0, 1.0 if mode & 1 else -1.0, d)


@njit(inline="always")
def spring_partials(p, o, u, d):
    d[0] = p[o] + 3.0 * p[o + 2] * u * u
    d[1] = p[o + 1]


@njit(inline="always")
def no_partials(d):
    d[0], d[1] = 0.0, 0.0


@njit(inline="always")
def _penetration(p, o, u):
    d = p[o + C_D]
    return u - d if u >= d else (u + d if u <= -d else 0.0)


@njit(inline="always")
def spring_energy(p, o, u):
    """The spring's energy ``k u^2/2 + k3 u^4/4`` (J)."""
    return (0.5 * p[o] + 0.25 * p[o + 2] * u * u) * u * u


@njit(inline="always")
def contact_energy(p, o, u):
    """The contact's elastic energy, with the share of the printed friction (which is
    proportional to the stiff force and so conservative)."""
    pen = _penetration(p, o, u)
    c = p[o + C_COS] + (p[o + C_MUSIN] if p[o + C_FMODE] == 0.0 else 0.0)
    return 0.5 * c * p[o + C_KN] * pen * pen


@njit(inline="always")
def spring_dissipation(p, o, w):
    return p[o + 1] * w * w


@njit(inline="always")
def contact_dissipation(p, o, u, w, mode):
    """Damping and sliding friction; on a clipped branch the stored energy it lets go."""
    if mode == FREE:
        return 0.0
    printed = p[o + C_FMODE] == 0.0
    c = p[o + C_COS] + (p[o + C_MUSIN] if printed else 0.0)
    if mode == BUFF_CLIPPED or mode == DRAFT_CLIPPED:
        return -c * p[o + C_KN] * _penetration(p, o, u) * w
    if printed:
        return c * p[o + C_CC] * w * w
    n = p[o + C_KN] * (u - p[o + C_D] if mode == BUFF else u + p[o + C_D]) + p[o + C_CC] * w
    return (p[o + C_COS] * p[o + C_CC] * w * w
            + p[o + C_MUSIN] * abs(n) * ftanh(p, w / p[o + C_EPS]) * w)


# Step-rule stiffness, per kind (plain Python, once per run): the tangent stiffness
# (N/m) that sets the chain's highest mode, the velocity stiffness (N s/m) that a
# smooth sign or blend puts on the lighter mass, and the gear stroke (m) they are
# taken at. ``fmax`` is the force the element is taken to carry (the excitation
# amplitude): the gears at the stroke where their loading branch carries it.
class StepStiffness(NamedTuple):
    k: float
    c: float = 0.0
    stroke: float = 0.0


def _exp(x):
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def gear_branch(p, o, s, branch):
    """Bracket of Eq. 8 (with the solid stop) and its slope in the stroke ``s`` at zero
    rate, on the loading (0) or unloading (1) branch: plain Python, for the step rule."""
    q = o + (Q_LOAD if branch == 0 else Q_UNLOAD)
    F0, F1, F2, F3, F4, g1, g2, xm, pp = p[q:q + BRANCH_SIZE]
    f = F0 + F1 * _exp(g1 * s) + F2 * _exp(g2 * s) + F3 + F4 * (s / xm) ** pp
    slope = F1 * g1 * _exp(g1 * s) + F2 * g2 * _exp(g2 * s)
    slope += F4 * pp * (s / xm) ** (pp - 1) / xm if s > 0 else 0.0
    if s > p[o + Q_TRAVEL]:  # solid beyond the travel
        f += p[o + Q_KSOLID] * (s - p[o + Q_TRAVEL])
        slope += p[o + Q_KSOLID]
    return f, slope


def blend_c(p, o, s):
    """Velocity stiffness (N s/m) of the smooth blend at stroke ``s``: the jump between
    the branches over ``2 v_eps``."""
    return abs(gear_branch(p, o, s, 0)[0] - gear_branch(p, o, s, 1)[0]) / (2 * p[o + Q_VEPS])


def _step_gear(p, o, fmax):
    lo, hi = 0.0, 10.0 * p[o + B_XMAX]
    if gear_branch(p, o, hi, 0)[0] > fmax:
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if gear_branch(p, o, mid, 0)[0] < fmax else (lo, mid)
    _, k = gear_branch(p, o, hi, 0)
    c = blend_c(p, o, hi) if p[o + Q_SWITCH] == SWITCH_SMOOTH else 0.0
    return StepStiffness(max(k, 0.0), c, hi)


def _step_envelope(p, o, fmax):  # between the envelopes it is locked
    k, _, stroke = _step_gear(p, o, fmax)
    return StepStiffness(max(k, p[o + E_KLOCK]), 0.0, stroke)


def _step_contact(p, o, fmax):
    k = p[o + C_KN] * (p[o + C_COS] + p[o + C_MUSIN])
    c = p[o + C_MUSIN] * fmax / p[o + C_EPS] if p[o + C_FMODE] != 0.0 else 0.0
    return StepStiffness(k, c)


# The registry: every kind once, with its parameter block as named fields, its
# internal state, its number of switching functions and its step-rule stiffness.
# Packing, the Model's parameter slots, the kernels' state layout and the step rule
# are read from here; the compiled laws above dispatch on its codes.
class Kind(NamedTuple):
    code: int
    name: str
    fields: tuple[str, ...]  # the packed parameter block, in order
    state: tuple[str, ...] = ()  # internal state, in the state vector beside y
    switches: int = 0  # switching functions (see ``switching``)
    step: Callable | None = None  # (p, o, fmax) -> StepStiffness; None: no stiffness
    laws: dict = {}  # protocol function -> its call (see models/_generate.py); else default
    doc: str = ""


_BRANCH = ("F0", "F1", "F2", "F3", "F4", "g1", "g2", "xmax", "p")
_EQ8_FIELDS = (tuple(f"loading.{k}" for k in _BRANCH) + tuple(f"unloading.{k}" for k in _BRANCH)
               + ("g3", "vmax", "r", "switch", "v_eps", "travel", "K_solid"))
KINDS = (
    Kind(SPRING, "spring", ("k", "c", "k3"), step=lambda p, o, fmax: StepStiffness(p[o]),
         doc="F = k u + k3 u^3 + c w",
         laws=dict(force="spring_force(p, o, u, w)", partials="spring_partials(p, o, u, d)",
                   stored_energy="spring_energy(p, o, u)",
                   dissipation="spring_dissipation(p, o, w)")),
    Kind(CONTACT, "contact", ("Kn", "Cc", "d", "cospsi", "musin", "no_adhesion",
                              "friction_mode", "friction_eps"), switches=2, step=_step_contact,
         doc="coupler slack contact, paper Eqs. 4-7 (Kn = Kc/cos psi, musin = mu sin psi)",
         laws=dict(force="contact_force(p, o, u, w, mode)",
                   force_natural="contact_force_natural(p, o, u, w)",
                   partials="_contact_partials(p, o, u, w, mode, d)",
                   natural_mode="contact_mode(p, o, u, w)",
                   switching="contact_switching(p, o, u, w, mode, k)",
                   transition="contact_transition(mode, k)", inside="contact_inside(mode, k)",
                   stored_energy="contact_energy(p, o, u)",
                   dissipation="contact_dissipation(p, o, u, w, mode)")),
    Kind(EQ8, "eq8", _EQ8_FIELDS, switches=2, step=_step_gear,
         doc="draft gear, paper Eq. 8",
         laws=dict(force="eq8_force(p, o, u, w, mode)",
                   force_natural="eq8_force_natural(p, o, u, w)",
                   partials="eq8_partials(p, o, u, w, mode, d)", natural_mode="eq8_mode(u, w)",
                   switching="eq8_switching(u, w, k)", transition="eq8_transition(mode, k)",
                   inside="eq8_inside(mode, k)")),
    Kind(HARMONIC, "harmonic", ("Ft", "omega", "phi"),
         doc="F = Ft sin(omega t + phi), Eq. 3", laws=dict(force="harmonic_force(p, o, t)")),
    Kind(ENVELOPE, "envelope", _EQ8_FIELDS + ("K_lock",), state=("F", "u"), step=_step_envelope,
         doc="draft gear: force state clipped between the Eq. 8 envelopes",
         laws=dict(force="envelope_force(p, o, s, so, u, w)",
                   partials="_envelope_partials(p, o, s, so, u, w, d)",
                   init_state="envelope_init(p, o, s, so, u, w)",
                   commit_state="envelope_commit(p, o, s, so, u, w)",
                   state_scale="envelope_state_scale(p, o, i)")),
    Kind(ENVELOPE_LOCATED, "envelope_located", _EQ8_FIELDS + ("K_lock",), state=("F", "u"),
         switches=2, step=_step_envelope,
         doc="the envelope gear with its lock/clip transitions located as events",
         laws=dict(force="located_force(p, o, s, so, u, w, mode)",
                   force_natural="envelope_force(p, o, s, so, u, w)",
                   partials="located_partials(p, o, s, so, u, w, mode, d)",
                   natural_mode="located_mode(p, o, s, so, u, w)",
                   switching_state="located_switching(p, o, s, so, u, w, a, mode, k)",
                   transition="located_transition(mode, k)", inside="located_inside(mode, k)",
                   init_state="envelope_init(p, o, s, so, u, w)",
                   commit_state="envelope_commit(p, o, s, so, u, w)",
                   commit_branch="located_commit(p, o, s, so, u, w, mode)",
                   state_scale="envelope_state_scale(p, o, i)")),
)
assert all(k.code == i for i, k in enumerate(KINDS))
assert [len(k.fields) for k in KINDS] == [SPRING_SIZE, CONTACT_SIZE, EQ8_SIZE, HARMONIC_SIZE,
                                          ENVELOPE_SIZE, ENVELOPE_SIZE]
assert all(len(k.state) <= MAX_STATE and k.switches <= MAX_SWITCHES for k in KINDS)
N_KINDS = len(KINDS)
BLOCK_SIZES = {k.code: len(k.fields) for k in KINDS}
STATE_SIZES = {k.code: len(k.state) for k in KINDS}
# kinds whose branches read their state (the event path commits it by branch)
BRANCH_STATE = tuple(bool(k.state and k.switches) for k in KINDS)
# kinds whose switching functions read the rate's derivative ``a`` (the kernels evaluate
# the end-of-step slope for them at every step)
NEEDS_ACCEL = tuple(bool(re.search(r"\ba\b", k.laws.get("switching_state", ""))) for k in KINDS)
KIND_CODES = {k.name: k.code for k in KINDS}

# The dispatchers over kinds (force, force_natural, partials, natural_mode, switching,
# transition, inside, stored_energy, dissipation, init_state, commit_state, state_scale)
# and the right-hand side's loops over kinds (element_forces) are written from
# ``KINDS[...].laws`` by models/_generate.py into models/_dispatch.py, which is
# rewritten here whenever the registry changes.
from ._generate import ensure as _ensure_dispatch  # noqa: E402

_ensure_dispatch()
from ._dispatch import (commit_branch, commit_state, dissipation, element_forces, force,  # noqa: E402
                        force_natural, init_state, inside, natural_mode, partials, state_scale,
                        stored_energy, switching, switching_state, transition)


def one_pass_law(kind: int) -> str:
    """The kind's one-pass law as a call in ``p, o, u, w, t`` (its ``force_natural``, else
    its ``force``), for generated code; "" for a law that needs the element's state or
    branch, which generated code does not carry."""
    laws = KINDS[kind].laws
    call = laws.get("force_natural", laws["force"])
    return "" if re.search(r"\b(s|so|mode)\b", call) else call


def law_call(name: str, kind: int, **args: str) -> str:
    """The kind's own call of protocol function ``name`` (its declared law, else the
    protocol's default), its arguments written as ``args`` (every argument of the
    dispatcher but ``kind``: its name -> the text to put there), for generated code that
    knows the kind. Inlined, it copies that kind's law alone, where the dispatcher
    ``name(kind, ...)`` would copy every kind's before the others are pruned."""
    from ._generate import PROTOCOL, _law

    (params, default), = [(a, d) for n, a, d, _ in PROTOCOL if n == name]
    wanted = set(params.split(", ")) - {"kind"}
    if set(args) != wanted:
        raise TypeError(f"law_call({name!r}) takes {sorted(wanted)}, not {sorted(args)}")
    call = _law(KINDS[kind], name) or default or ""
    names = {**args, "kind": str(kind)}
    return re.sub(r"\b([A-Za-z_]\w*)\b(?!\s*\()", lambda m: names.get(m[1], m[1]), call)

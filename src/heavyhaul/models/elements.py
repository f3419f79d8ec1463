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
where a switching function changes sign (model-spec.md section 5).

Parameter blocks (offset ``o`` into the run-time array ``p``) are packed by
:mod:`heavyhaul.models.chain`; derived constants (``Kc/cos(psi)``,
``mu*sin(psi)``) are packed once there, so the kernels never recompute them.
All quantities SI.
"""

import math

from numba import njit

SPRING = 0  # spring-damper, optionally cubic (Duffing): [k, c, k3]
CONTACT = 1  # coupler slack contact, paper Eqs. 4-7
EQ8 = 2  # draft gear, paper Eq. 8
HARMONIC = 3  # excitation Ft*sin(omega*t + phi), paper Eq. 3

KIND_NAMES = {SPRING: "spring", CONTACT: "contact", EQ8: "eq8", HARMONIC: "harmonic"}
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
Q_G3, Q_VMAX, Q_R, Q_SWITCH, Q_VEPS = range(2 * BRANCH_SIZE, 2 * BRANCH_SIZE + 5)
EQ8_SIZE = 2 * BRANCH_SIZE + 5
SWITCH_SHARP, SWITCH_SMOOTH = 0, 1
# Eq. 8 modes: bit 1 set when X >= 0, bit 0 set when V >= 0.

# Number of switching functions an element may have (see ``switching``).
MAX_SWITCHES = 2


@njit(inline="always")
def _spow(x, e):
    """Sign-preserving power: the smooth extension of x**e below zero."""
    if x >= 0.0:
        return x**e
    return -((-x) ** e)


@njit(inline="always")
def _branch(p, q, s, dyn):
    """The bracket of Eq. 8 on the branch starting at p[q]."""
    return (
        p[q + B_F0]
        + p[q + B_F1] * math.exp(p[q + B_G1] * s)
        + p[q + B_F2] * math.exp(p[q + B_G2] * s)
        + p[q + B_F3]
        + p[q + B_F4] * _spow(s / p[q + B_XMAX], p[q + B_P]) * dyn
    )


@njit(inline="always")
def eq8_force(p, o, u, w, mode):
    """Draft-gear force of paper Eq. 8 on the branch ``mode``.

    ``F = sgn(X) [F0 + F1 e^(g1 s) + F2 e^(g2 s) + F3 + F4 (s/xmax)^p e^(-g3 |V/vmax|^r)]``
    with ``s = |X|``; loading when ``X V >= 0`` (sharp switch) or the tanh
    blend of model-spec.md section 3 (smooth switch).
    """
    return _eq8(p, o, u, w, 1.0 if mode & 2 else -1.0, 1.0 if mode & 1 else -1.0)


@njit(inline="always")
def _eq8(p, o, u, w, sx, sv):
    """Eq. 8 with the signs of X and V of the branch given as +-1."""
    s = sx * u
    dyn = math.exp(-p[o + Q_G3] * _spow(sv * w / p[o + Q_VMAX], p[o + Q_R]))
    if p[o + Q_SWITCH] == SWITCH_SHARP:
        q = Q_LOAD if sx == sv else Q_UNLOAD
        return sx * _branch(p, o + q, s, dyn)
    bl = _branch(p, o + Q_LOAD, s, dyn)
    bu = _branch(p, o + Q_UNLOAD, s, dyn)
    wgt = 0.5 * (1.0 + math.tanh(sx * w / p[o + Q_VEPS]))
    return sx * (bu + (bl - bu) * wgt)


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
    return p[o + C_COS] * n + p[o + C_MUSIN] * abs(n) * math.tanh(w / p[o + C_EPS])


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
    return p[o + C_COS] * n + p[o + C_MUSIN] * abs(n) * math.tanh(w / p[o + C_EPS])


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
def force_natural(kind, p, o, u, w, t):
    """Force of element ``kind`` on the branch the state is on (plain RK4)."""
    if kind == CONTACT:
        return contact_force_natural(p, o, u, w)
    return force(kind, p, o, u, w, t, natural_mode(kind, p, o, u, w))


@njit(inline="always")
def force(kind, p, o, u, w, t, mode):
    """Force of element ``kind`` (see the module docstring for its sign)."""
    if kind == EQ8:
        return eq8_force(p, o, u, w, mode)
    if kind == CONTACT:
        return contact_force(p, o, u, w, mode)
    if kind == SPRING:
        return spring_force(p, o, u, w)
    return harmonic_force(p, o, t)


@njit(inline="always")
def natural_mode(kind, p, o, u, w):
    """The branch the element is on at elongation ``u`` and rate ``w``."""
    if kind == EQ8:
        return eq8_mode(u, w)
    if kind == CONTACT:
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
    return 0


@njit(inline="always")
def switching(kind, p, o, u, w, mode, k):
    """Switching function ``k`` (0 or 1) that bounds branch ``mode``.

    Its sign change marks where the element leaves the branch. Returns
    ``nan`` where the branch has no such surface. Every function is linear
    in the state, so it can be located on an interpolant of the step.
    """
    if kind == EQ8:
        return u if k == 0 else w
    if kind == CONTACT:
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
    return math.nan


@njit(inline="always")
def transition(kind, mode, k):
    """The branch entered when switching function ``k`` of ``mode`` crosses zero."""
    if kind == EQ8:
        return mode ^ (2 if k == 0 else 1)
    if kind == CONTACT:
        if mode == FREE:
            return BUFF if k == 0 else DRAFT
        if mode == BUFF:
            return FREE if k == 0 else BUFF_CLIPPED
        if mode == BUFF_CLIPPED:
            return FREE if k == 0 else BUFF
        if mode == DRAFT:
            return FREE if k == 0 else DRAFT_CLIPPED
        return FREE if k == 0 else DRAFT
    return mode


@njit(inline="always")
def inside(kind, mode, k):
    """Sign of switching function k on the inside of branch ``mode``."""
    if kind == EQ8:
        if k == 0:
            return 1.0 if mode & 2 else -1.0
        return 1.0 if mode & 1 else -1.0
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
def outside(kind, p, o, u, w, mode):
    """True if (u, w) has left branch ``mode`` across one of its switching surfaces."""
    for k in range(MAX_SWITCHES):
        if switching(kind, p, o, u, w, mode, k) * inside(kind, mode, k) < 0.0:
            return True
    return False

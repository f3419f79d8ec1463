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
from typing import NamedTuple

from numba import njit

SPRING = 0  # spring-damper, optionally cubic (Duffing): [k, c, k3]
CONTACT = 1  # coupler slack contact, paper Eqs. 4-7
EQ8 = 2  # draft gear, paper Eq. 8
HARMONIC = 3  # excitation Ft*sin(omega*t + phi), paper Eq. 3
ENVELOPE = 4  # draft gear: force state clipped between Eq. 8 envelopes

KIND_NAMES = {SPRING: "spring", CONTACT: "contact", EQ8: "eq8", HARMONIC: "harmonic",
              ENVELOPE: "envelope"}  # (and KINDS, the registry, at the end)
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
SWITCH_SHARP, SWITCH_SMOOTH = 0, 1
# Eq. 8 modes: bit 1 set when X >= 0, bit 0 set when V >= 0.

# Number of switching functions an element may have (see ``switching``).
MAX_SWITCHES = 2


@njit(inline="always")
def _spow(x, e):
    """Sign-preserving power: the smooth extension of x**e below zero.

    ``e = 1`` (the rate exponent r of the paper preset) skips the library call;
    pow(x, 1) is x exactly, so results do not change, and an RK4 step of the paper
    preset makes 8 pow calls instead of 16 (sharp switch) or 16 instead of 24
    (smooth) (benchmarks/bench.py)."""
    if e == 1.0:
        return x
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
def _solid(p, o, s):
    """The solid gear beyond its travel: ``K_solid (s - travel)`` (0 before it)."""
    over = s - p[o + Q_TRAVEL]
    return p[o + Q_KSOLID] * over if over > 0.0 else 0.0


@njit(inline="always")
def eq8_force(p, o, u, w, mode):
    """Draft-gear force of paper Eq. 8 on the branch ``mode``.

    ``F = sgn(X) [F0 + F1 e^(g1 s) + F2 e^(g2 s) + F3 + F4 (s/xmax)^p e^(-g3 |V/vmax|^r)]``
    with ``s = |X|``; loading when ``X V >= 0`` (sharp switch) or the tanh
    blend of model-spec.md section 3 (smooth switch). Beyond ``travel`` the
    solid stiffness ``K_solid (s - travel)`` adds to both branches (``travel``
    infinite: Eq. 8 as printed).
    """
    return _eq8(p, o, u, w, 1.0 if mode & 2 else -1.0, 1.0 if mode & 1 else -1.0)


@njit(inline="always")
def _eq8(p, o, u, w, sx, sv):
    """Eq. 8 with the signs of X and V of the branch given as +-1."""
    s = sx * u
    dyn = math.exp(-p[o + Q_G3] * _spow(sv * w / p[o + Q_VMAX], p[o + Q_R]))
    solid = _solid(p, o, s)
    if p[o + Q_SWITCH] == SWITCH_SHARP:
        q = Q_LOAD if sx == sv else Q_UNLOAD
        return sx * (_branch(p, o + q, s, dyn) + solid)
    bl = _branch(p, o + Q_LOAD, s, dyn)
    bu = _branch(p, o + Q_UNLOAD, s, dyn)
    wgt = 0.5 * (1.0 + math.tanh(sx * w / p[o + Q_VEPS]))
    return sx * (bu + (bl - bu) * wgt + solid)


@njit(inline="always")
def envelope_bounds(p, o, u, w):
    """(lower, upper) envelope of the gear at elongation u and rate w.

    For compression ``u >= 0`` the unloading and loading brackets of Eq. 8 (with
    its rate factor and the solid stop); mirrored for ``u < 0``.
    """
    s = abs(u)
    dyn = math.exp(-p[o + Q_G3] * _spow(abs(w) / p[o + Q_VMAX], p[o + Q_R]))
    solid = _solid(p, o, s)
    bl = _branch(p, o + Q_LOAD, s, dyn) + solid
    bu = _branch(p, o + Q_UNLOAD, s, dyn) + solid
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
def init_state(kind, p, o, s, so, u, w):
    """Give a stateful element its initial state if it has none (nan): the
    envelope gear starts as if locked from zero force at u = 0."""
    if kind == ENVELOPE and not (s[so + ES_U] == s[so + ES_U]):
        s[so + ES_F] = 0.0
        s[so + ES_U] = 0.0
        f = envelope_force(p, o, s, so, u, w)
        s[so + ES_F] = f
        s[so + ES_U] = u


@njit(inline="always")
def commit_state(kind, p, o, s, so, u, w):
    """After an accepted step at (u, w): the element's new state."""
    if kind == ENVELOPE:
        f = envelope_force(p, o, s, so, u, w)
        s[so + ES_F] = f
        s[so + ES_U] = u


@njit(inline="always")
def state_scale(kind, p, o, i):
    """The length (m) that one unit of state ``i`` stands for, so that a separation in
    the element's state counts like one in the elongations (the force over the
    locked stiffness for the envelope gear). 0 marks a state that records the
    element's elongation (the envelope's ``u``): a perturbed copy sets it to its own."""
    if kind == ENVELOPE and i == ES_F:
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
def force_natural(kind, p, o, s, so, u, w, t):
    """Force of element ``kind`` on the branch the state is on (plain RK4), in one pass."""
    if kind == CONTACT:
        return contact_force_natural(p, o, u, w)
    if kind == EQ8:
        return eq8_force_natural(p, o, u, w)
    if kind == SPRING:
        return spring_force(p, o, u, w)
    if kind == ENVELOPE:
        return envelope_force(p, o, s, so, u, w)
    return harmonic_force(p, o, t)


@njit(inline="always")
def force(kind, p, o, s, so, u, w, t, mode):
    """Force of element ``kind`` on branch ``mode`` (see the module docstring for its
    sign); ``s[so:]`` is the element's state (stateful kinds only)."""
    if kind == EQ8:
        return eq8_force(p, o, u, w, mode)
    if kind == CONTACT:
        return contact_force(p, o, u, w, mode)
    if kind == SPRING:
        return spring_force(p, o, u, w)
    if kind == ENVELOPE:
        return envelope_force(p, o, s, so, u, w)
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
    """Sign of switching function k on the inside of branch ``mode`` (0 for a kind
    without switching functions)."""
    if kind == EQ8:
        if k == 0:
            return 1.0 if mode & 2 else -1.0
        return 1.0 if mode & 1 else -1.0
    if kind != CONTACT:
        return 0.0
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


# The registry: every kind once, with its parameter block as named fields, its
# internal state and its number of switching functions. Packing, the Model's
# parameter slots and the kernels' state layout are read from here.
class Kind(NamedTuple):
    code: int
    name: str
    fields: tuple[str, ...]  # the packed parameter block, in order
    state: tuple[str, ...] = ()  # internal state, in the state vector beside y
    switches: int = 0  # switching functions (see ``switching``)
    doc: str = ""


_BRANCH = ("F0", "F1", "F2", "F3", "F4", "g1", "g2", "xmax", "p")
_EQ8_FIELDS = (tuple(f"loading.{k}" for k in _BRANCH) + tuple(f"unloading.{k}" for k in _BRANCH)
               + ("g3", "vmax", "r", "switch", "v_eps", "travel", "K_solid"))
KINDS = (
    Kind(SPRING, "spring", ("k", "c", "k3"), doc="F = k u + k3 u^3 + c w"),
    Kind(CONTACT, "contact", ("Kn", "Cc", "d", "cospsi", "musin", "no_adhesion",
                              "friction_mode", "friction_eps"), switches=2,
         doc="coupler slack contact, paper Eqs. 4-7 (Kn = Kc/cos psi, musin = mu sin psi)"),
    Kind(EQ8, "eq8", _EQ8_FIELDS, switches=2, doc="draft gear, paper Eq. 8"),
    Kind(HARMONIC, "harmonic", ("Ft", "omega", "phi"), doc="F = Ft sin(omega t + phi), Eq. 3"),
    Kind(ENVELOPE, "envelope", _EQ8_FIELDS + ("K_lock",), state=("F", "u"),
         doc="draft gear: force state clipped between the Eq. 8 envelopes"),
)
assert all(k.code == i for i, k in enumerate(KINDS))
assert [len(k.fields) for k in KINDS] == [SPRING_SIZE, CONTACT_SIZE, EQ8_SIZE, HARMONIC_SIZE,
                                          ENVELOPE_SIZE]
N_KINDS = len(KINDS)
BLOCK_SIZES = {k.code: len(k.fields) for k in KINDS}
STATE_SIZES = {k.code: len(k.state) for k in KINDS}
KIND_CODES = {k.name: k.code for k in KINDS}

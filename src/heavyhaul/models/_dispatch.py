"""The dispatchers over element kinds, generated from the registry
(``elements.KINDS[...].laws``) by heavyhaul.models._generate; do not edit: the
import of heavyhaul.models.elements rewrites this file when the registry changes."""

import math

from numba import njit

from .elements import (CONTACT, ENVELOPE, ENVELOPE_LOCATED, EQ8, HARMONIC, MAX_STATE,
                       SPRING, _contact_partials, _envelope_partials, _uw,
                       contact_dissipation, contact_energy, contact_force,
                       contact_force_natural, contact_inside, contact_mode,
                       contact_switching, contact_transition, envelope_commit,
                       envelope_force, envelope_init, envelope_state_scale, eq8_force,
                       eq8_force_natural, eq8_inside, eq8_mode, eq8_partials, eq8_switching,
                       eq8_transition, harmonic_force, located_commit, located_force,
                       located_inside, located_mode, located_partials, located_switching,
                       located_transition, no_partials, spring_dissipation, spring_energy,
                       spring_force, spring_partials)


@njit(inline="always")
def force(kind, p, o, s, so, u, w, t, mode):
    """Force of element ``kind`` on branch ``mode`` (its sign: see ``elements``);
    ``s[so:]`` is its state."""
    if kind == SPRING:
        return spring_force(p, o, u, w)
    if kind == CONTACT:
        return contact_force(p, o, u, w, mode)
    if kind == EQ8:
        return eq8_force(p, o, u, w, mode)
    if kind == HARMONIC:
        return harmonic_force(p, o, t)
    if kind == ENVELOPE:
        return envelope_force(p, o, s, so, u, w)
    return located_force(p, o, s, so, u, w, mode)


@njit(inline="always")
def force_natural(kind, p, o, s, so, u, w, t):
    """Force on the branch the state is on (plain RK4), in one pass."""
    if kind == SPRING:
        return spring_force(p, o, u, w)
    if kind == CONTACT:
        return contact_force_natural(p, o, u, w)
    if kind == EQ8:
        return eq8_force_natural(p, o, u, w)
    if kind == HARMONIC:
        return harmonic_force(p, o, t)
    return envelope_force(p, o, s, so, u, w)


@njit(inline="always")
def partials(kind, p, o, s, so, u, w, t, mode, d):
    """``d[0] = dF/du`` (N/m), ``d[1] = dF/dw`` (N s/m), ``d[2 + i] = dF/ds_i`` on branch
    ``mode`` (``d`` holds ``2 + MAX_STATE``)."""
    for i in range(MAX_STATE):
        d[2 + i] = 0.0
    if kind == SPRING:
        spring_partials(p, o, u, d)
        return
    if kind == CONTACT:
        _contact_partials(p, o, u, w, mode, d)
        return
    if kind == EQ8:
        eq8_partials(p, o, u, w, mode, d)
        return
    if kind == ENVELOPE:
        _envelope_partials(p, o, s, so, u, w, d)
        return
    if kind == ENVELOPE_LOCATED:
        located_partials(p, o, s, so, u, w, mode, d)
        return
    no_partials(d)


@njit(inline="always")
def natural_mode(kind, p, o, s, so, u, w):
    """The branch the element is on at (u, w) and its state ``s[so:]``."""
    if kind == CONTACT:
        return contact_mode(p, o, u, w)
    if kind == EQ8:
        return eq8_mode(u, w)
    if kind == ENVELOPE_LOCATED:
        return located_mode(p, o, s, so, u, w)
    return 0


@njit(inline="always")
def switching(kind, p, o, u, w, mode, k):
    """Switching function ``k`` that bounds branch ``mode`` (nan: no such surface); linear
    in the state."""
    if kind == CONTACT:
        return contact_switching(p, o, u, w, mode, k)
    if kind == EQ8:
        return eq8_switching(u, w, k)
    return math.nan


@njit(inline="always")
def switching_state(kind, p, o, s, so, u, w, a, mode, k):
    """A switching function that reads the element's state ``s[so:]`` and the rate's
    derivative ``a`` (the located envelope gear's); by default the kind's ``switching``."""
    if kind == ENVELOPE_LOCATED:
        return located_switching(p, o, s, so, u, w, a, mode, k)
    return switching(kind, p, o, u, w, mode, k)


@njit(inline="always")
def transition(kind, mode, k):
    """The branch entered when switching function ``k`` of ``mode`` crosses zero."""
    if kind == CONTACT:
        return contact_transition(mode, k)
    if kind == EQ8:
        return eq8_transition(mode, k)
    if kind == ENVELOPE_LOCATED:
        return located_transition(mode, k)
    return mode


@njit(inline="always")
def inside(kind, mode, k):
    """Sign of switching function ``k`` on the inside of branch ``mode`` (0: none)."""
    if kind == CONTACT:
        return contact_inside(mode, k)
    if kind == EQ8:
        return eq8_inside(mode, k)
    if kind == ENVELOPE_LOCATED:
        return located_inside(mode, k)
    return 0.0


@njit(inline="always")
def stored_energy(kind, p, o, u):
    """Energy (J) the element stores at ``u``."""
    if kind == SPRING:
        return spring_energy(p, o, u)
    if kind == CONTACT:
        return contact_energy(p, o, u)
    return 0.0


@njit(inline="always")
def dissipation(kind, p, o, s, so, u, w, t, mode):
    """Power (W) it takes out beyond what it stores: ``F w - d(stored)/dt`` (by default its
    whole ``F w``)."""
    if kind == SPRING:
        return spring_dissipation(p, o, w)
    if kind == CONTACT:
        return contact_dissipation(p, o, u, w, mode)
    return force(kind, p, o, s, so, u, w, t, mode) * w


@njit(inline="always")
def init_state(kind, p, o, s, so, u, w):
    """Give a stateful element its initial state where it has none (nan)."""
    if kind == ENVELOPE or kind == ENVELOPE_LOCATED:
        envelope_init(p, o, s, so, u, w)
        return


@njit(inline="always")
def commit_state(kind, p, o, s, so, u, w):
    """After an accepted step: its new state."""
    if kind == ENVELOPE or kind == ENVELOPE_LOCATED:
        envelope_commit(p, o, s, so, u, w)
        return


@njit(inline="always")
def commit_branch(kind, p, o, s, so, u, w, mode):
    """On the event path, at an event and at a step's end: the state of an element whose
    branches read it, from branch ``mode``."""
    if kind == ENVELOPE_LOCATED:
        located_commit(p, o, s, so, u, w, mode)
        return


@njit(inline="always")
def state_scale(kind, p, o, i):
    """The length (m) one unit of state ``i`` stands for in a separation (0: a state that
    records the elongation; a perturbed copy sets it to its own)."""
    if kind == ENVELOPE or kind == ENVELOPE_LOCATED:
        return envelope_state_scale(p, o, i)
    return 0.0


@njit(inline="always")
def element_forces(t, y, s, ch, fe, modes, frozen):
    """``fe[e]``: the force of every element at (t, y), one loop per kind (the kind
    known inside it), on the branches ``modes`` if ``frozen``, else on the natural
    ones."""
    n = ch.minv.shape[0]
    p = ch.p
    for j in range(ch.kstart[SPRING], ch.kstart[SPRING + 1]):
        e = ch.order[j]
        o = ch.off[e]
        u, w = _uw(y, n, ch.a[e], ch.b[e])
        fe[e] = spring_force(p, o, u, w)
    for j in range(ch.kstart[CONTACT], ch.kstart[CONTACT + 1]):
        e = ch.order[j]
        o = ch.off[e]
        u, w = _uw(y, n, ch.a[e], ch.b[e])
        if frozen:
            fe[e] = contact_force(p, o, u, w, modes[e])
        else:
            fe[e] = contact_force_natural(p, o, u, w)
    for j in range(ch.kstart[EQ8], ch.kstart[EQ8 + 1]):
        e = ch.order[j]
        o = ch.off[e]
        u, w = _uw(y, n, ch.a[e], ch.b[e])
        if frozen:
            fe[e] = eq8_force(p, o, u, w, modes[e])
        else:
            fe[e] = eq8_force_natural(p, o, u, w)
    for j in range(ch.kstart[HARMONIC], ch.kstart[HARMONIC + 1]):
        e = ch.order[j]
        o = ch.off[e]
        fe[e] = harmonic_force(p, o, t)
    for j in range(ch.kstart[ENVELOPE], ch.kstart[ENVELOPE + 1]):
        e = ch.order[j]
        o = ch.off[e]
        so = ch.soff[e]
        u, w = _uw(y, n, ch.a[e], ch.b[e])
        fe[e] = envelope_force(p, o, s, so, u, w)
    for j in range(ch.kstart[ENVELOPE_LOCATED], ch.kstart[ENVELOPE_LOCATED + 1]):
        e = ch.order[j]
        o = ch.off[e]
        so = ch.soff[e]
        u, w = _uw(y, n, ch.a[e], ch.b[e])
        if frozen:
            fe[e] = located_force(p, o, s, so, u, w, modes[e])
        else:
            fe[e] = envelope_force(p, o, s, so, u, w)

"""Accuracy reference: adaptive DOP853 with event location at every switch.

Independent of the fixed-step kernels except for the force laws: scipy's
``solve_ivp(method="DOP853")`` integrates each smooth piece with the branches
frozen, a terminal event stops it where a switching function of the current
branch crosses zero (the slack boundaries ``Y = +-d``, the contact's
zero-force surface under ``no_adhesion``, the gear's ``X = 0`` and ``V = 0``),
the branch changes, and the integration restarts there. Slow (Python calls per
stage): meant for short horizons in tests and convergence checks.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import ParameterError
from ..models import elements as el
from ..models.chain import build_chain
from . import kernels as K


def reference(P, t_eval: np.ndarray, x0=None, rtol: float = 1e-11, atol: float = 1e-13,
              max_events: int = 100000, log: list | None = None) -> np.ndarray:
    """States at times ``t_eval`` (increasing, from 0) by DOP853 with events.

    Returns an array (len(t_eval), 2n). ``P`` is a preset's parameters or a
    :class:`heavyhaul.Model`; ``x0`` defaults to theirs. If ``log`` is a list, every
    switch is appended to it as ``(t, element name, old branch, new branch, state)``.
    """
    from ..model import Model
    if isinstance(P, Model):
        chain, x0 = P.chain, P.x0 if x0 is None else x0
    else:
        chain, x0 = build_chain(P), P.preset.x0 if x0 is None else x0
    return reference_chain(chain, t_eval, x0, rtol, atol, max_events, log)


def reference_chain(chain, t_eval, x0, rtol=1e-11, atol=1e-13, max_events=100000, log=None):
    """:func:`reference` of a chain (:class:`heavyhaul.models.chain.Chain`) from ``x0``."""
    pk = chain.pack()
    if pk.has_state:
        raise ParameterError("gear_model", "'envelope' and 'envelope_located' have a force "
                             "state that the adaptive reference does not carry", "envelope",
                             "check the envelope gear by step halving of rk4 instead")
    ch = pk.kernel()
    s0 = pk.state0()
    y = np.asarray(x0, dtype=np.float64)
    t_eval = np.asarray(t_eval, dtype=np.float64)
    modes = K.modes_of(y, s0, ch)
    switchable = [(e, k) for e, elem in enumerate(chain.elements)
                  for k in range(el.KINDS[elem.kind].switches)]

    def make_event(e, k, t_start):
        def g(t, yy):
            # At the restart the state lies on the surface it just crossed, by rounding
            # on either side of it (u + d = -9e-18): solve_ivp would then miss a return
            # across it within its first step. The start counts as inside.
            if t == t_start:
                return 1.0
            v = K.switch_value(yy, ch, modes, e, k)
            return 1.0 if np.isnan(v) else v
        g.terminal = True
        g.direction = -1  # leaving the inside of the branch
        return g

    out = np.empty((len(t_eval), y.size))
    t = 0.0
    i = 0
    while i < len(t_eval) and t_eval[i] <= t:
        out[i] = y
        i += 1
    for _ in range(max_events):
        if i >= len(t_eval):
            return out
        events = [make_event(e, k, t) for e, k in switchable]
        sol = solve_ivp(lambda tt, yy: K.rhs_frozen(tt, yy, s0, ch, modes), (t, t_eval[-1]), y,
                        method="DOP853", rtol=rtol, atol=atol, dense_output=True, events=events)
        if sol.status < 0:
            raise RuntimeError(f"reference integration failed at t = {sol.t[-1]}: {sol.message}")
        t_stop = sol.t[-1]
        j = np.searchsorted(t_eval, t_stop, side="right")
        if j > i:
            out[i:j] = sol.sol(t_eval[i:j]).T
            i = j
        if sol.status == 0:
            return out
        hit = [n for n, te in enumerate(sol.t_events) if len(te)]
        y = sol.y_events[hit[0]][0].copy()
        t = float(sol.t_events[hit[0]][0])
        for n in hit:
            e, k = switchable[n]
            old = int(modes[e])
            modes[e] = K.next_mode(chain.elements[e].kind, modes[e], k)
            if log is not None:
                log.append((t, chain.elements[e].name, old, int(modes[e]), y.copy()))
            # Filippov sliding: the new branch's flow points straight back out.
            probe = y + 1e-9 * K.rhs_frozen(t, y, s0, ch, modes)
            if K.switch_value(probe, ch, modes, e, k) < 0:
                raise RuntimeError(
                    f"reference integration: element '{chain.elements[e].name}' sticks at "
                    f"t = {t:.9g} s (Filippov sliding on the sharp branch switch); the "
                    f"reference does not integrate sliding motion: use branch_switch='smooth'")
    raise RuntimeError(f"reference integration: more than {max_events} events before "
                       f"t = {t_eval[-1]} (the sharp switch sticks there?)")

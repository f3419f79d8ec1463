"""The integration step: a default from the stiffest time scale, and checks.

Fixed-step RK4 must resolve (model-spec.md section 5):

* the highest natural frequency of the chain in contact: contact stiffness
  (with the printed friction's share) plus the draft gears' tangent stiffness,
  over the masses; ``STEPS_PER_MODE`` steps per period of that mode by default,
  a warning below ``MIN_STEPS_PER_MODE``;
* the velocity stiffness of the smooth branch blend, ``dF/(2 v_eps)`` over the
  coupler mass, and of the smooth Coulomb sign, ``mu sin(psi) N/eps``: RK4 is
  stable for ``h*lambda < 2.78``; the default keeps ``h*lambda <= STIFF_FACTOR``.

The gear stiffness and the blend's force jump are taken at the stroke where the
loading branch carries the excitation amplitude ``Ft`` (with the solid stiffness
if that stroke lies beyond the travel); the envelope gear's stiffness is at
least its locked stiffness. The default step is then
shortened so that a forcing period holds an integer number of steps.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh

from ..errors import CoarseStepWarning, ParameterError
from ..models import elements as el

STEPS_PER_MODE = 50
MAX_STEPS = 10**10  # more than this in one run is a mistake, not a computation
MIN_STEPS_PER_MODE = 20
STIFF_FACTOR = 2.0
RK4_STABILITY = 2.78


@dataclass(frozen=True)
class StepScales:
    """Time scales that bound the step (s, 1/s)."""

    mode_period: float  # period of the highest natural frequency in contact
    stiff_rate: float  # largest velocity-stiffness rate (0 if none)
    stroke: float  # gear stroke used for the estimate (m)

    def h_max(self) -> float:
        h = self.mode_period / STEPS_PER_MODE
        if self.stiff_rate > 0:
            h = min(h, STIFF_FACTOR / self.stiff_rate)
        return h


def _exp(x):
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _gear(p, o, s, branch):
    q = o + (el.Q_LOAD if branch == 0 else el.Q_UNLOAD)
    F0, F1, F2, F3, F4, g1, g2, xm, pp = p[q:q + el.BRANCH_SIZE]
    force = F0 + F1 * _exp(g1 * s) + F2 * _exp(g2 * s) + F3 + F4 * (s / xm) ** pp
    slope = F1 * g1 * _exp(g1 * s) + F2 * g2 * _exp(g2 * s)
    slope += F4 * pp * (s / xm) ** (pp - 1) / xm if s > 0 else 0.0
    if s > p[o + el.Q_TRAVEL]:  # solid beyond the travel
        force += p[o + el.Q_KSOLID] * (s - p[o + el.Q_TRAVEL])
        slope += p[o + el.Q_KSOLID]
    return force, slope


def _blend_rate(pk, e, elem, s):
    """The smooth blend's stiff rate (1/s) of gear element ``e`` at stroke ``s``: the
    jump between its branches over ``2 v_eps``, per unit of the lighter mass."""
    o = pk.off[e]
    fl, _ = _gear(pk.p, o, s, 0)
    fu, _ = _gear(pk.p, o, s, 1)
    mi = max(pk.minv[i] for i in (elem.a, elem.b) if i >= 0)
    return abs(fl - fu) / (2 * pk.p[o + el.Q_VEPS]) * mi


def scales(chain, P) -> StepScales:
    """Estimate the stiff time scales of ``chain`` with parameters ``P``."""
    pk = chain.pack()
    n = chain.n
    K = np.zeros((n, n))
    fmax = max(abs(P["Ft"]), 1.0)
    stroke = 0.0
    rate = 0.0
    for e, elem in zip(range(len(chain.elements)), chain.elements):
        o = pk.off[e]
        p = pk.p
        if elem.kind == el.SPRING:
            k = p[o]
        elif elem.kind == el.CONTACT:
            k = p[o + el.C_KN] * (p[o + el.C_COS] + p[o + el.C_MUSIN])
            if p[o + el.C_FMODE] != 0.0:
                mi = max(pk.minv[i] for i in (elem.a, elem.b) if i >= 0)
                rate = max(rate, p[o + el.C_MUSIN] * fmax / p[o + el.C_EPS] * mi)
        elif elem.kind in (el.EQ8, el.ENVELOPE):
            lo, hi = 0.0, 10.0 * p[o + el.B_XMAX]
            if _gear(p, o, hi, 0)[0] > fmax:
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if _gear(p, o, mid, 0)[0] < fmax else (lo, mid)
            s = hi
            stroke = max(stroke, s)
            _, k = _gear(p, o, s, 0)
            if elem.kind == el.EQ8 and p[o + el.Q_SWITCH] == el.SWITCH_SMOOTH:
                rate = max(rate, _blend_rate(pk, e, elem, s))
            k = max(k, 0.0)
            if elem.kind == el.ENVELOPE:  # between the envelopes it is locked
                k = max(k, p[o + el.E_KLOCK])
        else:
            continue
        for i in (elem.a, elem.b):
            if i >= 0:
                K[i, i] += k
        if elem.a >= 0 and elem.b >= 0:
            K[elem.a, elem.b] -= k
            K[elem.b, elem.a] -= k
    w2 = eigh(K, np.diag(chain.masses), eigvals_only=True)
    wmax = math.sqrt(max(w2.max(), 1e-300))
    return StepScales(2 * math.pi / wmax, rate, stroke)


def blend_rate_at(chain, states) -> tuple[float, float, int]:
    """The smooth blend's stiff rate (1/s) at the largest stroke the ``states``
    (rows of the chain's state) reach, that stroke (m) and its row; (0, 0, -1)
    without a blend.

    The default step takes the rate where the loading branch carries ``Ft``; a
    motion that goes deeper meets a larger force jump, so a run checks its own
    strokes against the step after the fact.
    """
    pk = chain.pack()
    rate, reach, row = 0.0, 0.0, -1
    for e, elem in enumerate(chain.elements):
        if elem.kind != el.EQ8 or pk.p[pk.off[e] + el.Q_SWITCH] != el.SWITCH_SMOOTH:
            continue
        u = np.abs((states[:, elem.a] if elem.a >= 0 else 0.0)
                   - (states[:, elem.b] if elem.b >= 0 else 0.0))
        u = np.where(np.isfinite(u), u, -1.0)
        if u.size == 0 or u.max() < 0:
            continue
        i = int(np.argmax(u))
        r = _blend_rate(pk, e, elem, float(u[i]))
        if r > rate:
            rate, reach, row = r, float(u[i]), i
    return rate, reach, row


def default_step(chain, P) -> float:
    """The default RK4 step (s): resolves every stiff scale, integer steps per period."""
    T = 2 * math.pi / P["omega"]
    h = scales(chain, P).h_max()
    if not (h > 0 and T / h < MAX_STEPS):
        raise ParameterError("dt", "has no usable default: the stiffest scale of these parameters "
                             f"asks for {h:.3g} s", h, "make the model less stiff (v_eps, "
                             "friction_eps, Kc, the gear's g1) or give --dt")
    return T / math.ceil(T / h)


def check_count(n_steps: int, dt: float, span: str) -> None:
    """Refuse a run of more than ``MAX_STEPS`` steps before it starts."""
    if n_steps > MAX_STEPS:
        raise ParameterError("dt", f"gives {n_steps:.3g} steps over {span}, more than "
                             f"{MAX_STEPS:.0e}", dt, "use a larger dt or a shorter run")


def check_step(dt: float, chain, P) -> list[str]:
    """Validate a user step; warn (CoarseStepWarning) and return the warnings if coarse."""
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ParameterError("dt", "must be a finite number > 0 (s)", dt,
                             f"omit it for the default {default_step(chain, P):.3g} s")
    sc = scales(chain, P)
    msgs = []
    per_mode = sc.mode_period / dt
    if per_mode < MIN_STEPS_PER_MODE:
        msgs.append(
            f"dt = {dt:.3g} s resolves the stiffest mode (period {sc.mode_period:.3g} s) with "
            f"{per_mode:.1f} steps, fewer than {MIN_STEPS_PER_MODE}: results may be artefacts of "
            f"the step; use dt <= {sc.mode_period / MIN_STEPS_PER_MODE:.3g} s")
    if sc.stiff_rate * dt > RK4_STABILITY:
        msgs.append(
            f"dt = {dt:.3g} s is beyond RK4's stability for the smooth switch/friction rate "
            f"{sc.stiff_rate:.3g} 1/s (h*lambda = {sc.stiff_rate * dt:.2f} > {RK4_STABILITY}); "
            f"use dt <= {STIFF_FACTOR / sc.stiff_rate:.3g} s or a larger v_eps/friction_eps")
    for m in msgs:
        warnings.warn(m, CoarseStepWarning, stacklevel=3)
    return msgs

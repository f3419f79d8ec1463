"""The integration step: a default from the stiffest time scale, and checks.

Fixed-step RK4 must resolve (docs/integration.md, The step):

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


def _blend_rate(pk, e, elem, s):
    """The smooth blend's stiff rate (1/s) of gear element ``e`` at stroke ``s``: the
    jump between its branches over ``2 v_eps``, per unit of the lighter mass."""
    mi = max(pk.minv[i] for i in (elem.a, elem.b) if i >= 0)
    return el.blend_c(pk.p, pk.off[e], s) * mi


def scales(chain, P) -> StepScales:
    """Estimate the stiff time scales of ``chain`` with parameters ``P``: each element's
    step stiffness as its kind declares it (``elements.KINDS[kind].step``)."""
    pk = chain.pack()
    n = chain.n
    K = np.zeros((n, n))
    fmax = max(abs(P["Ft"]), 1.0)
    stroke = 0.0
    rate = 0.0
    for e, elem in enumerate(chain.elements):
        law = el.KINDS[elem.kind].step
        if law is None:
            continue
        st = law(pk.p, pk.off[e], fmax)
        stroke = max(stroke, st.stroke)
        if st.c > 0:
            mi = max(pk.minv[i] for i in (elem.a, elem.b) if i >= 0)
            rate = max(rate, st.c * mi)
        k = st.k
        for i in (elem.a, elem.b):
            if i >= 0:
                K[i, i] += k
        if elem.a >= 0 and elem.b >= 0:
            K[elem.a, elem.b] -= k
            K[elem.b, elem.a] -= k
    d = 1.0 / np.sqrt(np.asarray(chain.masses, dtype=np.float64))  # K x = w2 M x, M diagonal
    w2 = np.linalg.eigvalsh(d[:, None] * K * d[None, :])  # (numpy's: scipy.linalg's import
    # costs a CLI call 0.08 s)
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
                             "friction_eps, Kc, the gear's g1) or give dt")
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

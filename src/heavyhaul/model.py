"""A model built in Python: masses, elements between them, an initial state.

The presets (``heavyhaul.preset``) describe the paper's chain with named
parameters; a :class:`Model` is any chain of the element kinds of
:mod:`heavyhaul.models.elements`, built in a few lines::

    duffing = hh.Model.build(
        masses={"m": 1.0},
        elements=[("spring", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
                  ("drive", "harmonic", None, "m", dict(Ft=0.5, omega=1.2, phi=0.0))],
        x0=[1.0, 0.0])
    ds = hh.simulate_model(duffing, t_end=100.0, dt=0.01)
    od = hh.model_orbit(duffing, "drive.Ft", [0.2, 0.3, 0.5], transient=50, record=64)

Every element field is a parameter named ``element.field`` (SI units, the
fields of ``elements.KINDS``); ``omega`` and ``Ft`` name those of every harmonic
element. A sweep writes the swept value into its slots; the structure, and so
the compiled code, stays the same. Outputs: the displacement and velocity of
every mass and the elongation ``u_<element>``, rate ``w_<element>`` and force
``F_<element>`` of every element. Each run goes through the same core as the
presets (:mod:`heavyhaul.integrate.kernels`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping, Sequence

import numpy as np
import xarray as xr

from .errors import DivergenceError, ParameterError
from .integrate import kernels as K
from .integrate import sections as S
from .models import elements as el
from .models.chain import Chain, Element

ALIASES = ("omega", "Ft")  # names of the fields of every harmonic element


@dataclass(frozen=True)
class Model:
    """A chain (masses in kg, elements) and its initial state ``[x..., v...]``."""

    chain: Chain
    x0: tuple[float, ...]
    name: str = "user"

    @classmethod
    def build(cls, masses: Mapping[str, float], elements: Sequence[tuple],
              x0: Sequence[float] | None = None, name: str = "user") -> "Model":
        """``elements``: ``(name, kind, a, b, fields)`` with ``kind`` a name of
        ``elements.KINDS``, ``a``/``b`` mass names or None (the ground), ``fields`` a
        mapping of every field of the kind."""
        names = list(masses)
        for m, v in masses.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(f"masses.{m}", "must be a finite mass > 0 (kg)", v,
                                     "give the mass in kg")
        built = []
        for spec in elements:
            ename, kname, a, b, fields = spec
            if kname not in el.KIND_CODES:
                raise ParameterError(f"{ename}.kind", f"must be one of {', '.join(el.KIND_CODES)}",
                                     kname, "use e.g. spring")
            kind = el.KINDS[el.KIND_CODES[kname]]
            missing = [f for f in kind.fields if f not in fields]
            extra = [f for f in fields if f not in kind.fields]
            if missing or extra:
                raise ParameterError(f"{ename}", f"a {kname} element takes the fields "
                                     f"{', '.join(kind.fields)}", dict(fields),
                                     f"missing {missing}, unknown {extra}")
            node = []
            for side in (a, b):
                if side is not None and side not in names:
                    raise ParameterError(f"{ename}.nodes", "must name a mass or None (ground)",
                                         side, f"one of {names}")
                node.append(-1 if side is None else names.index(side))
            built.append(Element(ename, kind.code, node[0], node[1],
                                 tuple(float(fields[f]) for f in kind.fields)))
        chain = Chain(tuple(float(masses[m]) for m in names), tuple(names), tuple(built))
        x0 = np.zeros(2 * len(names)) if x0 is None else np.asarray(x0, dtype=float).ravel()
        if x0.shape != (2 * len(names),) or not np.all(np.isfinite(x0)):
            raise ParameterError("x0", f"must be {2 * len(names)} finite numbers [x..., v...]",
                                 list(x0), "give displacements then velocities")
        return cls(chain, tuple(float(v) for v in x0), name)

    def slots(self, param: str) -> list[tuple[int, int]]:
        """(element index, field index) pairs that parameter ``param`` writes."""
        out = []
        for i, e in enumerate(self.chain.elements):
            fields = el.KINDS[e.kind].fields
            if param in ALIASES and e.kind == el.HARMONIC:
                out.append((i, fields.index(param)))
            elif "." in param and param.split(".", 1)[0] == e.name:
                f = param.split(".", 1)[1]
                if f in fields:
                    out.append((i, fields.index(f)))
        if not out:
            raise ParameterError("param", "must name an element field (element.field) or "
                                 f"{' / '.join(ALIASES)}", param,
                                 f"e.g. {self.chain.elements[0].name}."
                                 f"{el.KINDS[self.chain.elements[0].kind].fields[0]}")
        return out

    def with_value(self, param: str, value: float) -> "Model":
        """The model with ``param`` set to ``value`` in every slot it names."""
        elements = list(self.chain.elements)
        for i, f in self.slots(param):
            p = list(elements[i].params)
            p[f] = float(value)
            elements[i] = replace(elements[i], params=tuple(p))
        return replace(self, chain=replace(self.chain, elements=tuple(elements)))

    @property
    def omega(self) -> float:
        """The excitation frequency (rad/s): that of the first harmonic element."""
        for e in self.chain.elements:
            if e.kind == el.HARMONIC:
                return e.params[1]
        raise ParameterError("model", "has no harmonic element, so no forcing period", self.name,
                             "add a harmonic element for sections and orbit diagrams")


def _method(integrator):
    if integrator not in K.METHODS:
        raise ParameterError("integrator", f"must be one of {', '.join(K.METHODS)}", integrator,
                             "use rk4_event")
    return K.METHODS[integrator]


def simulate_model(model: Model, t_end: float, dt: float, *, integrator: str = "rk4_event",
                   save_every: int = 1, u_bound: float = 1e3) -> xr.Dataset:
    """Time history of a :class:`Model` by fixed-step RK4 (s, m, m/s, N)."""
    method = _method(integrator)
    for name, v in (("t_end", t_end), ("dt", dt), ("u_bound", u_bound)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ParameterError(name, "must be a finite number > 0", v, "in SI units")
    pk = model.chain.pack()
    n = model.chain.n
    n_steps = int(round(t_end / dt))
    n_save = n_steps // save_every + 1
    out = np.empty((n_save, 2 * n + pk.n_state))
    ylast = np.empty(2 * n)
    stat = np.zeros(K.STAT_SIZE, dtype=np.int64)
    K.integrate(np.array(model.x0), pk.state0(),
                K.plan(0, dt, 0, n_save, save_every, n_steps - (n_save - 1) * save_every, method,
                       u_bound), pk.kernel(), out, ylast, stat)
    if stat[K.S_STATUS] != K.OK:
        t_fail = stat[K.S_STEP] * dt
        raise DivergenceError(f"model '{model.name}' diverged at t = {t_fail:.6g} s (step "
                              f"{stat[K.S_STEP]}, dt = {dt:.3g} s): the state became non-finite "
                              f"or an elongation exceeded u_bound = {u_bound}; try a smaller dt",
                              t_fail - dt, ylast.copy())
    t = np.arange(n_save) * save_every * dt
    ne = len(model.chain.elements)
    U, W, F = (np.empty((n_save, ne)) for _ in range(3))
    K.element_outputs(out, t, pk.kernel(), U, W, F)
    data = {}
    for i, m in enumerate(model.chain.mass_names):
        data[f"x_{m}"] = ("t", out[:, i], {"long_name": f"displacement of {m}", "units": "m"})
        data[f"v_{m}"] = ("t", out[:, n + i], {"long_name": f"velocity of {m}", "units": "m/s"})
    for j, e in enumerate(model.chain.elements):
        data[f"u_{e.name}"] = ("t", U[:, j], {"long_name": f"elongation of {e.name}", "units": "m"})
        data[f"w_{e.name}"] = ("t", W[:, j], {"long_name": f"rate of {e.name}", "units": "m/s"})
        data[f"F_{e.name}"] = ("t", F[:, j], {"long_name": f"force of {e.name}", "units": "N"})
    return xr.Dataset(data, coords={"t": ("t", t, {"units": "s"})},
                      attrs=dict(model=model.name, integrator=integrator, dt=float(dt),
                                 n_events=int(stat[K.S_EVENTS])))


def model_orbit(model: Model, param: str, values: Sequence[float], *, transient: int = 100,
                record: int = 64, steps_per_period: int = 400, integrator: str = "rk4_event",
                lyapunov: bool = True, d0: float = 1e-8, tol: float = 1e-6,
                max_period: int = 16, lyap_tol: float = 0.01,
                u_bound: float = 1e3) -> xr.Dataset:
    """Orbit diagram of a :class:`Model` over ``param``: strobe (every forcing period),
    largest Lyapunov exponent (1/s) and label per value, all points in parallel."""
    from .analysis.orbit import classify, label_text

    method = _method(integrator)
    values = np.asarray(values, dtype=float).ravel()
    models = [model.with_value(param, v) for v in values]
    packs = [m.chain.pack() for m in models]
    T = np.array([2 * math.pi / m.omega for m in models])
    nv, mm = len(values), 2 * model.chain.n
    y0 = np.concatenate([np.array(model.x0), packs[0].state0()])
    out = S.Sections(np.full((nv, record, mm), np.nan), np.full((nv, 1), np.nan),
                     np.full((nv, 1, mm), np.nan), np.zeros((nv, 1)),
                     np.zeros((nv, S.RES_SIZE), dtype=np.int64), np.full((nv, 1), np.nan),
                     np.full((nv, y0.size), np.nan))
    pts = S.Points(np.repeat(y0[None], nv, axis=0), T / steps_per_period,
                   np.full(nv, steps_per_period, dtype=np.int64), np.zeros(nv, dtype=np.int64),
                   np.stack([p.minv for p in packs]), np.stack([p.p for p in packs]))
    S.sweep(pts, S.orbit(0.0, 0, 0, transient, record, method, u_bound,
                         d0 if lyapunov else 0.0, -1), packs[0].kernel(), out)
    period = np.array([-1 if out.res[j, S.P_STATUS] else
                       classify(out.strobe[j], out.lam[j, 0], T[j], tol, max_period, lyap_tol)
                       for j in range(nv)])
    return xr.Dataset(
        {"strobe": ((param, "k", "state"), out.strobe),
         "lyapunov": (param, out.lam[:, 0], {"units": "1/s"}),
         "period": (param, period),
         "label": (param, np.array([label_text(p) for p in period], dtype=object))},
        coords={param: values}, attrs=dict(model=model.name, integrator=integrator,
                                           transient_periods=transient, record_periods=record))

"""A model: a chain of masses and elements, its initial state and its named outputs.

Every analysis takes a :class:`Model` (``simulate``, ``orbit_diagram``, the
reference); a preset's parameters become one with :meth:`Model.from_params` (or
just pass the Params or preset name, which the analyses turn into one). A user
builds any chain of the element kinds of :mod:`heavyhaul.models.elements` in a few
lines::

    duffing = hh.Model.build(
        masses={"m": 1.0},
        elements=[("spring", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
                  ("drive", "harmonic", None, "m", dict(Ft=0.5, omega=1.2, phi=0.0))],
        x0=[1.0, 0.0])
    ds = hh.simulate(duffing, t_end=100.0, dt=0.01, u_bound=1e3)
    od = hh.orbit_diagram(duffing, "drive.Ft", [0.2, 0.3, 0.5], transient=50, record=64,
                          steps_per_period=400)

Every element field of a user model is a parameter named ``element.field`` (SI
units, the fields of ``elements.KINDS``); ``omega`` and ``Ft`` name those of every
harmonic element. A sweep writes the swept value into its slots; the structure,
and so the compiled code, stays the same. A preset model's parameters are the
preset's (``Kc``, ``omega``, ``buffer.loading.xmax`` ...): a sweep repacks the
chain from them, again with the same structure.

Outputs: a preset's named observables (``X1``, ``F_DGL``, ...); for a user model
the displacement ``x_<mass>`` and velocity ``v_<mass>`` of every mass and the
elongation ``u_<element>``, rate ``w_<element>`` and force ``F_<element>`` of
every element; for both the chain state ``q``, ``qdot`` per mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np

from .errors import ParameterError
from .integrate import kernels as K
from .models import elements as el
from .models.chain import Chain, Element, Observable, build_chain, preset_observables
from .params import Params

ALIASES = ("omega", "Ft")  # names of the fields of every harmonic element


@dataclass(frozen=True)
class Model:
    """A chain (masses in kg, elements), its initial state ``[x..., v...]`` and what a
    run writes (``observables``; None: every mass and element). ``params``: the preset
    values a preset model was built from (None for a user model).

    >>> import heavyhaul as hh
    >>> duffing = hh.Model.build({"m": 1.0}, [
    ...     ("spring", "spring", "m", None, dict(k=-1.0, c=0.3, k3=1.0)),
    ...     ("drive", "harmonic", None, "m", dict(Ft=0.2, omega=1.2, phi=0.0))],
    ...     x0=[1.0, 0.0], name="duffing")
    >>> hh.Model.from_params(hh.preset("paper")).chain.n   # the paper's two masses
    2
    """

    chain: Chain
    x0: tuple[float, ...]
    name: str = "user"
    observables: tuple[Observable, ...] | None = None
    params: Params | None = None

    @classmethod
    def from_params(cls, P: Params) -> "Model":
        """The model of a preset with the values of ``P``."""
        chain = build_chain(P)
        return cls(chain, tuple(P.preset.x0), P.preset.name, preset_observables(P, chain), P)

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

    # --- parameters ------------------------------------------------------------------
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

    def check_param(self, param: str) -> None:
        """Refuse a parameter that cannot be swept, saying which can."""
        P = self.params
        if P is None:
            self.slots(param)
            return
        if param not in P:
            raise ParameterError("param", f"must be a parameter of preset '{P.preset.name}'",
                                 param, f"see `heavyhaul params --preset {P.preset.name}`")
        if P.spec(param).rule in ("choice", "bool"):
            raise ParameterError("param", "must be a numeric parameter", param,
                                 "sweep a number such as omega, Ft, Mv or buffer.loading.xmax")

    def sweep_values(self, param: str, values, option: str, example: str) -> np.ndarray:
        """``values`` of a swept ``param`` as floats, refused if the parameter cannot be
        swept or there are none (``option`` and ``example`` name the flag in errors)."""
        self.check_param(param)
        values = np.asarray(values, dtype=np.float64).ravel()
        if values.size == 0:
            raise ParameterError(option, "must hold at least one value", list(values), example)
        return values

    def param_info(self, param: str) -> tuple[str, str]:
        """(unit, description) of a parameter."""
        if self.params is not None:
            spec = self.params.spec(param)
            return spec.unit, spec.doc
        e, f = self.slots(param)[0]
        return "", f"{el.KINDS[self.chain.elements[e].kind].fields[f]} of " \
                   f"{self.chain.elements[e].name}"

    def with_value(self, param: str, value: float) -> "Model":
        """The model with ``param`` set to ``value`` in every slot it names."""
        elements = list(self.chain.elements)
        for i, f in self.slots(param):
            p = list(elements[i].params)
            p[f] = float(value)
            elements[i] = replace(elements[i], params=tuple(p))
        return replace(self, chain=replace(self.chain, elements=tuple(elements)))

    def at(self, param: str, value: float) -> "Model":
        """The model with ``param = value``: a preset's through its parameters (which
        validates the value and repacks the chain), a user model's into its slots."""
        if self.params is None:
            return self.with_value(param, value)
        return replace(Model.from_params(self.params.replace(**{param: float(value)})),
                       x0=self.x0, name=self.name)

    def attrs(self) -> dict[str, Any]:
        """Attributes that say what ran: the preset's ``param_*`` values, or the model."""
        if self.params is not None:
            return self.params.to_attrs()
        return dict(model=self.name)

    # --- what the analyses read --------------------------------------------------------
    @property
    def omega(self) -> float:
        """The excitation frequency (rad/s): that of the first harmonic element."""
        for e in self.chain.elements:
            if e.kind == el.HARMONIC:
                return e.params[1]
        raise ParameterError("model", "has no harmonic element, so no forcing period", self.name,
                             "add a harmonic element, or give dt and t_end")

    @property
    def drive(self) -> dict[str, float]:
        """Amplitude (N, the largest) and frequency (rad/s) of the excitation, for the
        step rule."""
        ft = [abs(e.params[0]) for e in self.chain.elements if e.kind == el.HARMONIC]
        return {"Ft": max(ft, default=0.0), "omega": self.omega}

    @property
    def sharp_switch(self) -> bool:
        """True if a gear switches its branches sharply (a Filippov system)."""
        return any(e.kind == el.EQ8 and e.params[el.Q_SWITCH] == el.SWITCH_SHARP
                   for e in self.chain.elements)

    @property
    def contact_element(self) -> int:
        """The element whose entries the impact section records: the first contact (-1:
        none)."""
        return next((i for i, e in enumerate(self.chain.elements) if e.kind == el.CONTACT), -1)

    def initial(self, x0=None) -> np.ndarray:
        """The initial mechanical state: ``x0`` (validated) or the model's."""
        doc, example = ("[x..., v...]", self.x0) if self.params is None else \
            (self.params.preset.x0_doc, self.params.preset.x0)
        y = np.asarray(self.x0 if x0 is None else x0, dtype=np.float64).ravel()
        if y.shape != (2 * self.chain.n,):
            raise ParameterError("x0", f"must have {2 * self.chain.n} numbers {doc}",
                                 list(np.atleast_1d(x0)), f"e.g. x0=[{', '.join(map(str, example))}]")
        if not np.all(np.isfinite(y)):
            raise ParameterError("x0", "must be finite", list(y), "give finite numbers")
        return y

    def element_outputs(self, t: np.ndarray, ys: np.ndarray, forces: bool = True):
        """Every element's elongation (m), rate (m/s) and force (N) at times ``t`` and
        states ``ys`` (rows ``[y, s]``; without ``s`` a stateful element's force is nan):
        three arrays (time, element). ``forces=False``: no force law is evaluated and
        the forces are nan (a sweep's section points need only the kinematics)."""
        pk = self.chain.pack()
        m = 2 * self.chain.n
        if ys.ndim != 2 or ys.shape[1] < m:  # the kernels read [x, v] of every row
            raise ParameterError("ys", f"must be rows of at least the {m} numbers [x, v] of "
                                 "the state", list(ys.shape), f"give an array (time, {m}) or "
                                 f"(time, {m + pk.n_state}) with the element state")
        want = m + pk.n_state
        if forces and ys.shape[1] < want:  # kinematics only: stateful forces unknown (nan)
            ys = np.hstack([ys, np.full((len(ys), want - ys.shape[1]), np.nan)])
        ne = len(self.chain.elements)
        U, W, F = (np.empty((len(t), ne)) for _ in range(3))
        # writable (copied only where not): a read-only array (an xarray coordinate's
        # values) is another Numba signature, compiled a second time
        ys = np.require(ys, np.float64, ["C", "W"])
        if not forces:
            K.element_kinematics(ys, pk.kernel(), U, W)
            F.fill(np.nan)
            return U, W, F
        K.element_outputs(ys, np.require(t, np.float64, ["C", "W"]), pk.kernel(), U, W, F)
        return U, W, F

    def output_values(self, t: np.ndarray, ys: np.ndarray,
                      kinematic: bool = False) -> dict[str, tuple[np.ndarray, dict]]:
        """The named outputs of :meth:`outputs` as ``name: (values, attrs)``, without
        a Dataset (``kinematic``: only those of the state, not of the forces)."""
        n = self.chain.n
        U, W, F = self.element_outputs(t, ys, forces=not kinematic)
        src = {"u": U, "w": W, "F": F, "x": ys[:, :n], "v": ys[:, n:2 * n]}
        data = {}
        for o in self.observables or self.default_observables():
            if kinematic and not o.kinematic:
                continue
            v = src[o.source][:, o.index]
            data[o.name] = (v if o.per == 1.0 else v / o.per,
                            {"long_name": o.long_name, "units": o.units})
        return data

    def outputs(self, t: np.ndarray, ys: np.ndarray) -> xr.Dataset:
        """Named outputs at times ``t`` and states ``ys`` (rows ``[y, s]``: the element
        state after the mechanical one; without it a stateful element's force is nan)."""
        import xarray as xr

        chain = self.chain
        n = chain.n
        data = {k: ("t", v, a) for k, (v, a) in self.output_values(t, ys).items()}
        ds = xr.Dataset(data, coords={"t": ("t", t, {"long_name": "time", "units": "s"}),
                                      "mass": ("mass", list(chain.mass_names))})
        ds["q"] = (("t", "mass"), ys[:, :n], {"long_name": "chain displacement", "units": "m"})
        ds["qdot"] = (("t", "mass"), ys[:, n:2 * n],
                      {"long_name": "chain velocity", "units": "m/s"})
        return ds

    def default_observables(self) -> tuple[Observable, ...]:
        """Every mass's x and v, every element's u, w and F."""
        out = []
        for i, m in enumerate(self.chain.mass_names):
            out += [Observable(f"x_{m}", "x", i, f"displacement of {m}", "m"),
                    Observable(f"v_{m}", "v", i, f"velocity of {m}", "m/s")]
        for j, e in enumerate(self.chain.elements):
            out += [Observable(f"u_{e.name}", "u", j, f"elongation of {e.name}", "m"),
                    Observable(f"w_{e.name}", "w", j, f"rate of {e.name}", "m/s"),
                    Observable(f"F_{e.name}", "F", j, f"force of {e.name}", "N")]
        return tuple(out)


def as_model(params) -> Model:
    """A Model as it is, or the model of a preset (Params, preset name, or mapping with
    an optional ``preset`` key)."""
    if isinstance(params, Model):
        return params
    from .simulation import as_params
    return Model.from_params(as_params(params))


def simulate_model(model: Model, t_end: float, dt: float, *, integrator: str = "rk4_event",
                   save_every: int = 1, u_bound: float = 1e3) -> xr.Dataset:
    """:func:`heavyhaul.simulate` of a user model, with its defaults for a model in any
    units (every step saved, elongations up to 1 km).

    >>> run = simulate_model(duffing, t_end=100.0, dt=0.01)      # doctest: +SKIP
    """
    from .simulation import simulate
    return simulate(model, t_end, dt, integrator=integrator, save_every=save_every,
                    u_bound=u_bound)


def model_orbit(model: Model, param: str, values: Sequence[float], *, transient: int = 100,
                record: int = 64, steps_per_period: int = 400, integrator: str = "rk4_event",
                lyapunov: bool = True, d0: float = 1e-8, tol: float = 1e-6,
                max_period: int = 16, lyap_tol: float = 0.01,
                u_bound: float = 1e3) -> xr.Dataset:
    """:func:`heavyhaul.orbit_diagram` of a user model, with defaults for a model in any
    units (400 steps per period, elongations up to 1 km).

    >>> od = model_orbit(duffing, "drive.Ft", [0.2, 0.3, 0.5])   # doctest: +SKIP
    """
    from .analysis.orbit import orbit_diagram
    return orbit_diagram(model, param, values, transient=transient, record=record,
                         steps_per_period=steps_per_period, integrator=integrator,
                         lyapunov=lyapunov, d0=d0, tol=tol, max_period=max_period,
                         lyap_tol=lyap_tol, u_bound=u_bound)

"""The draft-gear impact test: a wagon runs into a barrier or a standing wagon.

A loaded wagon (mass ``Mv``) at ``v0`` strikes, through the draft gear of the
parameters (any ``gear_model``), either a rigid barrier or a standing wagon of
mass ``target_mass``. The run follows the buff stroke from first contact until
the gear has come back to zero stroke (the wagons part) and returns, for each
speed, the force-displacement loop (the paper's Fig. 5), the peak force, the
maximum travel, the energy brought in (kinetic energy of the relative motion,
``mu v0^2 / 2`` with ``mu`` the reduced mass), the energy absorbed (the loop
area) and the absorption ratio (absorbed over the work of the loading stroke).
Each speed is also run at half the step and the change of the peak force is
reported, so a too-coarse step shows.

Units: speeds in the call and the table in km/h (the field's habit), all else SI.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import xarray as xr

from .. import __version__
from ..errors import DivergenceError, ParameterError
from ..model import Model
from ..models import elements as el
from ..models.chain import gear_element
from ..simulation import as_params, trajectory

TARGETS = ("barrier", "wagon")
CHUNK = 20_000  # steps per kernel call while waiting for the wagons to part


def _gear_of(source: Model, gear: str | None):
    """(kind, block, wagon mass) of the gear element ``gear`` of a Model (default: its
    first Eq. 8 or envelope gear); the wagon is the mass on the gear's first node."""
    gears = [e for e in source.chain.elements if e.kind in (el.EQ8, el.ENVELOPE, el.ENVELOPE_LOCATED)]
    names = [e.name for e in gears]
    if not gears or (gear is not None and gear not in names):
        raise ParameterError("gear", "must name a draft-gear element (eq8 or envelope) of the "
                             "model", gear, f"one of {names}" if names else "add a gear")
    e = gears[names.index(gear) if gear else 0]
    node = e.a if e.a >= 0 else e.b
    return e.kind, e.params, source.chain.masses[node]


def _model(kind, block, Mv, target, target_mass) -> Model:
    """The wagon (mass ``Mv``) on its draft gear against a barrier or a standing wagon."""
    k = el.KINDS[kind]
    gear = ("gear", k.name, "wagon", None if target == "barrier" else "target",
            dict(zip(k.fields, block)))
    masses = {"wagon": Mv} if target == "barrier" else {"wagon": Mv, "target": target_mass}
    return Model.build(masses, [gear], name=f"impact on a {target}")


def _run(model, v0, dt, t_max):
    """Integrate the impact until the gear is back at zero stroke; (t, u, w, F, status)."""
    n = model.chain.n
    y = np.zeros(2 * n)
    y[n] = v0
    ns = model.chain.pack().n_state
    rows = [np.concatenate([y, np.zeros(ns)])[None]]  # at rest: zero force, zero stroke
    status = "ok"
    steps = 0
    try:
        for good in trajectory(model, dt, y, u_bound=10.0, chunk=CHUNK):
            u = good[:, 0] - (good[:, 1] if n == 2 else 0.0)
            back = np.nonzero(u <= 0.0)[0]
            if back.size:
                rows.append(good[:back[0] + 1])
                break
            rows.append(good)
            steps += CHUNK
            if steps * dt >= t_max:
                status = f"the gear had not come back to zero stroke after {t_max:.3g} s"
                break
    except DivergenceError as exc:
        raise DivergenceError(f"impact at v0 = {v0:.4g} m/s diverged at t = {exc.t + dt:.4g} s "
                              "(gear stroke beyond 10 m or non-finite state); use a smaller dt",
                              exc.t, exc.state) from None
    ys = np.concatenate(rows)
    out = model.outputs(dt * np.arange(len(ys)), ys)
    return (out["t"].values, out["u_gear"].values, out["w_gear"].values, out["F_gear"].values,
            status)


def _figures(u, F):
    """Peak force, max travel, loading work, absorbed (loop area) of one stroke."""
    i = int(np.argmax(u))
    work_in = float(np.trapezoid(F[:i + 1], u[:i + 1]))
    absorbed = float(np.trapezoid(F, u))  # loading work minus the work given back
    return float(np.max(F)), float(u[i]), work_in, absorbed


def impact_test(params="paper", v0: Sequence[float] = (3, 5, 7, 9), *,
                target: str = "barrier", target_mass: float | None = None,
                dt: float = 1e-5, t_max: float = 5.0, check_step: bool = True,
                gear: str | None = None) -> xr.Dataset:
    """Run the impact test at the speeds ``v0`` (km/h); one Dataset over ``v0``.

    ``params``: a preset's parameters (its draft gear, wagon mass ``Mv``) or a
    :class:`heavyhaul.Model` (its gear element ``gear``, default the first, and the
    mass on that element's first node as the wagon). ``target``: ``"barrier"``
    (rigid) or ``"wagon"`` (standing, mass ``target_mass``, default the wagon's).
    ``dt``: RK4 step (s), event-aware.

    Returns a Dataset over ``v0`` with the loops ``x`` (m), ``F`` (N) and per speed
    ``peak_force`` (N), ``max_travel`` (m), ``energy_in``, ``absorbed`` (J), ``ratio``.

    >>> import heavyhaul as hh
    >>> imp = impact_test(hh.preset("paper", gear="mt2"), [3, 5], target="wagon")  # doctest: +SKIP
    >>> imp["peak_force"].values / 1e6, imp["ratio"].values                       # doctest: +SKIP
    """
    if isinstance(params, Model):
        kind, block, Mv = _gear_of(params, gear)
        source, attrs = params.name, params.attrs()
    else:
        P = as_params(params)
        (kind, block), Mv = gear_element(P), P["Mv"]
        source, attrs = P.preset.name, P.to_attrs()
    if target not in TARGETS:
        raise ParameterError("target", f"must be one of {', '.join(TARGETS)}", target,
                             "use target='barrier' or target='wagon'")
    speeds = np.asarray(list(v0), dtype=float)
    if speeds.size == 0 or not np.all(np.isfinite(speeds) & (speeds > 0)):
        raise ParameterError("v0", "must be one or more impact speeds > 0 (km/h)", list(v0),
                             "e.g. v0=[3, 5, 7, 9]")
    for name, val in (("dt", dt), ("t_max", t_max)):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise ParameterError(name, "must be a finite number > 0 (s)", val,
                                 f"e.g. {name}={dict(dt=1e-5, t_max=2.0)[name]}")
    mt = Mv if target_mass is None else target_mass
    if not (isinstance(mt, (int, float)) and math.isfinite(mt) and mt > 0):
        raise ParameterError("target_mass", "must be a finite mass > 0 (kg)", mt,
                             "e.g. target_mass=1e5")
    model = _model(kind, block, Mv, target, mt)
    mu = Mv if target == "barrier" else Mv * mt / (Mv + mt)
    loops, rows = [], []
    for v in speeds:
        vs = v / 3.6
        t, u, w, F, status = _run(model, vs, dt, t_max)
        peak, travel, work_in, absorbed = _figures(u, F)
        change = math.nan
        if check_step:
            peak2 = _figures(*_run(model, vs, dt / 2, t_max)[1:4:2])[0]
            change = abs(peak2 - peak) / peak
        loops.append((t, u, F))
        rows.append(dict(peak_force=peak, max_travel=travel, energy_in=0.5 * mu * vs**2,
                         work_loading=work_in, absorbed=absorbed,
                         ratio=absorbed / work_in if work_in > 0 else math.nan,
                         solid=bool(travel > block[el.Q_TRAVEL]),
                         peak_change_half_step=change, status=status))
    n = max(len(lp[0]) for lp in loops)
    pad = lambda k: np.array([np.pad(lp[k], (0, n - len(lp[k])), constant_values=np.nan)
                              for lp in loops])
    units = dict(peak_force="N", max_travel="m", energy_in="J", work_loading="J",
                 absorbed="J", ratio="1", solid="", peak_change_half_step="1", status="")
    docs = dict(peak_force="peak gear force", max_travel="maximum gear travel",
                energy_in="kinetic energy of the relative motion at impact",
                work_loading="work of the loading stroke (to maximum travel)",
                absorbed="energy absorbed: area of the force-displacement loop",
                ratio="absorption ratio absorbed / work_loading",
                solid="the gear went solid (travel beyond buffer.travel)",
                peak_change_half_step="relative change of the peak force at dt/2",
                status="ok, or why the record ends early")
    data = {k: ("v0", np.array([r[k] for r in rows]), {"units": units[k], "long_name": docs[k]})
            for k in units}
    data["x"] = (("v0", "sample"), pad(1), {"units": "m", "long_name": "gear stroke"})
    data["F"] = (("v0", "sample"), pad(2), {"units": "N", "long_name": "gear force"})
    data["t"] = (("v0", "sample"), pad(0), {"units": "s", "long_name": "time from contact"})
    ds = xr.Dataset(data, coords={"v0": ("v0", speeds, {"units": "km/h",
                                                        "long_name": "impact speed"})})
    ds.attrs.update(kind="impact_test", target=target, target_mass=float(mt), dt=float(dt),
                    integrator="rk4_event", preset=source, heavyhaul_version=__version__,
                    **attrs)
    return ds

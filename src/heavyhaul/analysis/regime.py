"""Regime maps: the kind of motion over two parameters (the paper's "3-D" diagrams).

Each row of the map is an orbit diagram over ``x`` at one value of ``y``, every point
from the same initial state (``seed = "fixed"``), so a point's result depends on its
own parameters only: the map is the same whatever the rows' order, the number of
threads or of Dask workers. Per point: the label (nP with n, quasi-periodic, chaotic,
unresolved, diverged), the largest Lyapunov exponent, the contact entries per period
and the peak coupler force. The peak force is read off a short second run of each point
(:func:`heavyhaul.simulate` from the point's end state, element state included, at its
step and integrator: the trajectory goes on) over ``peak_periods`` forcing periods,
which also gives each point's short time history (``view_*``) for the report's explorer.

Rows are written by ``checkpoint`` as they finish; ``resume`` takes a partial map's
finished rows, so an interrupted map loses only the row in progress. Ctrl-C inside a
row ends the map there: the result has the rows before it and ``complete = 0``.

Units: the parameters' own (SI), forces in N, exponents in 1/s.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
import xarray as xr

from ..errors import ParameterError
from ..model import as_model

# Samples per forcing period kept of each point's time history (the explorer's views).
VIEW_SAMPLES = 160
# The options of orbit_diagram a regime map passes on (seed and direction are fixed).
ORBIT_OPTIONS = ("transient", "record", "integrator", "steps_per_period", "phi0", "x0",
                 "lyapunov", "d0", "tol", "max_period", "lyap_tol", "max_impacts_per_period",
                 "u_bound", "check_step", "kernel", "device", "rtol")


def regime_map(params, x: str, x_values: Sequence[float], y: str, y_values: Sequence[float],
               *, transient: int = 300, record: int = 100, peak_periods: int = 2,
               progress: Callable[[int, int], None] | None = None,
               checkpoint: Callable[[xr.Dataset], None] | None = None,
               resume: xr.Dataset | None = None, client=None, **kw) -> xr.Dataset:
    """The motion's label, exponent, impacts and peak coupler force over ``x`` x ``y``.

    Parameters
    ----------
    params
        a :class:`heavyhaul.Model`, or a preset's Params, name or mapping.
    x, x_values, y, y_values
        the two swept parameters and their values (each row is an orbit diagram over
        ``x`` at one ``y``).
    transient, record
        forcing periods discarded, then recorded, at every point.
    peak_periods
        forcing periods after the record over which the peak coupler force is taken (a
        short second run of each point, from its end state); 0: no peak force and no
        views.
    progress, checkpoint, resume
        ``progress(done, total)`` in points; ``checkpoint(ds)`` after every row;
        ``resume``: a partial map of the same settings, whose finished rows are kept.
    client
        a ``distributed.Client``: each row's points run as tasks on its workers (a
        worker lost mid-map has its tasks rerun elsewhere by Dask); results identical.
    kw
        the options of :func:`heavyhaul.orbit_diagram` (``integrator``,
        ``steps_per_period``, ``check_step``, ``tol``, ``lyap_tol`` ...), except
        ``seed`` and ``direction``.

    Returns
    -------
    xarray.Dataset over (``y``, ``x``): ``label``, ``period`` (as orbit_diagram's),
    ``lyapunov`` (1/s), ``impacts_per_period``, ``peak_force`` (N, the largest
    ``|F|`` of the contact elements, else of every element), ``dt``, ``status``,
    ``strobe`` and, with ``peak_periods``, ``view_t`` and ``view_state``; with
    ``check_step``, ``label_half_step`` and ``label_changed``; ``row_done``.

    Examples
    --------
    >>> import numpy as np, heavyhaul as hh
    >>> m = hh.regime_map("paper", "omega", np.linspace(4, 6, 5), "Ft", [4e5, 5e5],
    ...                   transient=30, record=30)                      # doctest: +SKIP
    >>> m["label"].values                                               # doctest: +SKIP
    """
    from .. import __version__
    from .orbit import orbit_diagram

    for bad in ("seed", "direction"):
        if bad in kw:
            raise ParameterError(bad, "is fixed in a regime map (every point from x0, so the "
                                 "map does not depend on the order points run in)", kw[bad],
                                 f"leave {bad} out; follow an attractor with orbit_diagram")
    unknown = set(kw) - set(ORBIT_OPTIONS)
    if unknown:
        name = sorted(unknown)[0]
        raise ParameterError(name, f"is not an option of regime_map (it takes "
                             f"{', '.join(ORBIT_OPTIONS)})", kw[name], "remove it")
    model = as_model(params)
    if x == y:
        raise ParameterError("y", "must differ from x", y, "e.g. x='omega', y='Cc'")
    xs = model.sweep_values(x, x_values, "x_values", "e.g. x_values=numpy.linspace(3, 7, 80)")
    ys = model.sweep_values(y, y_values, "y_values", "e.g. y_values=numpy.linspace(2e3, 6e3, 40)")
    if isinstance(peak_periods, bool) or not isinstance(peak_periods, (int, np.integer)) \
            or peak_periods < 0:
        raise ParameterError("peak_periods", "must be an integer >= 0", peak_periods,
                             "e.g. peak_periods=2 (0: no peak force)")
    if peak_periods and kw.get("phi0", 0.0):
        raise ParameterError("phi0", "must be 0 with peak_periods (the second run goes on "
                             "from the end state at a whole number of periods)", kw["phi0"],
                             "leave phi0 out, or give peak_periods=0")
    settings = dict(x=x, y=y, transient=int(transient), record=int(record),
                    peak_periods=int(peak_periods),
                    **{k: v for k, v in kw.items() if v is not None and k not in ("kernel",
                                                                                  "device")})
    nx, ny = len(xs), len(ys)
    rows: list[xr.Dataset | None] = [None] * ny
    if resume is not None:
        _resume(resume, xs, ys, settings, rows)

    def dataset():
        return _dataset(model, xs, ys, rows, settings, __version__)

    done_points = sum(nx for r in rows if r is not None)
    for j in range(ny):
        if rows[j] is not None:
            continue
        at = model.at(y, float(ys[j]))
        base = done_points

        def row_progress(k, total, base=base):
            if progress is not None:
                progress(base + k, nx * ny)

        od = orbit_diagram(at, x, xs, transient=transient, record=record, seed="fixed",
                           client=client, progress=row_progress, **kw)
        if not od.attrs["complete"]:  # Ctrl-C inside the row: the map ends before it
            break
        rows[j] = _row(at, x, od, peak_periods, kw.get("integrator", "rk4_event"),
                       kw.get("u_bound", 1.0))
        done_points += nx
        if checkpoint is not None:
            checkpoint(dataset())
        if progress is not None:
            progress(done_points, nx * ny)
    return dataset()


def _coupler_elements(model) -> list[int]:
    from ..models import elements as el

    kinds = [e.kind for e in model.chain.elements]
    contacts = [i for i, k in enumerate(kinds) if k == el.CONTACT]
    return contacts or [i for i, k in enumerate(kinds) if k != el.HARMONIC]


def _row(model, x, od: xr.Dataset, peak_periods: int, integrator: str,
         u_bound: float) -> xr.Dataset:
    """One finished row: the orbit diagram's per-point results, with the peak force and
    the views of each point's next ``peak_periods`` periods (a run from its end state,
    element state included, at its step: the trajectory goes on)."""
    keep = ["label", "period", "lyapunov", "impacts_per_period", "dt", "status", "strobe",
            "steps_per_period"] + [v for v in ("label_half_step", "label_changed") if v in od]
    row = od[keep].rename({x: "x"}).drop_vars("x")
    if not peak_periods:
        return row
    peak, vt, vs = point_views(model, x, od, peak_periods, integrator, u_bound)
    row["peak_force"] = ("x", peak, {"units": "N", "long_name": "peak coupler force over "
                                     "the peak periods"})
    row["view_t"] = (("x", "view"), vt, {"units": "s", "long_name": "time after the record"})
    row["view_state"] = (("x", "view", "state"), vs,
                         {"long_name": "state over the peak periods (m, m/s)"})
    return row


def going_on(model, x: str, od: xr.Dataset, i: int, periods: int, **kw) -> xr.Dataset:
    """Point ``i`` of an orbit diagram over ``x`` run on for ``periods`` forcing periods
    from its end state (element state included) at its own step: the trajectory goes on.
    ``kw``: options of :func:`heavyhaul.simulate`."""
    from ..simulation import simulate

    at = model.at(x, float(od[x].values[i]))
    s0 = od["element_state_end"].values[i] if "element_state_end" in od else None
    return simulate(at, t_end=periods * 2 * math.pi / at.omega, dt=float(od["dt"].values[i]),
                    x0=od["state_end"].values[i], s0=s0, throw=False, **kw)


def point_views(model, x: str, od: xr.Dataset, periods: int, integrator: str = "rk4_event",
                u_bound: float = 1.0):
    """Each point of an orbit diagram over ``x`` run on for ``periods`` forcing periods
    from its end state (element state included) at its step: (peak coupler force in N,
    times in s, states) with ``VIEW_SAMPLES`` samples a period; nan where it diverged."""
    nx = od.sizes[x]
    ns = 2 * model.chain.n
    which = _coupler_elements(model)
    n_view = VIEW_SAMPLES * periods + 1
    peak = np.full(nx, np.nan)
    vt = np.full((nx, n_view), np.nan)
    vs = np.full((nx, n_view, ns), np.nan)
    for i in range(nx):
        if od["period"].values[i] in (-1, 0) or not np.isfinite(od["dt"].values[i]):
            continue  # diverged or not computed: nothing to go on from
        nper = int(od["steps_per_period"].values[i])
        run = going_on(model, x, od, i, periods, integrator=integrator, u_bound=u_bound,
                       save_every=max(1, nper // VIEW_SAMPLES))
        ys = np.hstack([run["q"].values, run["qdot"].values])
        peak[i] = _peak_force(model, run["t"].values, ys, which)
        m = min(n_view, len(ys))
        vt[i, :m] = run["t"].values[:m]
        vs[i, :m] = ys[:m]
    return peak, vt, vs


def _peak_force(model, t, ys, which) -> float:
    """The largest |F| of elements ``which`` over the rows ``ys`` (stateless elements:
    a stateful one's force needs its state, which a time history does not carry)."""
    vals = np.abs(model.element_outputs(t, ys)[2][:, which])
    return float(np.nanmax(vals)) if np.isfinite(vals).any() else math.nan


def _blank(row: xr.Dataset) -> xr.Dataset:
    """A row not computed yet, shaped like ``row``."""
    out = row.copy(deep=True)
    for v in out.data_vars:
        a = out[v]
        if a.dtype == object:
            out[v].values[...] = "not computed"
        elif a.dtype.kind == "f":
            out[v].values[...] = np.nan
        else:
            out[v].values[...] = 0
    return out


def _dataset(model, xs, ys, rows, settings, version) -> xr.Dataset:
    done = np.array([r is not None for r in rows])
    if not done.any():
        return xr.Dataset({"row_done": ("y", done)},
                          coords={"x": xs, "y": ys},
                          attrs=dict(complete=0, **_attrs(settings, model, version)))
    first = next(r for r in rows if r is not None)
    full = [r if r is not None else _blank(first) for r in rows]
    ds = xr.concat(full, dim="y", coords="minimal", compat="override",
                   combine_attrs="drop")
    x, y = settings["x"], settings["y"]
    ux, dx = model.param_info(x)
    uy, dy = model.param_info(y)
    ds = ds.assign_coords(x=("x", xs, {"units": ux, "long_name": dx, "parameter": x}),
                          y=("y", ys, {"units": uy, "long_name": dy, "parameter": y}))
    ds["row_done"] = ("y", done)
    ds.attrs.update(complete=int(done.all()), **_attrs(settings, model, version))
    return ds


def _attrs(settings, model, version) -> dict:
    a = {f"map_{k}": (v if isinstance(v, (int, float, str)) else repr(v))
         for k, v in settings.items()}
    return dict(a, x_parameter=settings["x"], y_parameter=settings["y"],
                transient_periods=settings["transient"], record_periods=settings["record"],
                preset=model.name, heavyhaul_version=version, **model.attrs())


def _resume(old: xr.Dataset, xs, ys, settings, rows) -> None:
    """Take the finished rows of a partial map of the same settings."""
    a = old.attrs
    want = {f"map_{k}": (v if isinstance(v, (int, float, str)) else repr(v))
            for k, v in settings.items()}
    differ = [k[4:] for k, v in want.items() if a.get(k) != v]
    if old.sizes.get("x") != len(xs) or old.sizes.get("y") != len(ys) \
            or not np.allclose(old["x"].values, xs) or not np.allclose(old["y"].values, ys):
        differ.insert(0, "the grid")
    if differ:
        raise ParameterError("resume", "must be a partial map of the same grid and settings",
                             ", ".join(differ) + " differ",
                             "start a new file, or give the settings the file was made with")
    keep = [v for v in old.data_vars if v != "row_done"]
    for j, ok in enumerate(old["row_done"].values.astype(bool)):
        if ok:
            rows[j] = old[keep].isel(y=j, drop=True).drop_vars(["x"], errors="ignore")

"""Basins of attraction: which attractor each initial state reaches.

Over a grid of initial states (two chosen coordinates of the state varied, the rest
held at ``x0``), or of one coordinate and the forcing's phase at the start (``y =
"phase"``), every start is integrated like a point of an orbit diagram (the same
kernels, in parallel on the Numba threads or as tasks on a Dask cluster: ``transient``
periods, then ``record`` strobe points, the twin exponent and the label). The starts
are then sorted into attractors by what the record shows:

* periodic (nP): the same n and the same set of strobe points, within ``match`` of
  the state's size (the n points of one start against those of the other, in any
  cyclic order);
* aperiodic (chaotic, quasi-periodic, unresolved): the same label and strobe clouds
  whose means lie within ``match_cloud`` of the clouds' spread;
* diverged: one class of its own.

The result gives each start's attractor, each attractor's label, a representative
strobe point and its share of the grid (its basin's fraction). The grid runs in rows,
each written by ``checkpoint`` when given, so an interrupted run loses only the row in
progress, and ``resume`` takes a partial result's finished rows.

A start at phase ``s`` is the state given at the time ``s / omega`` (the forcing
``Ft sin(omega t + phi)`` then at ``omega t + phi = s + phi``). It runs as the model with
every harmonic element's ``phi`` advanced by ``s`` (by ``s omega_e / omega`` where
elements have other frequencies), strobed at ``phi0 - s``: every start is strobed at the
same forcing phase, so their attractors compare. The phases are rounded to the step
grid (multiples of ``2 pi / steps_per_period``), so that every row steps on the same
time grid; the result's ``y`` holds the rounded values.

Units: those of the state (m, m/s); the phase in rad.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..errors import ParameterError
from ..model import as_model
from ..models import elements as el

PHASE = "phase"  # the y coordinate that is the forcing's phase at the start (rad)


def basins(model, x: str = "q_0", y: str = "qdot_0", *, x_range: tuple[float, float],
           y_range: tuple[float, float], n: tuple[int, int] = (21, 21), x0=None,
           transient: int = 300, record: int = 60, steps_per_period=None, phi0: float = 0.0,
           lyapunov: bool = True, match: float = 1e-4, match_cloud: float = 0.5,
           u_bound: float = 1.0, checkpoint: Callable | None = None, resume=None,
           progress: Callable | None = None, client=None):
    """The attractor reached from each start of a grid of initial states.

    Parameters
    ----------
    model
        a :class:`heavyhaul.Model`, or a preset's Params, name or mapping.
    x, y
        the two state coordinates varied (``q_i``, ``qdot_i``: displacement and velocity
        of mass i, in the preset's state order); the others are held at ``x0``. ``y =
        "phase"``: the forcing's phase at the start instead (rad, each row one phase).
    x_range, y_range, n
        the grid: ``n = (nx, ny)`` values over each range (m, m/s or rad).
    transient, record, steps_per_period, phi0, lyapunov
        as :func:`heavyhaul.orbit_diagram` takes them, for every start.
    match, match_cloud
        the tolerances that say two starts reached the same attractor (see the module).
    checkpoint, resume, progress
        ``checkpoint(ds)`` after every group of rows; ``resume``: a partial result of the
        same grid, whose finished rows are kept; ``progress(done, total)`` in starts.
    client
        a ``distributed.Client``: the starts run as tasks on its cluster, as many rows at
        a time as give each worker four tasks (default: a row at a time on this
        machine's Numba threads).

    Returns
    -------
    xarray.Dataset over (``y``, ``x``): ``attractor`` (index; -1 not computed),
    ``label``, ``lyapunov``; over ``attractor``: ``attractor_label``,
    ``attractor_fraction`` (of the computed starts), ``attractor_strobe`` (a
    representative strobe point) and ``attractor_exponent`` (the mean exponent).

    Examples
    --------
    >>> import heavyhaul as hh
    >>> b = hh.basins("paper", "q_0", "qdot_0", x_range=(-0.05, 0.05),
    ...               y_range=(-0.5, 0.5), n=(5, 5), transient=50, record=20)  # doctest: +SKIP
    >>> b["attractor_label"].values, b["attractor_fraction"].values  # doctest: +SKIP
    (array(['1P'], dtype=object), array([1.]))
    """
    from .. import __version__
    from .orbit import _orbit, _steps_per_period

    model = as_model(model)
    base = model.initial(x0)
    names = ([f"q_{i}" for i in range(model.chain.n)]
             + [f"qdot_{i}" for i in range(model.chain.n)])
    if x == PHASE:
        raise ParameterError("x", "must be a state coordinate: the phase goes up (y), each "
                             "row one start phase", x, f"e.g. x={names[0]!r}, y='phase'")
    for opt, c in (("x", x), ("y", y)):
        if c not in names and not (opt == "y" and c == PHASE):
            more = " or 'phase'" if opt == "y" else ""
            raise ParameterError(opt, f"must name a state coordinate ({', '.join(names)})"
                                 + more, c,
                                 f"e.g. {opt}={names[0 if opt == 'x' else model.chain.n]!r}")
    if x == y:
        raise ParameterError("y", "must differ from x", y, f"e.g. y={names[model.chain.n]!r}")
    nx, ny = (int(v) for v in n)
    if nx < 1 or ny < 1:
        raise ParameterError("n", "must be two integers >= 1", n, "e.g. n=(21, 21)")
    for opt, r in (("x_range", x_range), ("y_range", y_range)):
        if not (len(r) == 2 and all(math.isfinite(v) for v in r) and r[0] <= r[1]):
            raise ParameterError(opt, "must be (A, B) with finite A <= B", r,
                                 f"e.g. {opt}=(-0.05, 0.05)")
    xs = np.linspace(*x_range, nx)
    ys = np.linspace(*y_range, ny)
    if y == PHASE:  # on the step grid, so that every row steps on the same times
        nper = int(_steps_per_period([model], steps_per_period, None, "omega")[0])
        ys = np.round(ys * nper / (2 * math.pi)) * (2 * math.pi / nper)
    ix, iy = names.index(x), (names.index(y) if y != PHASE else None)
    omega = model.omega
    label = np.full((ny, nx), "not computed", dtype=object)
    period = np.zeros((ny, nx), dtype=np.int64)
    lam = np.full((ny, nx), np.nan)
    strobe = np.full((ny, nx, record, len(base)), np.nan)
    rows_done = np.zeros(ny, dtype=bool)
    if resume is not None:
        _resume(resume, xs, ys, x, y, transient, record, label, period, lam, strobe, rows_done)
    kw = dict(transient=transient, record=record, seed="fixed", direction="up",
              integrator="rk4_event", phi0=phi0, x0=None, lyapunov=lyapunov, d0=1e-8,
              tol=1e-6, max_period=32, lyap_tol=0.02, max_impacts_per_period=16,
              u_bound=u_bound)

    def dataset():
        return _dataset(model, xs, ys, x, y, label, period, lam, strobe, rows_done, match,
                        match_cloud, transient, record, phi0, __version__)

    group = 1
    if client is not None and y != PHASE:  # (a phase row runs a model of its own)
        workers = max(1, sum(client.nthreads().values()))
        group = max(1, math.ceil(4 * workers / nx))
    todo = [j for j in range(ny) if not rows_done[j]]
    for g in range(0, len(todo), group):
        rows = todo[g:g + group]
        starts = np.repeat(base[None], nx * len(rows), axis=0)
        starts[:, ix] = np.tile(xs, len(rows))
        if y == PHASE:
            s = float(ys[rows[0]])
            od = _orbit(at_phase(model, s), "omega", np.full(nx, omega), steps_per_period,
                        None, starts=starts, client=client, **{**kw, "phi0": phi0 - s})
        else:
            starts[:, iy] = np.repeat(ys[rows], nx)
            od = _orbit(model, "omega", np.full(len(starts), omega), steps_per_period, None,
                        starts=starts, client=client, **kw)
        label[rows] = od["label"].values.reshape(len(rows), nx)
        period[rows] = od["period"].values.reshape(len(rows), nx)
        lam[rows] = od["lyapunov"].values.reshape(len(rows), nx)
        strobe[rows] = od["strobe"].values.reshape(len(rows), nx, *strobe.shape[2:])
        rows_done[rows] = True
        if checkpoint is not None:
            checkpoint(dataset())
        if progress is not None:
            progress(int(rows_done.sum()) * nx, nx * ny)
    return dataset()


def at_phase(model, s: float):
    """``model`` started at forcing phase ``s`` (rad) later: every harmonic element's
    ``phi`` advanced by ``s omega_e / omega`` (a preset's through its ``phi``)."""
    from dataclasses import replace

    P = model.params
    if P is not None and "phi" in P:
        return model.at("phi", P["phi"] + s)
    omega = model.omega
    elements = tuple(
        replace(e, params=e.params[:2] + (e.params[2] + s * e.params[1] / omega,)
                + e.params[3:]) if e.kind == el.HARMONIC else e
        for e in model.chain.elements)
    return replace(model, chain=replace(model.chain, elements=elements))


def _resume(old, xs, ys, x, y, transient, record, label, period, lam, strobe, rows_done):
    a = old.attrs
    same = (old.sizes.get("x") == len(xs) and old.sizes.get("y") == len(ys)
            and np.allclose(old["x"].values, xs) and np.allclose(old["y"].values, ys)
            and a.get("x_coordinate") == x and a.get("y_coordinate") == y
            and a.get("transient_periods") == transient and a.get("record_periods") == record)
    if not same:
        raise ParameterError("resume", "must be a partial result of the same grid, "
                             "coordinates and periods", a.get("x_coordinate"),
                             "start a new file, or give the same settings")
    done = old["row_done"].values.astype(bool)
    rows_done[:] = done
    label[done] = old["label"].values[done]
    period[done] = old["period"].values[done]
    lam[done] = old["lyapunov"].values[done]
    strobe[done] = old["strobe"].values[done]


def classify(label, period, lam, strobe, done, match, match_cloud):
    """Attractor index per start (-1: not computed) and each attractor's record."""
    ny, nx = label.shape
    idx = np.full((ny, nx), -1, dtype=np.int64)
    found = []  # (label, period, strobe points or cloud mean, spread, members)
    size = np.nanmax(np.abs(strobe[done])) if done.any() else 1.0
    for j in range(ny):
        if not done[j]:
            continue
        for i in range(nx):
            pts = strobe[j, i]
            lb, per = label[j, i], int(period[j, i])
            for k, f in enumerate(found):
                if f["label"] != lb:
                    continue
                if per == -1:  # diverged: one class
                    break
                if per > 0 and _same_cycle(pts[-per:], f["points"], match * size):
                    break
                if per <= 0 and np.linalg.norm(np.nanmean(pts, 0) - f["mean"]) <= \
                        match_cloud * max(f["spread"], 1e-12 * size):
                    break
            else:
                k = len(found)
                found.append(dict(label=lb, period=per, points=pts[-per:] if per > 0 else pts,
                                  mean=np.nanmean(pts, 0),
                                  spread=float(np.linalg.norm(np.nanstd(pts, 0))), members=[]))
            found[k]["members"].append((j, i))
            idx[j, i] = k
    return idx, found


def _same_cycle(a, b, tol):
    """The n strobe points of a and b are one cycle (any starting point)."""
    if len(a) != len(b):
        return False
    for s in range(len(b)):
        if np.abs(a - np.roll(b, s, axis=0)).max() <= tol:
            return True
    return False


def _dataset(model, xs, ys, x, y, label, period, lam, strobe, done, match, match_cloud,
             transient, record, phi0, version):
    import xarray as xr

    idx, found = classify(label, period, lam, strobe, done, match, match_cloud)
    total = max(int((idx >= 0).sum()), 1)
    rep = np.array([f["points"][-1] for f in found]) if found else np.zeros((0, strobe.shape[-1]))
    exps = np.array([np.nanmean([lam[j, i] for j, i in f["members"]]) for f in found])
    ds = xr.Dataset(
        {"attractor": (("y", "x"), idx, {"long_name": "attractor reached (-1: not computed)"}),
         "label": (("y", "x"), label.astype(object)),
         "period": (("y", "x"), period),
         "lyapunov": (("y", "x"), lam, {"units": "1/s"}),
         "strobe": (("y", "x", "k", "state"), strobe,
                    {"long_name": "recorded strobe points of each start"}),
         "row_done": ("y", done),
         "attractor_label": ("attractor_id", np.array([f["label"] for f in found], dtype=object)),
         "attractor_fraction": ("attractor_id", np.array([len(f["members"]) / total
                                                         for f in found], dtype=float),
                                {"long_name": "share of the computed starts"}),
         "attractor_strobe": (("attractor_id", "state"), rep,
                              {"long_name": "a strobe point of the attractor"}),
         "attractor_exponent": ("attractor_id", exps, {"units": "1/s"})},
        coords={"x": ("x", xs, {"long_name": x}), "y": ("y", ys, {"long_name": y}),
                "state": ("state", [f"q_{i}" for i in range(model.chain.n)]
                          + [f"qdot_{i}" for i in range(model.chain.n)])})
    ds.attrs.update(x_coordinate=x, y_coordinate=y, transient_periods=transient,
                    record_periods=record, phi0=phi0, match=match, match_cloud=match_cloud,
                    complete=int(done.all()), preset=model.name, heavyhaul_version=version,
                    **model.attrs())
    return ds

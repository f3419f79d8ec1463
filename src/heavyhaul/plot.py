"""Figures in the paper's style: time history and phase planes (Figs. 8, 13, 14), orbit
diagrams, Poincare maps, impact loops, gear fits.

Every function returns its matplotlib Figure (a notebook shows it inline) and writes it
to ``path`` (PNG) only when one is given. The command line draws with the file-only
Agg backend; from Python the session's backend is used.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib.pyplot as plt

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from .params import describe  # the model in every title


def _finish(fig, path, dpi: int = 130) -> Figure:
    """Write the figure to ``path`` if given (and free pyplot's hold on it); return it."""
    if path is not None:
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
    return fig


def _title(ds: xr.Dataset, t0: float, t1: float) -> str:
    a = ds.attrs
    head = describe(a)
    drive = [f"{k} = {a[f'param_{k}']:.4g} {u}" for k, u in (("omega", "rad/s"), ("Ft", "N"))
             if f"param_{k}" in a and f"{k} =" not in head]
    return (f"{head}\n" + ", ".join(drive + [f"{a.get('integrator')} dt = "
                                             f"{a.get('dt', float('nan')):.3g} s",
                                             f"t = {t0:.4g} .. {t1:.4g} s"]))


WINDOW_PERIODS = 6  # a long run's time history shows its last few forcing periods


def window(ds: xr.Dataset, t_from: float | None = None, t_to: float | None = None,
           periods: int | None = WINDOW_PERIODS) -> tuple[float, float]:
    """The time window a figure shows (s): ``t_from``/``t_to`` where given, else the
    last ``periods`` forcing periods of a run longer than twice that, else all of it."""
    from .errors import ParameterError

    t = ds["t"].values
    lo, hi = float(t[0]), float(t[-1])
    omega = ds.attrs.get("param_omega")
    if t_from is None and periods and omega:
        span = periods * 2 * np.pi / float(omega)
        if hi - lo > 2 * span and (t_to is None or t_to - lo > 2 * span):
            t_from = (hi if t_to is None else t_to) - span
    a = lo if t_from is None else max(float(t_from), lo)
    b = hi if t_to is None else min(float(t_to), hi)
    if not b > a:
        raise ParameterError("t_from", f"must leave a window, with t_to, inside the run's "
                             f"t = {lo:.6g} .. {hi:.6g} s", (t_from, t_to),
                             f"e.g. t_from={max(lo, hi - 2 * (hi - lo) / 3):.3g}")
    return a, b


def _limits(ax, ds, names, scale, t_from):
    """Fit the y-axis to the motion after ``t_from`` so the start transient does not flatten it."""
    late = ds.sel(t=slice(t_from, None))
    lo = min(float(late[k].min()) for k in names) * scale
    hi = max(float(late[k].max()) for k in names) * scale
    pad = 0.15 * (hi - lo or 1.0)
    ax.set_ylim(lo - pad, hi + pad)


def time_history(ds: xr.Dataset, path: str | Path | None = None, t_from: float | None = None,
                 t_to: float | None = None) -> Figure:
    """X1, X2 and Y (mm); the forces (kN); the car acceleration (m/s^2), against time (s).

    ``t_from``, ``t_to`` (s) choose the window; by default a run longer than 12
    forcing periods shows its last 6 (a 50-period run in one panel is a grey band),
    a shorter one all of it. The axes are scaled to the motion after the first tenth
    of the window: the paper's initial state starts 90 mm deep in the contact, and its
    first milliseconds would otherwise flatten everything else (they run off-scale).

    >>> fig = time_history(hh.simulate("paper", t_end=20.0), t_from=15)  # doctest: +SKIP
    """
    t0, t1 = window(ds, t_from, t_to)
    full = ds
    ds = ds.sel(t=slice(t0, t1))
    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True, constrained_layout=True)
    t = ds["t"]
    t_from = float(t[0] + 0.1 * (t[-1] - t[0]))
    for k in ("X1", "X2", "Y"):
        ax[0].plot(t, ds[k] * 1e3, lw=0.8, label=k)
    d = ds.attrs.get("param_d")
    if d is not None:
        for s in (1, -1):
            ax[0].axhline(s * d * 1e3, color="0.6", ls=":", lw=0.8)
    ax[0].set_ylabel("displacement (mm)")
    ax[0].legend(loc="upper right", ncol=3)
    for k in ("F_eq", "F_DGL", "F_DGR", "F_p"):
        ax[1].plot(t, ds[k] / 1e3, lw=0.8, label=k)
    ax[1].set_ylabel("force (kN)")
    ax[1].legend(loc="upper right", ncol=4)
    _limits(ax[0], ds, ("X1", "X2", "Y"), 1e3, t_from)
    _limits(ax[1], ds, ("F_eq", "F_DGL", "F_DGR", "F_p"), 1e-3, t_from)
    _limits(ax[2], ds, ("a_car",), 1.0, t_from)
    ax[2].plot(t, ds["a_car"], lw=0.8, color="C3")
    ax[2].set_ylabel("a_car (m/s$^2$)")
    ax[2].set_xlabel("t (s)")
    ax[2].set_xlim(t0, t1)
    fig.suptitle(_title(full, t0, t1), fontsize=10)
    return _finish(fig, path, 120)


def phase_planes(ds: xr.Dataset, path: str | Path | None = None,
                 t_from: float | None = None, t_to: float | None = None) -> Figure:
    """Phase planes Y-Ydot (with the slack band) and X1-V1 (mm, m/s) for
    ``t_from <= t <= t_to`` (s).

    ``t_from`` defaults to the middle of the run, so that the start transient
    (the paper's x0 sits 90 mm deep in the contact) does not swamp the attractor.

    >>> fig = phase_planes(run, t_from=15.0)      # doctest: +SKIP
    """
    t = ds["t"].values
    if t_from is None:
        t_from = t[0] + 0.5 * ((t[-1] if t_to is None else t_to) - t[0])
    t_from, t_to = window(ds, t_from, t_to, periods=None)
    full = ds
    ds = ds.sel(t=slice(t_from, t_to))
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.8), constrained_layout=True)
    ax[0].plot(ds["Y"] * 1e3, ds["Ydot"], lw=0.5)
    d = ds.attrs.get("param_d")
    if d is not None:
        ax[0].axvspan(-d * 1e3, d * 1e3, color="0.9", zorder=0, label="free slack |Y| < d")
        ax[0].legend(loc="upper left")
    ax[0].set_xlabel("Y (mm)")
    ax[0].set_ylabel("dY/dt (m/s)")
    ax[1].plot(ds["X1"] * 1e3, ds["V1"], lw=0.5, color="C1")
    ax[1].set_xlabel("X1 (mm)")
    ax[1].set_ylabel("V1 (m/s)")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(_title(full, t_from, t_to), fontsize=10)
    return _finish(fig, path, 120)


_LABEL_COLOURS = {"quasi-periodic": "#7fb3d5", "chaotic": "#e74c3c", "diverged": "#2c2c2c",
                  "unresolved": "#bbbbbb", "aperiodic": "#f5b041", "not computed": "#ffffff"}


def _shown(var) -> tuple[np.ndarray, str]:
    """A variable's values and unit as figures show them: displacements in mm (as in
    the time histories and phase planes), everything else in its SI unit."""
    unit = var.attrs.get("units", "")
    if unit == "m":
        return var.values * 1e3, "mm"
    return var.values, unit


def _periods(labels) -> list[str]:
    return sorted({lb for lb in labels if lb.endswith("P")}, key=lambda s: int(s[:-1]))


def _label_colour(label: str, periods: list[str]):
    if label in _LABEL_COLOURS:
        return _LABEL_COLOURS[label]
    cmap = plt.get_cmap("Greens")
    i = periods.index(label)
    return cmap(0.35 + 0.6 * i / max(1, len(periods) - 1))


def orbit(ds: xr.Dataset, path: str | Path | None = None, coord: str = "X1",
          section: str = "strobe") -> Figure:
    """Orbit diagram: section points of ``coord`` against the swept parameter (paper Figs. 6, 10),
    with the motion's label as a colour band and the largest Lyapunov exponent beneath.

    >>> fig = orbit(hh.orbit_diagram("paper", "omega", [4, 5, 6]))   # doctest: +SKIP
    """
    import numpy as np
    from matplotlib.patches import Patch

    param = ds.attrs["swept"]
    x = ds[param].values
    if section == "impact":
        _require_impacts(ds)
    var = ds[f"{section}_{coord}"]
    values, unit = _shown(var)
    pts = values.reshape(len(x), -1)
    xs = np.repeat(x, pts.shape[1])
    fig, ax = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True, constrained_layout=True,
                           gridspec_kw=dict(height_ratios=[5, 0.5, 2]))
    # dots that stay visible at a few values and do not blot at thousands
    ms = float(np.clip(40.0 / np.sqrt(max(len(x), 1)), 1.2, 4.0))
    ax[0].plot(xs, pts.ravel(), ".", color="k", markersize=ms, alpha=0.5 if ms < 2 else 0.8)
    ax[0].set_ylabel(f"{coord} at {section} section ({unit})")
    labels = [str(v) for v in ds["label"].values]
    periods = _periods(labels)
    edges = np.r_[x[0], 0.5 * (x[1:] + x[:-1]), x[-1]] if len(x) > 1 else np.r_[x[0] - .5, x[0] + .5]
    for j, lb in enumerate(labels):
        ax[1].axvspan(edges[j], edges[j + 1], color=_label_colour(lb, periods), lw=0)
    changed = ds["label_changed"].values.astype(bool) if "label_changed" in ds else None
    if changed is not None:  # labels that do not survive halving the step
        for j in np.nonzero(changed)[0]:
            ax[1].axvspan(edges[j], edges[j + 1], facecolor="none", edgecolor="k", hatch="////",
                          lw=0)
    ax[1].set_yticks([])
    ax[1].set_ylabel("motion", rotation=0, ha="right", va="center")
    seen = list(dict.fromkeys(periods + [lb for lb in labels if not lb.endswith("P")]))
    handles = [Patch(facecolor=_label_colour(lb, periods), edgecolor="0.45", lw=0.6, label=lb)
               for lb in seen]  # an edge, so that the white of "not computed" shows
    if changed is not None and changed.any():
        handles.append(Patch(facecolor="none", edgecolor="k", hatch="////",
                             label="changes at dt/2"))
    ax[1].legend(handles=handles,
                 loc="upper center", bbox_to_anchor=(0.5, -0.4), ncol=min(8, len(seen)),
                 fontsize=8, frameon=False)
    lam = ds["lyapunov"].values
    ax[2].plot(x, lam, ".-", lw=0.7, ms=2)
    if "lyapunov_is_bound" in ds:
        bound = ds["lyapunov_is_bound"].values.astype(bool)
        if bound.any():
            ax[2].plot(x[bound], lam[bound], "v", mfc="none", color="C0", ms=5,
                       label="upper bound (twin merged to rounding)")
            ax[2].legend(fontsize=8, loc="lower right")
    ax[2].axhline(0, color="0.5", lw=0.7)
    ax[2].set_ylabel("largest Lyapunov\nexponent (1/s)")
    unit = ds[param].attrs.get("units", "")
    ax[2].set_xlabel(f"{param} ({unit})" if unit else param)
    a = ds.attrs
    fig.suptitle(f"orbit diagram over {param}: {describe(a, (param,))}\n{a['integrator']}, "
                 f"{a['transient_periods']} + {a['record_periods']} forcing periods, "
                 f"seed {a['seed']} ({a['direction']})", fontsize=10)
    return _finish(fig, path, 130)


def _min_span(ax, x, y):
    """Keep a fixed point a point: no offset notation, at least 2 % of the value as span."""
    import numpy as np

    ax.ticklabel_format(useOffset=False)
    for v, setter in ((x, ax.set_xlim), (y, ax.set_ylim)):
        v = v[np.isfinite(v)]
        if v.size == 0:
            continue
        lo, hi = v.min(), v.max()
        half = max(0.5 * (hi - lo) * 1.1, 0.01 * max(abs(lo), abs(hi)), 1e-12)
        mid = 0.5 * (lo + hi)
        setter(mid - half, mid + half)


def _require_impacts(ds):
    import numpy as np

    from .errors import ParameterError

    if not np.isfinite(ds["impact_t"].values).any():
        raise ParameterError("section", "impact needs contact entries (Y = +-d crossed), and "
                             "this record has none", "0 crossings",
                             "use section='strobe', or a larger Ft or smaller d")


def poincare(ds: xr.Dataset, path: str | Path | None = None, j: int = 0,
             section: str = "both") -> Figure:
    """Poincare maps of point ``j`` of an orbit-diagram result (paper Figs. 7, 9, 11):
    the stroboscopic section in (X1, V1) and/or the impact section in (phase, Ydot)
    (``section`` = ``both``, ``strobe`` or ``impact``).

    >>> fig = poincare(hh.poincare("paper"))      # doctest: +SKIP
    """
    param = ds.attrs["swept"]
    pt = ds.isel({param: j})
    if section == "impact":
        _require_impacts(pt)
    if section != "both":
        return _one_section(pt, param, path, section)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
    _strobe_panel(ax[0], pt)
    _impact_panel(ax[1], pt)
    _poincare_title(fig, pt, param)
    return _finish(fig, path, 130)


def _one_section(pt, param, path, section):
    fig, ax = plt.subplots(1, 1, figsize=(6.5, 4.6), constrained_layout=True)
    (_strobe_panel if section == "strobe" else _impact_panel)(ax, pt)
    _poincare_title(fig, pt, param)
    return _finish(fig, path, 130)


def _strobe_panel(ax, pt):
    ax.plot(pt["strobe_X1"] * 1e3, pt["strobe_V1"], "o", ms=3)  # mm, as every figure
    ax.set_xlabel("X1 (mm)")
    ax.set_ylabel("V1 (m/s)")
    ax.set_title("stroboscopic section (once per forcing period)", fontsize=10)
    _min_span(ax, pt["strobe_X1"].values * 1e3, pt["strobe_V1"].values)
    ax.grid(alpha=0.3)


def _impact_panel(ax, pt):
    import numpy as np

    side = pt["impact_side"].values
    for s, name, c in ((1, "buff  Y = d, dY/dt > 0", "C0"), (-1, "draft Y = -d, dY/dt < 0", "C3")):
        hit = side == s
        ax.plot(pt["impact_phase"].values[hit], pt["impact_Ydot"].values[hit], "o", ms=3,
                color=c, label=name)
    if not np.isfinite(pt["impact_t"].values).any():
        ax.text(0.5, 0.5, "never crossed: no contact entries", transform=ax.transAxes,
                ha="center", color="0.4")
    ax.set_xlim(0, 2 * np.pi)
    ax.set_xlabel("forcing phase tau = omega t mod 2 pi (rad)")
    ax.set_ylabel("dY/dt at impact (m/s)")
    ax.set_title("impact section (paper Eq. 10)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)


def _poincare_title(fig, pt, param):
    unit = pt[param].attrs.get("units", "")
    fig.suptitle(f"{describe(pt.attrs, (param,))}\n{param} = {float(pt[param]):.6g} {unit}: "
                 f"{str(pt['label'].values)}, lambda = {float(pt['lyapunov']):.3g} 1/s, "
                 f"{float(pt['impacts_per_period']):.3g} impacts per period", fontsize=10)


def orbit_stack(dss, path: str | Path | None = None, *, param2: str | None = None,
                coord: str = "X1", section: str = "strobe") -> Figure:
    """'3-D' diagram (paper Figs. 15, 19): orbit diagrams over one parameter stacked
    along a second one, with each diagram's motion labels as a band of colour along
    the floor (the colours of :func:`orbit`); displacements in mm.

    ``dss``: the stacked Dataset of :func:`heavyhaul.orbit_stack` (or its list of
    diagrams); ``param2``: the stacking parameter (read from the Dataset if omitted).

    >>> stacked, _ = hh.orbit_stack("paper", "omega", [4, 5], "Ft", [4e5, 5e5])  # doctest: +SKIP
    >>> fig = orbit_stack(stacked, "stack.png")                                  # doctest: +SKIP
    """
    from matplotlib.patches import Patch
    from matplotlib.ticker import EngFormatter

    if isinstance(dss, xr.Dataset):
        param2 = param2 or dss.attrs["stacked_over"]
        unit2 = dss[param2].attrs.get("units", "")
        dss = [dss.isel({param2: i}).assign_attrs({f"stack_{param2}": float(v)})
               for i, v in enumerate(dss[param2].values)]
    else:
        unit2 = ""
    param = dss[0].attrs["swept"]
    unit = dss[0][param].attrs.get("units", "")
    labels = [str(lb) for ds in dss for lb in ds["label"].values]
    periods = _periods(labels)
    fig = plt.figure(figsize=(10.5, 7.5), constrained_layout=True)
    ax = fig.add_subplot(projection="3d")
    zmin = np.inf
    for ds in dss:
        zmin = min(zmin, np.nanmin(_shown(ds[f"{section}_{coord}"])[0], initial=np.inf))
    for ds in dss:
        x = ds[param].values
        v2 = ds.attrs[f"stack_{param2}"]
        values, zunit = _shown(ds[f"{section}_{coord}"])
        pts = values.reshape(len(x), -1)
        lab = [str(lb) for lb in ds["label"].values]
        colour = [_label_colour(lb, periods) for lb in lab]
        xs = np.repeat(x, pts.shape[1])
        ok = np.isfinite(pts.ravel())
        ax.scatter(xs[ok], np.full(ok.sum(), v2), pts.ravel()[ok], s=2, c="k", alpha=0.7,
                   depthshade=False, lw=0)
        floor = zmin if np.isfinite(zmin) else 0.0
        for j in range(len(x)):  # the label band on the floor
            lo = x[j] - (x[1] - x[0]) / 2 if len(x) > 1 else x[j] - 0.5
            hi = x[j] + (x[1] - x[0]) / 2 if len(x) > 1 else x[j] + 0.5
            ax.plot([lo, hi], [v2, v2], [floor, floor], color=colour[j], lw=4,
                    solid_capstyle="butt")
    ax.set_xlabel(f"{param} ({unit})" if unit else param)
    ax.set_ylabel(f"{param2} ({unit2})" if unit2 else param2)
    ax.yaxis.set_major_formatter(EngFormatter(unit="", places=0, sep=""))
    ax.set_zlabel(f"{coord} at {section} section ({zunit})")
    seen = list(dict.fromkeys(periods + [lb for lb in labels if not lb.endswith("P")]))
    ax.legend(handles=[Patch(facecolor=_label_colour(lb, periods), edgecolor="0.45", lw=0.6,
                             label=lb) for lb in seen], loc="upper left", fontsize=8,
              ncol=min(4, len(seen)), title="motion", title_fontsize=8)
    a = dss[0].attrs
    fig.suptitle(f"orbit diagrams over {param}, stacked over {param2}: "
                 f"{describe(a, (param, param2))}\n{a['integrator']}, "
                 f"{a['transient_periods']} + {a['record_periods']} forcing periods", fontsize=10)
    return _finish(fig, path, 130)


def impact_loops(ds: xr.Dataset, path: str | Path | None = None) -> Figure:
    """Force-displacement loops of an impact test, one per speed (paper Fig. 5).

    >>> fig = impact_loops(hh.impact_test("paper", [3, 5, 7, 9]))   # doctest: +SKIP
    """
    fig, ax = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True,
                           gridspec_kw={"width_ratios": [3, 2]})
    travel = ds.attrs.get("param_buffer.travel")
    for i in np.argsort(ds["v0"].values)[::-1]:  # the fastest first, the slower loops on top
        ax[0].plot(ds["x"][i] * 1e3, ds["F"][i] / 1e6, lw=1.2, color=f"C{i}",
                   label=f"{ds['v0'].values[i]:g} km/h")
    if travel is not None and ds.attrs.get("param_gear_model") != "eq8":
        ax[0].axvline(travel * 1e3, color="0.5", ls=":", lw=1, label="rated travel")
    ax[0].set_xlabel("gear travel (mm)")
    ax[0].set_ylabel("gear force (MN)")
    ax[0].legend(loc="upper left")
    ax[0].grid(alpha=0.3)
    v = ds["v0"].values
    ax[1].bar(v - 0.3, ds["energy_in"] / 1e3, width=0.6, label="energy in", color="0.75")
    ax[1].bar(v + 0.3, ds["absorbed"] / 1e3, width=0.6, label="absorbed", color="C3")
    for x, r in zip(v, ds["ratio"].values):
        ax[1].annotate(f"{100 * r:.0f} %", (x + 0.3, 0), xytext=(0, 3),
                       textcoords="offset points", ha="center", fontsize=8, color="w")
    ax[1].set_xlabel("impact speed (km/h)")
    ax[1].set_ylabel("energy (kJ)")
    ax[1].set_xticks(v)
    ax[1].legend(loc="upper left")
    a = ds.attrs
    fig.suptitle(f"impact test: {describe(a)}\n"
                 f"wagon {a.get('param_Mv', float('nan')) / 1e3:.0f} t into "
                 f"{'a rigid barrier' if a.get('target') == 'barrier' else 'a standing wagon of %.0f t' % (a.get('target_mass', 0) / 1e3)}",
                 fontsize=10)
    return _finish(fig, path, 120)


def gear_fit(fit, path: str | Path | None = None) -> Figure:
    """A fitted gear model against its record: loops, and residuals along the stroke.

    >>> fig = gear_fit(hh.fit_gear("examples/gear_mt2_synthetic.csv"))   # doctest: +SKIP
    """
    rec = fit.record
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True, constrained_layout=True,
                           gridspec_kw={"height_ratios": [3, 1]})
    ax[0].plot(rec.x * 1e3, rec.F / 1e6, ".", ms=2, color="0.55", label="record")
    ax[0].plot(rec.x * 1e3, fit.predicted / 1e6, lw=1.2, color="C3", label=f"{fit.model} fit")
    ax[0].set_ylabel("gear force (MN)")
    ax[0].legend(loc="upper left")
    ax[0].grid(alpha=0.3)
    ax[1].plot(rec.x * 1e3, fit.residuals / 1e3, ".", ms=2, color="C0")
    ax[1].axhline(0, color="0.3", lw=0.8)
    ax[1].set_ylabel("fit - record (kN)")
    ax[1].set_xlabel("gear travel (mm)")
    f = fit.figures
    fig.suptitle(f"{fit.model} fit to {Path(rec.path).name}: rms {fit.rms / 1e3:.3g} kN, "
                 f"capacity {f['capacity_J'][0] / 1e3:.4g} ± {f['capacity_J'][1] / 1e3:.1g} kJ, "
                 f"absorption {100 * f['absorption_ratio'][0]:.4g} ± "
                 f"{100 * f['absorption_ratio'][1]:.1g} %", fontsize=10)
    return _finish(fig, path, 120)


def periodic_orbit(ds: xr.Dataset, path: str | Path | None = None) -> Figure:
    """A periodic orbit found by shooting: its phase plane (the coupler's relative motion
    for a preset, else the first mass) with the strobe points, and its Floquet
    multipliers against the unit circle."""
    if "Y" in ds:
        x, v = "Y", "Ydot"
    else:
        x = next(n for n in ds.data_vars if n.startswith("x_"))
        v = "v_" + x[2:]
    fig, (ax, am) = plt.subplots(1, 2, figsize=(10, 4.4), gridspec_kw={"width_ratios": [1.6, 1]})
    ax.plot(ds[x], ds[v], lw=1.0, color="C0")
    ax.plot(ds[f"strobe_{x}"], ds[f"strobe_{v}"], "o", color="C3", ms=6,
            label=f"strobe points (phase {ds.attrs['phi0']:.3g} rad)")
    ax.set_xlabel(f"{x} ({ds[x].attrs.get('units', '')})")
    ax.set_ylabel(f"{v} ({ds[v].attrs.get('units', '')})")
    ax.legend(loc="best", fontsize=8)
    th = np.linspace(0, 2 * np.pi, 400)
    am.plot(np.cos(th), np.sin(th), color="0.6", lw=0.8)
    mu_re, mu_im = ds["multiplier_re"].values, ds["multiplier_im"].values
    big = np.hypot(mu_re, mu_im) > 1.0
    am.plot(mu_re[~big], mu_im[~big], "o", color="C0", label="|mu| < 1")
    am.plot(mu_re[big], mu_im[big], "s", color="C3", label="|mu| > 1")
    r = max(1.2, 1.1 * float(np.hypot(mu_re, mu_im).max()))
    am.set_xlim(-r, r)
    am.set_ylim(-r, r)
    am.set_aspect("equal")
    am.axhline(0, color="0.85", lw=0.6)
    am.axvline(0, color="0.85", lw=0.6)
    am.set_xlabel("Re mu")
    am.set_ylabel("Im mu")
    am.legend(loc="lower left", fontsize=8)
    a = ds.attrs
    am.set_title(f"Floquet multipliers: {a['stability']}", fontsize=9)
    fig.suptitle(f"{describe(a)}\n{a['minimal_period']}P orbit at omega = {a['omega']:.6g} "
                 f"rad/s, max |mu| = {float(ds['multiplier_abs'][0]):.4g}, "
                 f"exponent {a['floquet_exponent']:.4g} 1/s", fontsize=9)
    fig.tight_layout()
    return _finish(fig, path)


SPECIAL_MARKERS = {"period-doubling": ("v", "C3"), "fold": ("s", "C2"), "branch-point": ("D", "C2"),
                   "neimark-sacker": ("*", "C4"), "grazing": ("x", "C1")}


def branch(br: xr.Dataset, path: str | Path | None = None, coord: str | None = None,
           diagram: xr.Dataset | None = None, lims: tuple[float, float] | None = None) -> Figure:
    """A continued branch of periodic orbits: the strobe points of ``coord`` against the
    parameter, solid where stable and dashed where unstable, its bifurcations marked,
    over the brute-force orbit diagram of the same settings (grey dots) if given; the
    largest |multiplier| beneath. ``lims``: the parameter axis (the y axis fits what
    lies inside it).

    >>> fig = branch(hh.continue_orbit("paper", "omega", 5.6, 5.0))   # doctest: +SKIP
    """
    param = br.attrs["param"]
    if coord is None:
        coord = "Y" if "strobe_Y" in br else next(v[7:] for v in br.data_vars
                                                  if v.startswith("strobe_x_"))
    var = br[f"strobe_{coord}"]
    vals, unit = _shown(var)
    fig, (ax, am) = plt.subplots(2, 1, figsize=(10, 7), sharex=True, constrained_layout=True,
                                 gridspec_kw=dict(height_ratios=[3, 1.3]))
    if diagram is not None:
        dv, _ = _shown(diagram[f"strobe_{coord}"])
        x = diagram[diagram.attrs["swept"]].values
        pts = dv.reshape(len(x), -1)
        ax.plot(np.repeat(x, pts.shape[1]), pts.ravel(), ".", color="0.6", ms=2.5,
                label="orbit diagram (simulation)", zorder=1)
    p = br["param"].values
    stable = br["stable"].values.astype(bool)
    bid = br["branch"].values
    mu = br["multiplier_abs"].values[:, 0]
    cut = np.flatnonzero((np.diff(bid) != 0) | (np.diff(stable.astype(int)) != 0)) + 1
    drawn = set()
    for seg in np.split(np.arange(len(p)), cut):
        if seg.size == 0:
            continue
        # join a segment to the next point of its own branch, so no gap shows at a change
        if seg[-1] + 1 < len(p) and bid[seg[-1] + 1] == bid[seg[0]]:
            seg = np.r_[seg, seg[-1] + 1]
        st = bool(stable[seg[0]])
        n = int(br["period"].values[seg[0]])
        style = "-" if st else "--"
        one = dict(marker="o", ms=3.5) if seg.size == 1 else {}  # a point: no line to draw
        lab = f"{n}P {'stable' if st else 'unstable'}"
        for k in range(n):
            ax.plot(p[seg], vals[seg, k], style, color=f"C{(n.bit_length() - 1) % 10}", lw=1.4,
                    label=lab if (lab not in drawn and k == 0) else None, zorder=3, **one)
        drawn.add(lab)
        am.plot(p[seg], mu[seg], style, color=f"C{(n.bit_length() - 1) % 10}", lw=1.2, **one)
    after = br["special_point"].values if "special_point" in br else [None] * br.sizes["special"]
    for kind, ps, i in zip(br["special_kind"].values, br["special_param"].values, after):
        m, c = SPECIAL_MARKERS.get(str(kind), ("o", "k"))
        # on the pass of the branch it was located on (a branch that turns back meets the
        # same parameter value more than once); files without special_point: the nearest
        j = int(i) if i is not None else int(np.argmin(np.abs(p - ps)))
        ax.plot([ps] * int(np.isfinite(vals[j]).sum()), vals[j][np.isfinite(vals[j])], m,
                color=c, ms=8, mfc="none", mew=1.5,
                label=str(kind) if str(kind) not in drawn else None, zorder=4)
        am.axvline(ps, color=c, lw=0.7, ls=":")
        drawn.add(str(kind))
    ax.set_ylabel(f"{coord} at the strobe phase ({unit})")
    if lims is not None:
        am.set_xlim(*lims)
        shown = [vals[(p >= lims[0]) & (p <= lims[1])].ravel()]
        if diagram is not None:
            inside = (x >= lims[0]) & (x <= lims[1])
            shown.append(pts[inside].ravel())
        y = np.concatenate(shown)
        y = y[np.isfinite(y)]
        if y.size:
            pad = 0.05 * (y.max() - y.min()) or 0.05 * abs(y.max()) or 1.0
            ax.set_ylim(y.min() - pad, y.max() + pad)
    ax.legend(fontsize=8, loc="best")
    am.axhline(1.0, color="0.5", lw=0.7)
    am.set_yscale("log")
    am.set_ylabel("largest |multiplier|")
    u = br["param"].attrs.get("units", "")
    am.set_xlabel(f"{param} ({u})" if u else param)
    fig.suptitle(f"periodic orbits continued in {param}: {describe(br.attrs, (param,))}\n"
                 f"{br.attrs['steps_per_period']} RK4 steps per period; "
                 f"{br.attrs['stopped']}", fontsize=9)
    return _finish(fig, path, 130)


def basins(ds: xr.Dataset, path: str | Path | None = None) -> Figure:
    """Basins of attraction: the attractor each start reaches, coloured, with each
    attractor's label, share and a strobe point of it marked.

    >>> fig = basins(hh.basins("paper", x_range=(-0.05, 0.05), y_range=(-1, 1)))  # doctest: +SKIP
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    idx = ds["attractor"].values
    na = ds.sizes["attractor_id"]
    colours = [plt.get_cmap("tab10")(k % 10) for k in range(max(na, 1))]
    cmap = ListedColormap(["white"] + colours)
    fig, ax = plt.subplots(figsize=(9, 6), constrained_layout=True)
    xs, ys = ds["x"].values, ds["y"].values
    ax.pcolormesh(xs, ys, idx + 1, cmap=cmap,
                  norm=BoundaryNorm(np.arange(-0.5, na + 1.5), na + 1), shading="nearest")
    names = list(ds["state"].values)
    phase = ds.attrs["y_coordinate"] == "phase"  # a start phase up: the strobe's is phi0
    ix = names.index(ds.attrs["x_coordinate"])
    iy = None if phase else names.index(ds.attrs["y_coordinate"])

    def span(v):  # the cells' extent (shading "nearest": half a cell beyond the ends)
        h = 0.5 * (v[-1] - v[0]) / max(len(v) - 1, 1)
        return v[0] - h, v[-1] + h

    (x0, x1), (y0, y1) = span(xs), span(ys)
    handles = []
    for k in range(na):
        sp = ds["attractor_strobe"].values[k]
        sx, sy = sp[ix], (ds.attrs["phi0"] % (2 * np.pi) if phase else sp[iy])
        label = (f"{ds['attractor_label'].values[k]} "
                 f"({100 * ds['attractor_fraction'].values[k]:.1f} %)")
        if x0 <= sx <= x1 and y0 <= sy <= y1:
            ax.plot(sx, sy, "*", color="k", ms=11, mfc=colours[k], mew=0.8)
        else:  # the axes stay on the grid; the point is named instead
            label += f"\nstrobe point off the grid:\n({sx:.4g}, {sy:.4g})"
        handles.append(Patch(facecolor=colours[k], edgecolor="0.4", label=label))
    if (idx < 0).any():
        handles.append(Patch(facecolor="white", edgecolor="0.4", label="not computed"))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
              framealpha=0.9, title="attractor (share of the starts)", title_fontsize=8)
    def unit(c):
        return " (m)" if c.startswith("q_") else (" (m/s)" if c.startswith("qdot_") else " (rad)")

    ax.set_xlabel(ds.attrs["x_coordinate"] + unit(ds.attrs["x_coordinate"]))
    ax.set_ylabel(("forcing phase at the start" if phase else ds.attrs["y_coordinate"])
                  + unit(ds.attrs["y_coordinate"]))
    a = ds.attrs
    ax.set_title(textwrap.fill(f"basins of attraction: {describe(a)}", 80)
                 + f"\n{a['transient_periods']} + {a['record_periods']} forcing periods per "
                 "start; stars: a strobe point of each attractor", fontsize=9)
    return _finish(fig, path, 130)


REGIME_FIELDS = {"label": "motion", "lyapunov": "largest Lyapunov exponent (1/s)",
                 "impacts_per_period": "contact entries per period",
                 "peak_force": "peak coupler force (MN)"}


def regime_map(ds: xr.Dataset, path: str | Path | None = None, field: str = "label",
               marks=None) -> Figure:
    """A regime map: the motion's label over two parameters as coloured cells with a
    legend (hatched: the label changes at half the step), or one of ``REGIME_FIELDS``
    as a colour scale. ``marks``: ``[(x, y, text), ...]`` points drawn on top (e.g.
    doublings located by continuation).

    >>> fig = regime_map(hh.regime_map("paper", "omega", [4, 5], "Ft", [4e5, 5e5]))  # doctest: +SKIP
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    if field not in REGIME_FIELDS:
        from .errors import ParameterError
        raise ParameterError("field", f"must be one of {', '.join(REGIME_FIELDS)}", field,
                             "e.g. field='label'")
    xs, ys = ds["x"].values, ds["y"].values
    fig, ax = plt.subplots(figsize=(9, 5.5), constrained_layout=True)
    if field == "label":
        labels = [str(v) for v in ds["label"].values.ravel()]
        periods = _periods(labels)
        seen = list(dict.fromkeys(periods + [lb for lb in _LABEL_COLOURS if lb in labels]))
        code = np.array([seen.index(lb) for lb in labels]).reshape(ds["label"].shape)
        cmap = ListedColormap([_label_colour(lb, periods) for lb in seen])
        ax.pcolormesh(xs, ys, code, cmap=cmap, shading="nearest",
                      norm=BoundaryNorm(np.arange(-0.5, len(seen) + 0.5), len(seen)))
        handles = [Patch(facecolor=_label_colour(lb, periods), edgecolor="0.45", lw=0.6,
                         label=f"{lb} ({100 * labels.count(lb) / len(labels):.0f} %)")
                   for lb in seen]
        if "label_changed" in ds and ds["label_changed"].values.astype(bool).any():
            from matplotlib.patches import Rectangle

            ex, ey = _cell_edges(xs, ys)
            for j, i in zip(*np.nonzero(ds["label_changed"].values.astype(bool))):
                ax.add_patch(Rectangle((ex[i], ey[j]), ex[i + 1] - ex[i], ey[j + 1] - ey[j],
                                       fill=False, hatch="////", edgecolor="k", lw=0))
            handles.append(Patch(facecolor="none", edgecolor="k", hatch="////",
                                 label="changes at dt/2"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
                  title="motion (share)", title_fontsize=8)
    else:
        v = ds[field].values * (1e-6 if field == "peak_force" else 1.0)
        kw = {}
        if field == "lyapunov":
            lim = float(np.nanmax(np.abs(v))) if np.isfinite(v).any() else 1.0
            kw = dict(cmap="RdBu_r", vmin=-lim, vmax=lim)
        m = ax.pcolormesh(xs, ys, v, shading="nearest", **kw)
        fig.colorbar(m, ax=ax, label=REGIME_FIELDS[field])
    for mx, my, text in marks or ():
        ax.plot(mx, my, "o", mfc="white", mec="k", ms=6)
        if text:
            ax.annotate(text, (mx, my), textcoords="offset points", xytext=(6, 4), fontsize=8,
                        bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.6", alpha=0.9))
    for axis, c, setter in (("x", ds["x"], ax.set_xlabel), ("y", ds["y"], ax.set_ylabel)):
        unit = c.attrs.get("units", "")
        name = c.attrs.get("parameter", axis)
        setter(f"{name} ({unit})" if unit else name)
    a = ds.attrs
    ax.set_title(textwrap.fill(f"regime map: {describe(a, (a['x_parameter'], a['y_parameter']))}",
                               90) + f"\n{a.get('map_integrator', 'rk4_event')}, "
                 f"{a['transient_periods']} + {a['record_periods']} forcing periods per point, "
                 "every point from x0", fontsize=9)
    return _finish(fig, path, 130)


def _cell_edges(xs, ys):
    """The cells' edges along x and y (shading "nearest": halfway between values)."""
    def edges(v):
        if len(v) == 1:
            return np.array([v[0] - 0.5, v[0] + 0.5])
        mid = 0.5 * (v[1:] + v[:-1])
        return np.r_[2 * v[0] - mid[0], mid, 2 * v[-1] - mid[-1]]
    return edges(np.asarray(xs, float)), edges(np.asarray(ys, float))

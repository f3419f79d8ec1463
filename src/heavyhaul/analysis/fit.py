"""Fit a draft-gear model to a measured force-displacement record.

The record is a path: stroke ``x`` (m) and force ``F`` (N) in the order they
were measured, with optionally the velocity ``v`` (m/s) or a ``branch`` column
(``load``/``unload``, or 1/0). The model is driven along the same path through
the compiled gear element the simulator uses, so what is fitted is what runs:

``eq8``
    Eq. 8 with the sharp switch: the loading branch while the stroke grows
    (``x v >= 0``), the unloading branch while it shrinks.
``envelope``
    The envelope gear: its force state follows the locked stiffness between
    the two Eq. 8 brackets as envelopes; ``buffer.K_lock`` is fitted too.

Free per branch: ``F1, g1, F4, p``, with ``F0 = -F1`` (no force at zero
stroke) and ``F2 = F3 = g2 = 0``; ``xmax`` is fixed at the largest stroke of
the record, since ``F4`` and ``xmax`` only enter as ``F4/xmax^p``; the rate
factor is off, ``g3 = 0``: a quasi-static record. (With ``F0`` free as well the
five numbers of a branch trade off against each other and are not determined
by a record with 1 % noise.)
``scipy.optimize.least_squares`` with bounds and a robust loss; uncertainties
are one standard deviation from the Jacobian at the optimum,
``cov = s^2 (J^T J)^-1`` with ``s^2`` the residual variance. The travel and
solid stiffness are taken from the parameters, not fitted.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from ..errors import ParameterError
from ..integrate.kernels import drive_element
from ..models import elements as el
from ..models.chain import gear_element
from ..params import Params

MODELS = ("eq8", "envelope")
FREE = ("F1", "g1", "F4", "p")  # F0 = -F1: no force at zero stroke
LOSSES = ("soft_l1", "linear", "huber", "cauchy", "arctan")
WEIGHTS = ("uniform", "relative")
MIN_PER_PARAM = 4  # points per free parameter at least
MIN_UNLOAD = 10  # unloading points at least


@dataclass
class Record:
    x: np.ndarray
    F: np.ndarray
    w: np.ndarray  # +-1: the direction of the stroke's rate, the sign that picks the branch
    path: str


def _bad(rule, value, fix):
    return ParameterError("data", rule, value, fix)


UNITS = {"x": {"m": 1.0, "mm": 1e-3, "cm": 1e-2}, "f": {"n": 1.0, "kn": 1e3, "mn": 1e6},
         "v": {"m/s": 1.0, "mm/s": 1e-3}}


def _unit_scale(header: str, name: str) -> float:
    """The factor to SI of a column header such as ``x [mm]`` or ``F (kN)`` (no unit: SI);
    refuses a unit it does not know."""
    m = re.search(r"[\[(]\s*([^\])]*?)\s*[\])]", header)
    if not m:
        return 1.0
    unit = m.group(1).strip().lower()
    if unit not in UNITS[name]:
        known = ", ".join(u if u != "n" else "N" for u in UNITS[name]).replace("kn", "kN")
        raise _bad(f"column {header.strip()} has a unit heavyhaul does not read", unit,
                   f"use one of {known.replace('mn', 'MN')}")
    return UNITS[name][unit]


def read_record(path: str | Path) -> Record:
    """Read a CSV record (columns x, F, optional v or branch; '#' lines are comments).

    Units from the header (``x [mm]``, ``F [kN]``, ``v [m/s]``: m, mm, cm; N, kN, MN;
    m/s, mm/s), SI where none is given; an unknown unit is refused."""
    path = Path(path)
    try:
        lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    except FileNotFoundError:
        raise _bad("must name an existing CSV file", str(path), "check the path") from None
    if not lines:
        raise _bad("has no rows", str(path), "give a header x,F[,v|branch] and data rows")
    rows = list(csv.reader(lines))
    names = [re.sub(r"\s*[\[(].*$", "", h).strip().lower() for h in rows[0]]
    col = {n: i for i, n in enumerate(names)}
    if "x" not in col or "f" not in col:
        raise _bad("needs columns named x (m) and F (N)", ",".join(rows[0]),
                   "write a header line such as: x,F,v")
    scale = {name: _unit_scale(rows[0][col[name]], name) for name in ("x", "f", "v")
             if name in col}
    body = rows[1:]

    def column(name, conv=float):
        out = []
        for k, r in enumerate(body, start=2):
            try:
                out.append(conv(r[col[name]]))
            except (ValueError, IndexError):
                raise _bad(f"column {name} must hold a number in every row", f"line {k}: {r}",
                           "fix or remove that row") from None
        return np.array(out)

    x, F = column("x") * scale["x"], column("f") * scale["f"]
    for name, arr in (("x", x), ("F", F)):
        bad = np.nonzero(~np.isfinite(arr))[0]
        if bad.size:
            raise _bad(f"column {name} must be finite", f"NaN/inf in {bad.size} rows, first at "
                       f"data row {bad[0] + 1}", "remove those rows")
    if "branch" in col:
        def branch(s):
            s = s.strip().lower()
            if s in ("load", "loading", "1", "+1"):
                return 1.0
            if s in ("unload", "unloading", "0", "-1"):
                return -1.0
            raise ValueError(s)
        w = column("branch", branch) * np.where(x >= 0, 1.0, -1.0)
    elif "v" in col:
        v = column("v") * scale["v"]
        if not np.all(np.isfinite(v)):
            raise _bad("column v must be finite", "NaN/inf", "remove those rows")
        w = np.where(v > 0, 1.0, np.where(v < 0, -1.0, 0.0))
    else:
        dx = np.diff(x, prepend=x[0])
        w = np.sign(dx)
    # hold the last direction where the stroke rests
    for i in range(len(w)):
        if w[i] == 0:
            w[i] = w[i - 1] if i else 1.0
    return Record(x, F, w, str(path))


def _check(rec: Record, n_free: int):
    n = len(rec.x)
    if n < MIN_PER_PARAM * n_free:
        raise _bad(f"needs at least {MIN_PER_PARAM * n_free} points for {n_free} parameters",
                   f"{n} points", "record more points or the whole loop")
    s = np.abs(rec.x)
    if not np.ptp(s) > 0:
        raise _bad("must cover a range of stroke", f"x = {rec.x[0]} throughout",
                   "record the gear's closing")
    load = rec.x * rec.w >= 0
    n_un = int((~load).sum())
    if n_un < MIN_UNLOAD:
        raise _bad(f"needs an unloading branch (at least {MIN_UNLOAD} points where the stroke "
                   "shrinks)", f"{n_un} unloading points", "record the release as well")
    # the loading branch must stiffen, not fall: medians of stroke bins non-decreasing
    sl, fl = s[load], np.abs(rec.F[load])
    edges = np.linspace(sl.min(), sl.max(), 9)
    med = [np.median(fl[(sl >= a) & (sl <= b)]) for a, b in zip(edges[:-1], edges[1:])
           if np.any((sl >= a) & (sl <= b))]
    noise = 1.4826 * np.median(np.abs(np.diff(fl) - np.median(np.diff(fl)))) + 1e-9 * fl.max()
    for i in range(1, len(med)):
        if med[i] < med[i - 1] - 3 * noise:
            raise _bad("loading force must grow with the stroke (monotone loading branch)",
                       f"it falls from {med[i - 1]:.4g} N to {med[i]:.4g} N near stroke "
                       f"{edges[i]:.4g} m", "check the sign of F and x, or the branch column")


@dataclass
class GearFit:
    """Result of :func:`fit_gear`.

    ``sigma`` are one-sigma uncertainties from the Jacobian at the optimum: local,
    and honest only where the parameter is well determined; the Eq. 8 numbers of a
    branch trade off along a curved valley. The joint statement is
    :meth:`delta_chi2` (a parameter set lies inside the 99 % confidence region of
    the fit if it is below ``chi2.ppf(0.99, k)``), and the figures a gear is rated
    by (force at the record's largest stroke, capacity, absorption ratio) are
    well determined: :attr:`figures` with their propagated uncertainties.
    """

    model: str
    names: list[str]
    values: np.ndarray
    sigma: np.ndarray
    residuals: np.ndarray  # F_model - F_data, N (unweighted)
    predicted: np.ndarray  # F_model along the record, N
    record: Record
    params: Params  # the base parameters with the fitted values
    s2: float  # residual variance of the weighted residuals
    figures: dict  # name: (value, sigma), SI
    _resid: object = None

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2)))

    def table(self) -> list[tuple[str, float, float]]:
        return list(zip(self.names, self.values, self.sigma))

    def delta_chi2(self, values) -> float:
        """(SSR(values) - SSR(fit)) / s^2 for values of :attr:`names`."""
        r1 = self._resid(np.asarray(values, dtype=float))
        r0 = self._resid(self.values)
        return float((r1 @ r1 - r0 @ r0) / self.s2)

    def preset_toml(self) -> str:
        """A run file the other commands accept (``--config``)."""
        P = self.params
        lines = [f"# draft gear fitted by heavyhaul fit-gear --model {self.model} to "
                 f"{self.record.path}",
                 f"# {len(self.record.x)} points, residual rms {self.rms:.4g} N; one-sigma "
                 "uncertainties (local) in the comments",
                 "# travel and K_solid are taken from the parameters, not fitted"]
        for k, (v, sg) in self.figures.items():
            lines.append(f"# {k} = {v:.5g} +- {sg:.2g}")
        lines += [f'preset = "{P.preset.name}"', "", "[params]",
                  f'gear_model = "{P["gear_model"]}"']
        sig = dict(zip(self.names, self.sigma))
        for key in _fixed_keys() + [k for k in _all_free() if k not in _fixed_keys()]:
            if key == "buffer.K_lock" and P["gear_model"] != "envelope":
                continue
            lines.append(f'"{key}" = {P[key]!r}' + (f"  # +- {sig[key]:.3g}" if key in sig else ""))
        for key in ("g3", "buffer.travel", "buffer.K_solid"):
            lines.append(f'"{key}" = {P[key]!r}')
        return "\n".join(lines) + "\n"


def _fixed_keys():
    return [f"buffer.{b}.{k}" for b in ("loading", "unloading")
            for k in ("F0", "F2", "g2", "F3", "xmax")]


def _all_free():
    return [f"buffer.{b}.{k}" for b in ("loading", "unloading") for k in FREE] + ["buffer.K_lock"]


def _gear_figures(P, stroke):
    from ..gears import characteristics

    c = characteristics(P, stroke, n=801)
    return {"force_at_stroke_N": c.force, "capacity_J": c.capacity, "absorption_ratio": c.ratio}


def fit_gear(data, model: str = "eq8", params: Params | None = None, *, loss: str = "soft_l1",
             weight: str = "uniform", f_scale: float | None = None,
             fix: dict | None = None) -> GearFit:
    """Fit ``model`` (``eq8`` or ``envelope``) to a record (a path or a :class:`Record`).

    ``params``: the base parameters (travel, K_solid, the starting K_lock);
    ``loss``: scipy's robust losses, ``f_scale`` their residual scale (N; default
    1 % of the peak force); ``weight``: ``uniform`` or ``relative`` (residuals
    over ``|F| + 5 %`` of the peak); ``fix``: free parameters held at a value,
    e.g. ``{"buffer.loading.p": 1.0}``.
    """
    if model not in MODELS:
        raise ParameterError("model", f"must be one of {', '.join(MODELS)}", model,
                             "use model='envelope' (or model='eq8' for a sharp switch)")
    if loss not in LOSSES:
        raise ParameterError("loss", f"must be one of {', '.join(LOSSES)}", loss,
                             "use loss='soft_l1' (robust) or loss='linear' (plain least squares)")
    if weight not in WEIGHTS:
        raise ParameterError("weight", f"must be one of {', '.join(WEIGHTS)}", weight,
                             "use weight='uniform' or weight='relative'")
    rec = data if isinstance(data, Record) else read_record(data)
    every = [n for n in _all_free() if model == "envelope" or n != "buffer.K_lock"]
    fix = dict(fix or {})
    for k in fix:
        if k not in every:
            raise ParameterError("fix", f"names a free parameter of the {model} fit "
                                 f"({', '.join(every)})", k,
                                 "check the name, e.g. fix={'buffer.loading.p': 1.0}")
    names = [n for n in every if n not in fix]
    _check(rec, len(names))
    P0 = params or Params("paper")
    s_max = float(np.abs(rec.x).max())
    base = {"gear_model": "envelope" if model == "envelope" else "eq8_solid", "g3": 0.0,
            "gear": P0["gear"], **fix}
    for b in ("loading", "unloading"):
        base.update({f"buffer.{b}.F2": 0.0, f"buffer.{b}.g2": 0.0, f"buffer.{b}.F3": 0.0,
                     f"buffer.{b}.xmax": s_max})
    Pb = P0.replace(**base)
    kind, block0 = gear_element(Pb, sharp=True)
    block0 = np.array(block0)
    index = _block_index(Pb, names)
    tied = np.array([el.Q_LOAD + el.B_F0, el.Q_UNLOAD + el.B_F0])
    Fmax = float(np.abs(rec.F).max())
    wts = Fmax / (np.abs(rec.F) + 0.05 * Fmax) if weight == "relative" else np.ones_like(rec.F)
    u = rec.x.astype(float)
    ww = rec.w * 1e-9  # a creeping rate: its sign picks the branch

    def predict(theta):
        p = block0.copy()
        p[index] = theta
        p[tied] = -p[tied + 1]  # F0 = -F1 on both branches
        f = np.empty_like(u)
        drive_element(kind, p, u, ww, f)
        return f

    def resid(theta):
        return (predict(theta) - rec.F) * wts

    fl = np.abs(rec.F[rec.x * rec.w >= 0])
    fu = np.abs(rec.F[rec.x * rec.w < 0])
    un = max(min(np.mean(fu) / max(np.mean(fl), 1e-300), 1.0), 1e-3)
    bounds = {"F1": (0.0, np.inf), "g1": (1e-3 / s_max, 60.0 / s_max), "F4": (0.0, np.inf),
              "p": (0.5, 6.0), "K_lock": (Fmax / s_max, 1e13)}
    lo = [bounds[n.split(".")[-1]][0] for n in names]
    hi = [bounds[n.split(".")[-1]][1] for n in names]
    best = None
    scale = f_scale or 0.01 * Fmax
    for g in (1.0, 3.0, 6.0):
        F1 = 0.5 * Fmax / math.expm1(g)
        start = {"F1": F1, "g1": g / s_max, "F4": 0.5 * Fmax, "p": 1.2,
                 "K_lock": float(np.clip(Pb["buffer.K_lock"], Fmax / s_max * 1.01, 1e12))}
        x0 = [start[n.split(".")[-1]] * (un if ".unloading." in n and n[-2:] in ("F1", "F4")
                                         else 1.0) for n in names]
        x0 = np.clip(x0, np.nextafter(lo, np.inf), np.nextafter(hi, -np.inf))
        r = least_squares(resid, x0, bounds=(lo, hi), loss=loss, f_scale=scale, x_scale="jac",
                          max_nfev=4000)
        if best is None or r.cost < best.cost:
            best = r
    theta = best.x
    J = _jacobian(resid, theta)  # of the plain residuals, not the loss-modified one
    res = resid(theta)
    s2 = float(res @ res) / max(len(res) - len(theta), 1)
    # columns scaled to the parameters' size first: unscaled, J^T J spans 20 decades
    # and an inverse of it drops the weakly determined directions
    D = np.maximum(np.abs(theta), 1e-12)
    try:
        cov = D[:, None] * np.linalg.inv((J * D).T @ (J * D)) * D[None, :] * s2
        sigma = np.sqrt(np.clip(np.diag(cov), 0, None))
    except np.linalg.LinAlgError:  # not identifiable from this record
        cov = np.full((len(theta), len(theta)), np.nan)
        sigma = np.full(len(theta), np.inf)

    def params_of(th):
        fitted = dict(zip(names, map(float, th)))
        for b in ("loading", "unloading"):
            key = f"buffer.{b}.F1"
            fitted[f"buffer.{b}.F0"] = -fitted.get(key, Pb[key])
        return Pb.replace(**fitted)

    P = params_of(theta)
    fig0 = _gear_figures(P, s_max)
    G = np.empty((len(fig0), len(theta)))  # gradient of the figures, for their sigma
    for i in range(len(theta)):
        h = 1e-6 * D[i]
        tp, tm = theta.copy(), theta.copy()
        tp[i] += h
        tm[i] -= h
        fp, fm = _gear_figures(params_of(tp), s_max), _gear_figures(params_of(tm), s_max)
        G[:, i] = [(fp[k] - fm[k]) / (2 * h) for k in fig0]
    fsig = np.sqrt(np.clip(np.einsum("ij,jk,ik->i", G, cov, G), 0, None))
    figures = {k: (float(v), float(sg)) for (k, v), sg in zip(fig0.items(), fsig)}
    pred = predict(theta)
    return GearFit(model, names, theta, sigma, pred - rec.F, pred, rec, P, s2, figures, resid)


def _jacobian(fun, theta):
    f0 = fun(theta)
    J = np.empty((len(f0), len(theta)))
    for i, t in enumerate(theta):
        h = 1e-6 * max(abs(t), 1e-6)
        tp, tm = theta.copy(), theta.copy()
        tp[i] += h
        tm[i] -= h
        J[:, i] = (fun(tp) - fun(tm)) / (2 * h)
    return J


STROKES = (0.083, 0.0, 0.05, 0.02, 0.07, 0.0)  # m: a full closing and partial cycles


def synthetic_record(params: Params, strokes=STROKES, per_mm: int = 10, noise: float = 0.01,
                     seed: int = 1) -> Record:
    """A record made by driving the gear of ``params`` along ``strokes`` (m, from 0),
    with Gaussian force noise of ``noise`` times the peak force. Synthetic: for
    examples and the recovery test, never a measurement."""
    pts = [np.zeros(1)]
    last = 0.0
    for target in strokes:
        n = max(2, int(abs(target - last) * 1e3 * per_mm))
        pts.append(np.linspace(last, target, n + 1)[1:])
        last = target
    x = np.concatenate(pts)
    w = np.sign(np.diff(x, prepend=x[0]))
    w[0] = 1.0
    kind, block = gear_element(params, sharp=True)
    f = np.empty_like(x)
    drive_element(kind, np.array(block), x, w * 1e-9, f)
    rng = np.random.default_rng(seed)
    F = f + noise * np.abs(f).max() * rng.standard_normal(len(f))
    return Record(x, F, w, "synthetic")


def write_record(rec: Record, path: str | Path, header: str = "") -> Path:
    path = Path(path)
    with path.open("w") as fh:
        for line in header.splitlines():
            fh.write(f"# {line}\n")
        fh.write("x [m],F [N],branch\n")
        for x, F, w in zip(rec.x, rec.F, rec.w):
            fh.write(f"{x:.6e},{F:.6e},{'load' if x * w >= 0 else 'unload'}\n")
    return path


def _block_index(P, names) -> np.ndarray:
    """Positions of the named parameters in the gear's packed block."""
    order = ("F0", "F1", "F2", "F3", "F4", "g1", "g2", "xmax", "p")
    out = []
    for name in names:
        if name == "buffer.K_lock":
            out.append(el.E_KLOCK)
            continue
        _, branch, key = name.split(".")
        q = el.Q_LOAD if branch == "loading" else el.Q_UNLOAD
        out.append(q + order.index(key))
    return np.array(out)

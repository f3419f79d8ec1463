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

``envelope`` is the default: a friction gear's loop has locked segments at its
turning points, which ``eq8`` misses (residuals to 1.2 MN on the shipped example).
Every fit is judged against the record's own noise (:class:`FitQuality`); one
that failed or is poor warns (:class:`~heavyhaul.errors.FitWarning`).
"""

from __future__ import annotations

import csv
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from ..errors import FitWarning, ParameterError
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
# the judgement of a fit (see FitQuality)
RMS_FACTOR = 3.0  # residual rms above this many times the record's noise: a poor fit
MAX_FACTOR = 10.0  # any residual above this many times the record's noise: a poor fit
NOISE_FLOOR = 1e-3  # of the peak |F|: the smallest noise the judgement assumes
SIGNAL_FACTOR = 10.0  # a record whose peak |F| is under this many times its noise: noise
RCOND = 1e-7  # singular values of the scaled Jacobian below this fraction of the largest:
#               directions the record does not determine


@dataclass
class Record:
    """A force-displacement record in the order measured, SI."""

    x: np.ndarray  # stroke, m
    F: np.ndarray  # gear force, N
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

    The rows in the order they were measured: stroke ``x``, gear force ``F``, and
    either the stroke's velocity ``v`` (its sign picks the branch) or a ``branch``
    column (``load``/``unload`` or 1/0); with neither, the branch follows the sign of
    the stroke's change. Units from the header (``x [mm]``, ``F [kN]``, ``v [m/s]``:
    m, mm, cm; N, kN, MN; m/s, mm/s), SI (m, N, m/s) where none is given; an unknown
    unit is refused. The :class:`Record` it returns is in SI: ``x`` in m, ``F`` in N.

    >>> rec = read_record("examples/gear_mt2_synthetic.csv")  # doctest: +SKIP
    >>> len(rec.x), float(rec.x.max()), float(abs(rec.F).max())  # m, N  # doctest: +SKIP
    (3661, 0.083, 2205301.0)
    """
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


def record_noise(rec: Record) -> float:
    """The record's force noise, N (one standard deviation), from the record alone.

    The record is cut into its runs: consecutive points on one branch in one
    direction (a new run at every turning point and branch change). Along a run the
    gear's force is a smooth function of the stroke, so the second difference of
    consecutive forces, ``F[i-1] - 2 F[i] + F[i+1]``, cancels the force and its slope
    and leaves the noise (variance ``6 sigma^2`` for noise independent from point to
    point) plus the curvature times the stroke step squared, which is small at the
    sampling of a record. ``sigma = 1.4826 MAD(d2) / sqrt(6)``: the median absolute
    deviation ignores the few second differences that straddle a kink (the end of an
    envelope's locked segment, the solid stop) or an outlier. NaN where the runs hold
    fewer than 8 second differences.

    Correlated noise (a record filtered and sampled faster than its filter) reads low;
    thin such a record to about the filter's rate.

    >>> round(record_noise(read_record("examples/gear_mt2_synthetic.csv")))  # doctest: +SKIP
    21956
    """
    load = rec.x * rec.w >= 0
    cut = np.nonzero((load[1:] != load[:-1]) | (rec.w[1:] != rec.w[:-1]))[0] + 1
    d2 = [np.diff(run, 2) for run in np.split(np.asarray(rec.F, float), cut) if len(run) >= 3]
    d2 = np.concatenate(d2) if d2 else np.empty(0)
    if d2.size < 8:
        return math.nan
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


@dataclass
class FitQuality:
    """Whether a fit can be used: :attr:`GearFit.quality`.

    A fit has **failed** (its values mean nothing) when

    * the optimiser did not converge (``least_squares`` stopped at its evaluation
      limit), or
    * a parameter is not determined by the record: its ``sigma`` is not finite. The
      Jacobian of the residuals with its columns scaled to the parameters' size
      (``J diag(theta)``: the residuals' change per relative change of a parameter)
      has a singular value below ``RCOND`` (1e-7) of its largest: along that
      direction the record does not constrain the parameters, to the accuracy of the
      finite-difference Jacobian itself; each parameter with at least 10 % of its
      direction in such a one gets ``sigma = inf``. (Fits that recover a known gear
      have their smallest ratio at 4e-6 and above; a record of pure noise or of 2 mm
      of stroke has ratios below 1e-8, or exact zeros.) Or
    * the record is noise: its peak ``|F|`` is less than ``SIGNAL_FACTOR`` (10) times
      its noise (Gaussian noise alone peaks at about ``sqrt(2 ln n)``, 4 to 5 times).

    A fit is **poor** (it converged, but the model does not describe the record) when,
    with ``noise`` the record's own noise (:func:`record_noise`, N, never taken below
    ``NOISE_FLOOR`` = 0.1 % of the record's peak ``|F|``),

    * the residual rms is above ``RMS_FACTOR`` (3) times the noise, or
    * any residual is above ``MAX_FACTOR`` (10) times the noise.

    Why 3 and 10: where the model fits, the rms is the noise (ratio 1.00 on the
    example and on records of the mt2 and mt3 gears with 1 % noise), and the
    estimate's statistical scatter is a few per cent; 3 leaves room for a noise
    estimate up to three times low (curvature between samples, slightly correlated
    noise) before a good fit is called poor. The largest of n Gaussian residuals is
    about ``sqrt(2 ln n)`` sigma, 4 for 3000 points and 5.3 for a million, so 10 times
    the noise never happens by chance: it is a part of the loop the model misses (or
    an outlier in the record, at the stroke :attr:`max_at`). eq8 on the example (an
    envelope gear) misses the locked segments: rms 3.9 times the noise, residuals to
    1.16 MN, 53 times it. The floor keeps a fit to a noise-free record from being
    called poor for residuals under 0.1 % of its peak force.
    """

    noise: float  # N, the record's noise, from the record alone (NaN: not estimable)
    rms: float  # N, the residual rms
    max_residual: float  # N, the largest |residual|
    max_at: float  # m, the stroke where it is
    converged: bool
    undetermined: list[str]  # parameters the record does not determine (sigma inf)
    failures: list[str] = field(default_factory=list)  # what failed, one clause each
    shortfalls: list[str] = field(default_factory=list)  # what is poor, one clause each
    fix: str = ""  # what to try

    @property
    def failed(self) -> bool:
        return bool(self.failures)

    @property
    def poor(self) -> bool:
        return bool(self.shortfalls)

    @property
    def ok(self) -> bool:
        return not (self.failures or self.shortfalls)

    @property
    def problems(self) -> list[str]:
        return self.failures + self.shortfalls

    def message(self, model: str) -> str:
        """One line: what is wrong with the fit and what to try ('' for a good fit)."""
        if self.ok:
            return ""
        what = "failed" if self.failed else "is poor"
        return f"{model} fit {what}: {'; '.join(self.problems)}. Fix: {self.fix}."


def _judge(model, rec, residuals, status, nfev, names, values, undetermined) -> FitQuality:
    """The rules of :class:`FitQuality`, applied."""
    Fpeak = float(np.abs(rec.F).max())
    noise = record_noise(rec)
    scale = max(noise if math.isfinite(noise) else 0.0, NOISE_FLOOR * Fpeak)
    k = int(np.argmax(np.abs(residuals)))
    q = FitQuality(noise, float(np.sqrt(np.mean(residuals**2))), float(abs(residuals[k])),
                   float(rec.x[k]), status > 0, list(undetermined))
    if math.isfinite(noise) and Fpeak < SIGNAL_FACTOR * noise:
        q.failures.append(f"the record's peak force {Fpeak:.3g} N is {Fpeak / noise:.2g} times "
                          f"its noise {noise:.3g} N (less than {SIGNAL_FACTOR:g})")
    if not q.converged:
        q.failures.append(f"the optimiser stopped after {nfev} evaluations without converging")
    if undetermined:
        q.failures.append("not determined by the record (sigma inf): " + ", ".join(
            f"{n} = {values[names.index(n)]:.4g}" for n in undetermined))
    if q.rms > RMS_FACTOR * scale:
        q.shortfalls.append(f"residual rms {q.rms:.3g} N is {q.rms / scale:.2g} times the "
                            f"record's noise {scale:.3g} N (limit {RMS_FACTOR:g})")
    if q.max_residual > MAX_FACTOR * scale:
        q.shortfalls.append(f"residual {residuals[k]:.3g} N at stroke {q.max_at:.4g} m is "
                            f"{q.max_residual / scale:.2g} times the noise (limit "
                            f"{MAX_FACTOR:g})")
    if q.failures and q.failures[0].startswith("the record's peak"):
        q.fix = "check the F column and its unit: the record shows no gear force"
    elif not q.converged:
        q.fix = "try loss='linear', or hold a parameter, e.g. fix={'buffer.loading.p': 1.0}"
    elif undetermined == ["buffer.K_lock"] and not q.shortfalls:
        q.fix = ("try model='eq8': the record's switches look sharp, it has no locked "
                 "segment to fit buffer.K_lock by")
    elif undetermined:
        name = undetermined[0]
        q.fix = ("record the whole closing and a partial cycle, or hold one, e.g. "
                 f"fix={{'{name}': {values[names.index(name)]:.4g}}}")
    elif model == "eq8":
        q.fix = "try model='envelope': Eq. 8 has no locked segments at the turning points"
    else:
        q.fix = ("check the record (its units, branch column, the sign of F) near the "
                 "largest residual: the model misses it there, or it is an outlier")
    return q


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

    :attr:`quality` says whether the fit can be used (:class:`FitQuality`: failed,
    poor, or :attr:`ok`); :func:`fit_gear` warns (:class:`~heavyhaul.errors.FitWarning`)
    where it cannot.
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
    quality: FitQuality | None = None

    @property
    def ok(self) -> bool:
        """Neither failed nor poor (:class:`FitQuality`)."""
        return self.quality is None or self.quality.ok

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
            if key == "buffer.K_lock" and not P["gear_model"].startswith("envelope"):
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


def fit_gear(data, model: str = "envelope", params: Params | None = None, *,
             loss: str = "soft_l1", weight: str = "uniform", f_scale: float | None = None,
             fix: dict | None = None) -> GearFit:
    """Fit ``model`` (``envelope`` or ``eq8``) to a record (a path or a :class:`Record`).

    ``data``: a CSV path (:func:`read_record`: stroke in m, force in N unless the
    header says otherwise) or a :class:`Record` (SI: m, N);
    ``model``: ``envelope`` (the default: Eq. 8's brackets with locked segments at
    the turning points, ``buffer.K_lock`` N/m fitted too) or ``eq8`` (the sharp switch,
    no locked segments). The default is the one that fits a friction gear's loop: on
    the shipped example (an envelope gear, 1 % noise, 22 kN) ``envelope`` leaves an
    rms of 22.0 kN (the noise) and at most 81 kN, ``eq8`` an rms of 85.5 kN and
    1.16 MN where it misses the locked segments. On a record with a sharp switch the
    envelope cannot tell ``K_lock`` (it reports that, and to try ``model='eq8'``);
    ``params``: the base parameters (travel, K_solid, the starting K_lock);
    ``loss``: scipy's robust losses, ``f_scale`` their residual scale (N; default
    1 % of the peak force); ``weight``: ``uniform`` or ``relative`` (residuals
    over ``|F| + 5 %`` of the peak); ``fix``: free parameters held at a value (SI),
    e.g. ``{"buffer.loading.p": 1.0}``.

    The fit judges itself (:class:`FitQuality`, in :attr:`GearFit.quality`): a fit
    that failed (not converged, a parameter the record does not determine, a record
    of noise) or is poor (residual rms above 3 times the record's own noise, or a
    residual above 10 times it; N) warns with a
    :class:`~heavyhaul.errors.FitWarning` that says what is wrong and what to try,
    and returns the fit all the same, for its residuals; ``fit.ok`` is False then.
    (``warnings.simplefilter("error", FitWarning)`` makes it an exception.)

    >>> fit = fit_gear("examples/gear_mt2_synthetic.csv")  # doctest: +SKIP
    >>> fit.model, fit.ok, round(fit.rms), round(fit.quality.noise)  # doctest: +SKIP
    ('envelope', True, 21982, 21956)
    >>> fit.figures["capacity_J"]  # J: value, sigma  # doctest: +SKIP
    (58406.0815..., 43.612...)
    >>> poor = fit_gear("examples/gear_mt2_synthetic.csv", model="eq8")  # doctest: +SKIP
    >>> poor.ok, poor.quality.shortfalls[0]  # it warned that too  # doctest: +SKIP
    (False, "residual rms 8.55e+04 N is 3.9 times the record's noise 2.2e+04 N (limit 3)")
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
    # and an inverse of it drops the weakly determined directions. Directions with a
    # singular value below RCOND of the largest are not determined by the record: their
    # parameters get sigma = inf, the others the covariance of the determined ones.
    D = np.maximum(np.abs(theta), 1e-12)
    _, sv, Vt = np.linalg.svd(J * D, full_matrices=False)
    null = ~(sv > RCOND * sv[0]) if sv[0] > 0 else np.ones(len(sv), bool)
    V = Vt[~null]
    cov = D[:, None] * ((V.T / sv[~null] ** 2) @ V) * D[None, :] * s2
    loose = np.sum(Vt[null] ** 2, axis=0) > 0.01  # 10 % of its direction undetermined
    sigma = np.where(loose, np.inf, np.sqrt(np.clip(np.diag(cov), 0, None)))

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
    # a figure that moves by 0.1 % along an undetermined direction is undetermined too
    along = np.abs((G * D) @ Vt[null].T) if null.any() else np.zeros((len(G), 0))
    fsig[np.any(along > 1e-3 * np.abs(list(fig0.values()))[:, None], axis=1)] = np.inf
    figures = {k: (float(v), float(sg)) for (k, v), sg in zip(fig0.items(), fsig)}
    pred = predict(theta)
    quality = _judge(model, rec, pred - rec.F, best.status, best.nfev, names, theta,
                     [n for n, lo_ in zip(names, loose) if lo_])
    if not quality.ok:
        warnings.warn(quality.message(model), FitWarning, stacklevel=2)
    return GearFit(model, names, theta, sigma, pred - rec.F, pred, rec, P, s2, figures, resid,
                   quality)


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
    with Gaussian force noise of ``noise`` times the peak force (a fraction: 0.01 is
    1 %), ``per_mm`` points per mm of stroke, from the generator seeded ``seed``.
    Synthetic: for examples and the recovery test, never a measurement. The gear
    runs as its ``gear_model`` says (``envelope`` or an Eq. 8 one, sharp switch),
    quasi-statically; the :class:`Record` is in SI (m, N).

    >>> import heavyhaul as hh
    >>> P = hh.preset("paper", gear="mt2", gear_model="envelope")
    >>> rec = synthetic_record(P, strokes=(0.083, 0.0), noise=0.01)  # doctest: +SKIP
    >>> len(rec.x), round(fit_gear(rec).rms)  # N: 1 % of the 2.2 MN peak  # doctest: +SKIP
    (1661, 22208)
    """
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

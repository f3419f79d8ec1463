"""Continuation of periodic orbits in a parameter, with their bifurcations.

A branch of nP orbits ``G(z, p) = P^n(z; p) - z = 0`` (:mod:`heavyhaul.analysis.periodic`)
is followed in any numeric parameter ``p`` by pseudo-arclength continuation (Keller
1977): a tangent predictor, then Newton on ``G = 0`` and the arclength condition, with
the state and the parameter scaled to comparable sizes and the step adapted to
Newton's effort. ``dG/dz`` is the monodromy across events; ``dG/dp`` central
differences of the flow in ``p``. The branch passes folds, so it holds stable and
unstable orbits alike.

Along the branch three test functions of the Floquet multipliers ``mu`` change sign at
the codimension-one bifurcations, which are then located by the Illinois variant of
regula falsi along the arclength, to ``locate_tol`` in the parameter:

* **period doubling**: ``det(M + I)`` (a real multiplier through -1);
* **fold**: ``det(M - I)`` (a multiplier through +1; a fold where the branch turns back
  in ``p``, else a branch point);
* **Neimark-Sacker**: the number of complex multipliers outside the unit circle changes.

A **grazing** (the orbit touches a switching surface tangentially: a contact edge
``|Y| = d`` reached with zero relative speed, a gear reaching a switch tangentially)
changes the number of switching events per period; there the map is not smooth and
neither are its multipliers (a discontinuity-induced bifurcation). Where the event
count changes between two points, the change is located by bisection and reported
with the slowest crossing on either side. At a period doubling the continuation can
switch onto the doubled branch (``switch=True``) and follow it on, cascade after
cascade.

Units: those of the parameter (``Model.param_info``); states SI.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import HeavyhaulError, ModelWarning, ParameterError
from ..model import as_model
from ..integrate.variational import CLIP_SLOT
from ..models import elements as el
from . import periodic as po
from .periodic import Setup, _least_period, _scales

MAX_DP = 0.02  # the largest step in the parameter, as a fraction of |stop - start|
PD, FOLD, BP, NS, GRAZING = "period-doubling", "fold", "branch-point", "neimark-sacker", "grazing"
#: how a description says the critical multiplier jumped across -1 or +1 (not passed it)
JUMPS = ": it jumps across, a nonsmooth bifurcation of the numerical map"
MERGED = 1e-6  # an nP orbit whose strobe points repeat after k < n to this is the kP
MERGE_STEP = 1e-2  # a kP point on an nP branch is refused down to this fraction of the first step
LOCATED_EDGES = {(el.LOCK, 0): "the locked-to-upper-envelope edge",
                 (el.LOCK, 1): "the locked-to-lower-envelope edge",
                 (el.ON_UPPER, 0): "the exit from the upper envelope",
                 (el.ON_LOWER, 0): "the exit from the lower envelope"}


@dataclass
class Point:
    p: float
    z: np.ndarray
    mu: np.ndarray  # multipliers, largest |mu| first
    M: np.ndarray
    events: int
    chatter: int
    slowest: float
    period: int
    branch: int
    strobe: np.ndarray  # the n strobe points (n x state)
    surfaces: np.ndarray  # per (element, branch, surface): crossings, margin, rate
    tangent: np.ndarray | None = None  # unit tangent in scaled (z, p)


@dataclass
class Special:
    kind: str
    p: float
    period: int
    branch: int
    index: int  # the branch point it follows
    detail: str = ""
    z: np.ndarray | None = None
    mu: np.ndarray | None = None


@dataclass
class _Problem:
    """One branch's map: the model, the parameter and the fixed step grid."""
    model: object
    param: str
    period: int
    nper: int
    phi0: float
    u_bound: float
    zscale: np.ndarray
    pscale: float
    cache: dict = field(default_factory=dict)

    def setup(self, p):
        key = float(p)
        S = self.cache.get(key)
        if S is None:
            if len(self.cache) > 64:
                self.cache.clear()
            try:
                S = Setup(self.model.at(self.param, key), self.nper, self.phi0, self.u_bound)
            except ParameterError as e:  # the branch heads out of the parameter's range
                raise _Diverged(p, f"the model refuses the value ({e})") from None
            self.cache[key] = S
        return S

    def run(self, z, p, tangent=True, rows=False):
        """The flow over the branch's n periods (with the strobe point after each if
        ``rows``)."""
        S = self.setup(p)
        fl, r = S.run(z, self.period, tangent=tangent, every=self.nper if rows else 0)
        if fl.status != 0:
            raise _Diverged(p, "the integration reached " + (
                "a non-finite state" if fl.status == 1 else
                f"an elongation beyond u_bound = {self.u_bound} m (raise u_bound if the motion "
                "really is that large)"))
        return (fl, r) if rows else fl

    def residual(self, z, p, tangent=True):
        """(scaled G, dG/dx in scaled x, the flow)."""
        fl = self.run(z, p, tangent)
        g = (fl.z - z) / self.zscale
        J = None
        if tangent:
            J = (fl.matrix - np.eye(len(z))) * self.zscale[None, :] / self.zscale[:, None]
        return g, J, fl

    def dp(self, z, p):
        """dG/d(p / pscale) by central differences of the flow."""
        d = 1e-6 * max(abs(p), self.pscale)
        hi = self.run(z, p + d, tangent=False).z
        lo = self.run(z, p - d, tangent=False).z
        return (hi - lo) / (2 * d) / self.zscale * self.pscale


def _jumping(prob, counts) -> np.ndarray:
    """The crossings per orbit (per element, branch, surface) that grazing detection
    reads: not the envelope gear's lock and clip edges (``CLIP_SLOT``), not the edges of
    a kind whose branches share their state (the located envelope gear; see
    ``_Run._grazed``)."""
    c = counts.copy()
    c[:, CLIP_SLOT] = 0.0
    for i, e in enumerate(prob.model.chain.elements):
        if el.BRANCH_STATE[e.kind]:
            c[i] = 0.0
    return c


def _changed(prob, lo: Point, hi: Point) -> str:
    """The event surfaces whose crossings per orbit differ between lo and hi, named."""
    ca, cb = lo.surfaces[0].copy(), hi.surfaces[0].copy()
    ca[:, CLIP_SLOT] = cb[:, CLIP_SLOT] = 0.0
    keys = np.argwhere(ca != cb)
    names = prob.model.chain.elements if len(keys) else ()
    parts = []
    for key in keys:
        e, mode, k = (int(v) for v in key)
        where = (LOCATED_EDGES.get((mode, k)) if names[e].kind == el.ENVELOPE_LOCATED
                 else None) or f"surface {k} of branch {mode}"
        parts.append(f"{names[e].name} {where} {int(ca[e, mode, k])} -> {int(cb[e, mode, k])}")
    return "; crossings per orbit changed: " + ", ".join(parts) if parts else \
        "; no event surface's crossings changed"


class _Diverged(Exception):
    def __init__(self, p, why):
        self.p, self.why = p, why


def continue_orbit(model, param: str, start: float, stop: float, *, period: int = 1,
                   guess=None, transient: int = 300, steps_per_period=None, phi0: float = 0.0,
                   x0=None, step: float | None = None, max_step: float | None = None,
                   max_points: int = 400, tol: float = 1e-9, locate_tol: float | None = None,
                   switch: bool = False, max_period: int = 16, u_bound: float = 1.0,
                   max_jump: float = 1.0, progress=None):
    """Follow the ``period``-P orbit from ``param = start`` towards ``stop``.

    Parameters
    ----------
    model
        a :class:`heavyhaul.Model`, or a preset's Params, name or mapping.
    param
        the continuation parameter (any numeric one, as an orbit diagram sweeps).
    start, stop
        where the branch starts (the orbit there is found by shooting from ``guess``,
        default where ``transient`` periods from ``x0`` lead) and the value it heads for.
    steps_per_period
        RK4 steps per forcing period, fixed along the branch; default: the finer of the
        step rule's at ``start`` and at ``stop``.
    step, max_step
        first and largest arclength step, as a fraction of ``|stop - start|`` in the
        parameter (default 0.01 and 0.5; the state counts in units of its size at start).
    tol
        Newton's tolerance on ``|P^n(z) - z|`` relative to the state's size.
    locate_tol
        bifurcations and grazings are located to this in the parameter (default
        ``1e-5 |stop - start|``).
    switch
        at a period doubling, switch onto the doubled branch and follow it on (up to
        ``max_period``), instead of going on along the unstable orbit.
    max_jump
        a corrected point farther than ``max_jump`` arclength steps from its prediction
        (scaled state and parameter) is refused and the step halved: Newton converges
        to whatever orbit is near enough, and one that far is another branch's, found
        at a corner or an end of this one. ``math.inf`` accepts any converged point (the
        behaviour before 2026-12-22, whose branches can jump from orbit to orbit).
    progress
        called with (parameter value, points so far).

    Returns
    -------
    xarray.Dataset over ``point``: ``param`` (the parameter), ``strobe`` (point x k x
    state: the orbit's n strobe points, nan beyond its n), ``multiplier_re``/``_im``/``_abs`` (point x j),
    ``stable``, ``period`` (n of the branch's nP), ``branch`` (0 the first, 1 after the
    first switch ...), ``events`` per orbit, ``slowest_crossing``; and over ``special``
    the located bifurcations: ``special_kind`` (period-doubling, fold, branch-point,
    neimark-sacker, grazing), ``special_param``, ``special_period``,
    ``special_detail``, ``special_point`` (the branch point it follows). attrs:
    ``stopped`` (why the continuation ended), ``unlocated`` (one per line: a test
    function's sign change that the orbit found again between the two branch points
    does not show, or a bracket no orbit narrowed to ``locate_tol``: the branch jumps
    or grazes there; or where a doubled branch closed back onto the orbit it came from,
    after which the run follows that orbit). Over ``point`` also ``asymmetry`` and
    ``mirror_strobe`` (the orbit's mirror image ``-z(t0 + T/2)``, an orbit too where the
    flow is odd: attr ``mirror_flow``), and over ``special`` ``special_mirror`` (the
    earlier bifurcation whose orbit is this one's mirror image, at the same parameter
    value, or -1).

    Examples
    --------
    >>> import heavyhaul as hh
    >>> P = hh.preset("paper", gear_model="envelope", omega=4.1, **{"buffer.travel": 1.0})
    >>> br = hh.continue_orbit(P, "Cc", 3820.0, 3780.0, transient=150)  # doctest: +SKIP
    >>> br["special_kind"].values, br["special_param"].values          # doctest: +SKIP
    (array(['period-doubling'], dtype=object), array([3799.4...]))
    """
    model = as_model(model)
    model.check_param(param)
    for name, v in (("start", start), ("stop", stop)):
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise ParameterError(name, "must be a finite number", v, f"e.g. {name}=4.0")
    if start == stop:
        raise ParameterError("stop", "must differ from start", stop, "give the value to head for")
    for name, v, lo in (("period", period, 1), ("max_points", max_points, 2),
                        ("max_period", max_period, 1)):
        if not (isinstance(v, (int, np.integer)) and v >= lo):
            raise ParameterError(name, f"must be an integer >= {lo}", v, f"e.g. {name}={lo * 2}")
    span = abs(stop - start)
    step = 0.01 if step is None else step
    max_step = max(0.5, step) if max_step is None else max_step
    for name, v in (("step", step), ("max_step", max_step)):
        if not (isinstance(v, (int, float)) and 0 < v <= 1):
            raise ParameterError(name, "must be a fraction in (0, 1] of |stop - start|", v,
                                 f"e.g. {name}=0.01")
    if not (isinstance(max_jump, (int, float)) and max_jump > 0):
        raise ParameterError("max_jump", "must be > 0 (steps; inf: no limit)", max_jump,
                             "e.g. max_jump=1.0")
    locate_tol = 1e-5 * span if locate_tol is None else float(locate_tol)
    if not locate_tol > 0:
        raise ParameterError("locate_tol", "must be > 0", locate_tol, f"e.g. locate_tol={span * 1e-5:g}")
    if model.sharp_switch:
        warnings.warn("branch_switch = 'sharp': where the gear sticks the event step chatters "
                      "and the multipliers are those of the chattering map (docs/periodic.md)",
                      ModelWarning, stacklevel=2)
    from .periodic import periodic_orbit

    if steps_per_period is None:
        steps_per_period = max(Setup(model.at(param, v)).nper for v in (start, stop))
    first = periodic_orbit(model.at(param, start), period=period, guess=guess,
                           transient=transient, steps_per_period=steps_per_period, phi0=phi0,
                           x0=x0, tol=min(tol, 1e-10), u_bound=u_bound)
    z0 = first["strobe"].values[0]
    S0 = Setup(model.at(param, start), steps_per_period, phi0, u_bound)
    prob = _Problem(model, param, int(first.attrs["minimal_period"]), S0.nper, phi0, u_bound,
                    _scales(S0, z0), span)
    run = _Run(prob, start, stop, step, max_step, max_points, tol, locate_tol, switch,
               max_period, progress, max_jump)
    run.mirror_flow = first.attrs["symmetry"] != po.NO_MIRROR
    run.follow(z0, 0)
    return run.dataset()


class _Run:
    def __init__(self, prob, start, stop, step, max_step, max_points, tol, locate_tol, switch,
                 max_period, progress, max_jump=1.0):
        self.prob, self.start, self.stop = prob, start, stop
        self.step, self.max_step, self.max_points = step, max_step, max_points
        self.tol, self.locate_tol, self.switch = tol, locate_tol, switch
        self.max_period, self.progress, self.max_jump = max_period, progress, max_jump
        self.points: list[Point] = []
        self.special: list[Special] = []
        self.unlocated: list[str] = []  # a test's sign change not found again on the arc
        self.stopped = ""
        self.direction = 1.0 if stop > start else -1.0
        self.mirror_flow = False  # whether the flow is odd (checked at the first orbit)
        self.origin: dict[int, str] = {}  # how a branch began: "switch" or "merge"

    # -- one point ----------------------------------------------------------------------
    def point(self, z, p, branch, prob=None) -> Point:
        prob = prob or self.prob
        fl, rows = prob.run(z, p, rows=True)
        mu = np.linalg.eigvals(fl.matrix)
        mu = mu[np.argsort(-np.abs(mu), kind="stable")]
        strobe = np.vstack([z[None], rows[:-1]])  # the n strobe points of the orbit
        return Point(float(p), z.copy(), mu, fl.matrix, fl.events, fl.chatter,
                     fl.slowest_crossing[0], prob.period, branch, strobe, fl.surfaces)

    def correct(self, prob, x, p_s, t, x_pred, ps_pred):
        """Newton on G = 0 and t . (u - u_pred) = 0 in scaled u = (x, p_s)."""
        q = len(x)
        for _ in range(10):
            z = x * prob.zscale
            p = self._p(prob, p_s)
            g, J, _ = prob.residual(z, p)
            gp = prob.dp(z, p)
            arc = t[:q] @ (x - x_pred) + t[q] * (p_s - ps_pred)
            F = np.concatenate([g, [arc]])
            A = np.vstack([np.hstack([J, gp[:, None]]), t[None, :]])
            if np.abs(g).max() <= self.tol and abs(arc) <= self.tol:
                return x, p_s, A
            try:
                du = -np.linalg.solve(A, F)
            except np.linalg.LinAlgError:
                return None
            x = x + du[:q]
            p_s = p_s + du[q]
            if not np.all(np.isfinite(du)):
                return None
        return None

    def _p(self, prob, p_s):
        return self.start + p_s * prob.pscale

    def _ps(self, prob, p):
        return (p - self.start) / prob.pscale

    def tangent(self, A, t_old):
        """The unit null vector of [G_x G_p], oriented along t_old."""
        B = A.copy()
        B[-1] = t_old
        rhs = np.zeros(len(t_old))
        rhs[-1] = 1.0
        t = np.linalg.solve(B, rhs)
        t /= np.linalg.norm(t)
        return t if t @ t_old >= 0 else -t

    # -- a branch -----------------------------------------------------------------------
    def follow(self, z0, branch, prob=None, p0=None, t0=None):
        prob = prob or self.prob
        p0 = self.start if p0 is None else p0
        q = len(z0)
        x = z0 / prob.zscale
        ps = self._ps(prob, p0)
        g, J, _ = prob.residual(z0, p0)
        A = np.vstack([np.hstack([J, prob.dp(z0, p0)[:, None]]), np.zeros(q + 1)])
        guess = np.zeros(q + 1)
        guess[q] = self.direction
        t = self.tangent(A, guess if t0 is None else t0)
        pt = self.point(z0, p0, branch, prob)
        pt.tangent = t
        self._add(pt)
        ds = self.step
        while True:
            if len(self.points) >= self.max_points:
                self.stopped = f"max_points = {self.max_points} reached"
                return
            res = None
            while res is None:
                x_pred = x + ds * t[:q]
                ps_pred = ps + ds * t[q]
                try:
                    res = self.correct(prob, x_pred.copy(), ps_pred, t, x_pred, ps_pred)
                except _Diverged as e:
                    res = None
                    why = f"{e.why} near {prob.param} = {e.p:.6g}"
                else:
                    why = "Newton did not converge"
                    if res is not None and self._off_branch(res, x_pred, ps_pred, ds):
                        res = None
                        why = "the corrector left the branch (another orbit, farther than the step)"
                    elif res is not None and ds > MERGE_STEP * self.step and self._fell(prob, res):
                        res = None
                        why = "the corrector fell onto a shorter period's orbit"
                if res is None:
                    ds *= 0.5
                    if ds < 1e-3 * self.step:
                        self.stopped = (f"{why} at {prob.param} = {self._p(prob, ps):.8g} "
                                        "with the smallest step: a grazing or a nonsmooth "
                                        "point of the branch")
                        return
            x_new, ps_new, A = res
            t_new = self.tangent(A, t)
            new = self.point(x_new * prob.zscale, self._p(prob, ps_new), branch, prob)
            new.tangent = t_new
            last = self.points[-1]
            self._add(new)
            if self._merged(prob, last, new, t_new):
                return
            switched = self._detect(prob, last, new, x, ps, t, ds)
            if switched:
                return
            back = self._revisited(prob, new, ds)
            if back is not None:
                self.stopped = (f"the branch came back onto its own point at {prob.param} = "
                                f"{new.p:.8g} (point {back + 1} of {len(self.points)}): it "
                                "closes on itself, a loop of orbits the run would go round "
                                "again")
                return
            p_new = new.p
            if (p_new - self.stop) * self.direction >= 0:
                self.stopped = f"reached {prob.param} = {self.stop:g}"
                return
            if (p_new - self.start) * self.direction < -abs(self.stop - self.start):
                self.stopped = f"the branch turned back past {prob.param} = {self.start:g}"
                return
            x, ps, t = x_new, ps_new, t_new
            # at most MAX_DP of the range in the parameter per step, so that the test
            # functions are read often enough where the state hardly changes
            ds = min(ds * 1.5, self.max_step, MAX_DP / max(abs(t[-1]), 1e-12))

    def _fell(self, prob, res) -> bool:
        """Whether a corrected point of an nP branch is a kP orbit (k < n). The kP orbit is
        a fixed point of the nP map too, and next to it (a doubled orbit just born, whose
        points lie closer together than the step is long) the corrector can fall onto
        it: such a point is refused and the step halved, down to ``MERGE_STEP`` of the
        first step, below which the branch does close there (:meth:`_merged`)."""
        if prob.period == 1:
            return False
        z, p = res[0] * prob.zscale, self._p(prob, res[1])
        strobe = prob.setup(p).strobe(z, prob.period)
        return _least_period(strobe, MERGED, prob.zscale) < prob.period

    def _merged(self, prob, last: Point, new: Point, t_new) -> bool:
        """Whether ``new`` is a kP orbit on this nP branch (k | n, k < n): a doubled
        branch that closes back onto the orbit it came from (a bubble between two doublings
        of the kP) goes on as the kP orbit run n/k times, whose bifurcations the nP map
        would report under the wrong period (the kP's doubling as the nP's branch point).
        The run says where, and follows the kP from there; a doubled branch that closed
        within three points of its switch ends instead (it would switch again), marked
        ``closed`` for :meth:`_switch`, which forgets it and tries its next push."""
        if prob.period == 1:
            return False
        k = _least_period(new.strobe, MERGED, prob.zscale)
        if k == prob.period:
            return False
        self.points.pop()
        name = prob.param
        self.unlocated.append(
            f"period-doubling of the {k}P orbit between {name} = {last.p:.8g} and {new.p:.8g}: "
            f"the {prob.period}P branch closed back onto the {k}P orbit there (not located)")
        if (self.origin.get(new.branch) == "switch"
                and sum(pt.branch == new.branch for pt in self.points) < 3):
            self.stopped = (f"the {prob.period}P branch closed back onto the {k}P orbit at "
                            f"{name} = {new.p:.8g}, right after its switch")
            self.origin[new.branch] = "closed"  # the switch tries its next push
            return True
        kp = _Problem(prob.model, name, k, prob.nper, prob.phi0, prob.u_bound, prob.zscale,
                      prob.pscale)
        self.origin[new.branch + 1] = "merge"
        self.follow(new.z, new.branch + 1, kp, p0=new.p, t0=t_new)
        return True

    def _off_branch(self, res, x_pred, ps_pred, ds) -> bool:
        """Whether a corrected point ``res`` lies farther than ``max_jump`` steps ``ds``
        from its prediction: Newton converges to whatever orbit is near enough, and one
        that far is another branch's (at a corner or an end of this one), not a point of
        this one."""
        return math.hypot(np.linalg.norm(res[0] - x_pred),
                          res[1] - ps_pred) > self.max_jump * abs(ds)

    def _revisited(self, prob, new: Point, ds) -> int | None:
        """The index of an earlier point of this branch (not one of the last three) that
        ``new`` coincides with, to 1 % of the step in the scaled (x, p_s): a branch that
        comes back onto itself (round a loop of orbits, or through a nonsmooth junction
        it cycles through) repeats its points and its bifurcations from there on."""
        u = np.r_[new.z / prob.zscale, self._ps(prob, new.p)]
        for i, pt in enumerate(self.points[:-4]):
            if pt.branch == new.branch and len(pt.z) == len(new.z) and np.linalg.norm(
                    np.r_[pt.z / prob.zscale, self._ps(prob, pt.p)] - u) < 0.01 * abs(ds):
                return i
        return None

    def _add(self, pt):
        self.points.append(pt)
        if self.progress is not None:
            self.progress(pt.p, len(self.points))

    # -- test functions -----------------------------------------------------------------
    @staticmethod
    def tests(pt: Point):
        mu = pt.mu
        pd = float(np.prod(mu + 1.0).real)
        fold = float(np.prod(mu - 1.0).real)
        ns = int(np.sum((np.abs(mu.imag) > 1e-9 * np.abs(mu)) & (np.abs(mu) > 1.0)))
        return pd, fold, ns

    def _detect(self, prob, a: Point, b: Point, x, ps, t, ds) -> bool:
        """Locate what changed between consecutive points a and b; True if the run
        switched onto another branch (and followed it) or must stop.

        Where the crossings of some surface per orbit differ (an event surface, or the
        edge of an envelope gear's lock and clip episodes), the orbit grazed it: the
        map is not smooth there and its multipliers jump, so the smooth test functions
        are not read across it (the jump is reported with the grazing)."""
        if self._grazed(prob, a, b):
            self._locate_grazing(prob, a, b, x, ps, t, ds)
            return False
        ta, tb = self.tests(a), self.tests(b)
        if ta[2] != tb[2]:
            self._locate(prob, NS, lambda pt: self._ns_value(pt), a, x, ps, t, ds)
        if np.sign(ta[1]) != np.sign(tb[1]):
            kind = FOLD if np.sign(a.tangent[-1]) != np.sign(b.tangent[-1]) else BP
            self._locate(prob, kind, lambda pt: self.tests(pt)[1], a, x, ps, t, ds)
        if np.sign(ta[0]) != np.sign(tb[0]):
            sp = self._locate(prob, PD, lambda pt: self.tests(pt)[0], a, x, ps, t, ds)
            if self.switch and sp is not None:
                if 2 * prob.period > self.max_period:
                    self.stopped = (f"a period doubling to {2 * prob.period}P at {prob.param} "
                                    f"= {sp.p:.8g}, beyond max_period = {self.max_period}")
                    return True
                return self._switch(prob, sp, b)
        return False

    @staticmethod
    def _grazed(prob, a: Point, b: Point) -> bool:
        """Whether the orbit grazed an event surface between a and b: its crossings per
        orbit changed. (The envelope gear's lock and clip edges are counted too, but not
        read here: one-step clip episodes come and go from one parameter value to the
        next without a jump in the map's derivative. Nor are the located envelope
        gear's: where a lock episode begins to touch an envelope, the anchor reset there
        shifts the locked force after it by the touch's depth, a corner of the map, but
        while the gears ring locked such touches come and go between most pairs of
        points, and the corners are mostly small. Where a multiplier does jump across
        -1 or +1, the located bifurcation says so and names the surfaces whose crossings
        changed.)"""
        return not np.array_equal(_jumping(prob, a.surfaces[0]), _jumping(prob, b.surfaces[0]))

    @staticmethod
    def _ns_value(pt):
        mu = pt.mu
        cx = np.abs(mu.imag) > 1e-9 * np.abs(mu)
        if not cx.any():
            return -1.0
        return float(np.abs(mu[cx]).max() - 1.0)

    def _on_arc(self, prob, x, ps, t, sigma, branch, ds):
        """The branch point at arclength sigma from (x, ps) along t, in a step ds: as in
        the step itself, a landing farther than ``max_jump * ds`` from the prediction is
        another orbit's (near a second fold of an S-shaped piece it is the first fold's),
        and none is found there."""
        q = len(x)
        x_pred = x + sigma * t[:q]
        ps_pred = ps + sigma * t[q]
        try:
            res = self.correct(prob, x_pred.copy(), ps_pred, t, x_pred, ps_pred)
        except _Diverged:
            return None
        if res is None or self._off_branch(res, x_pred, ps_pred, ds):
            return None
        return self.point(res[0] * prob.zscale, self._p(prob, res[1]), branch, prob)

    def _locate(self, prob, kind, value, a, x, ps, t, ds, b=None, detail=None):
        """Illinois regula falsi on the test function along the arclength, until the
        bracket is within ``locate_tol`` in the parameter (the arclength, which bounds
        the parameter's change, is what is narrowed)."""
        lo, hi = 0.0, ds
        plo = a
        phi = b if b is not None else self._on_arc(prob, x, ps, t, hi, a.branch, ds)
        if phi is None:
            self.unlocated.append(
                f"{kind} after {prob.param} = {a.p:.8g}: the test function changed sign, but"
                " no orbit was found again at the step's end on the arc: not located")
            return None
        flo, fhi = value(plo), value(phi)
        if np.sign(flo) == np.sign(fhi):  # the orbit found again at b's place is another
            self.unlocated.append(
                f"{kind} between {prob.param} = {a.p:.8g} and {phi.p:.8g}: the test function"
                f" changed sign from one branch point to the next but not between {a.p:.8g}"
                " and the orbit found again on the arc there (the branch jumps): not located")
            return None
        side = 0
        for _ in range(60):
            if abs(hi - lo) * prob.pscale <= self.locate_tol \
                    or abs(phi.p - plo.p) <= 0.1 * self.locate_tol and kind != FOLD:
                break
            mid = hi - fhi * (hi - lo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
            if not (lo < mid < hi):
                mid = 0.5 * (lo + hi)
            c = self._on_arc(prob, x, ps, t, mid, a.branch, ds)
            if c is None:  # no orbit found there (next to a grazing): narrow from above
                hi = mid
                side = 0
                continue
            fc = value(c)
            if np.sign(fc) == np.sign(fhi):
                hi, phi, fhi = mid, c, fc
                if side == 1:
                    flo *= 0.5
                side = 1
            else:
                lo, plo, flo = mid, c, fc
                if side == -1:
                    fhi *= 0.5
                side = -1
        what = detail(plo, phi) if detail else _describe(kind, plo, phi)
        if JUMPS in what:
            what += _changed(prob, plo, phi)
        if abs(phi.p - plo.p) > self.locate_tol:  # no orbit found on the arc nearer phi
            self.unlocated.append(
                f"{kind} between {prob.param} = {min(plo.p, phi.p):.8g} and "
                f"{max(plo.p, phi.p):.8g}: no orbit found on the arc between them nearer "
                f"the second (the branch jumps or grazes there; {what}): not located to "
                f"{self.locate_tol:g}")
            return None
        vlo, vhi = value(plo), value(phi)
        best = plo if abs(vlo) <= abs(vhi) else phi
        w = vlo / (vlo - vhi) if vlo != vhi else 0.5
        p_at = plo.p + (phi.p - plo.p) * min(max(w, 0.0), 1.0)
        text = what + f"; bracket {min(plo.p, phi.p):.10g} .. {max(plo.p, phi.p):.10g}"
        sp = Special(kind, p_at, prob.period, a.branch, len(self.points) - 2, text,
                     best.z, best.mu)
        self.special.append(sp)
        return sp

    def _locate_grazing(self, prob, a, b, x, ps, t, ds):
        """The surface whose crossings differ between a and b: where it is not crossed
        its smallest inside margin along the orbit, where it is its slowest crossing
        rate (negated), both going to zero at the grazing; located by regula falsi."""
        ca, cb = _jumping(prob, a.surfaces[0]), _jumping(prob, b.surfaces[0])
        key = np.unravel_index(int(np.argmax(np.abs(cb - ca))), ca.shape)
        names = prob.model.chain.elements

        def value(pt):
            count, margin, rate = pt.surfaces[(slice(None),) + key]
            return float(margin) if count == 0 else -float(rate)

        def detail(lo, hi):
            def mus(pt):
                return ", ".join(f"{abs(m):.3g}" for m in pt.mu[:2])
            n_lo, n_hi = (int(pt.surfaces[(0,) + key]) for pt in (lo, hi))
            crossed = hi if n_hi > n_lo else lo
            if key[1] == CLIP_SLOT:
                where = f"the {'lock-to-clip' if key[2] == 0 else 'clip-to-lock'} edge"
            elif names[key[0]].kind == el.ENVELOPE_LOCATED:
                where = LOCATED_EDGES.get((key[1], key[2]), f"surface {key[2]} of branch {key[1]}")
            else:
                where = f"surface {key[2]} of branch {key[1]}"
            return (f"element {names[key[0]].name}, {where}: "
                    f"its crossings per orbit {n_lo} -> {n_hi}, slowest crossing "
                    f"{float(crossed.surfaces[(2,) + key]):.3g} (units of g per s); "
                    f"|multipliers| {mus(lo)} -> {mus(hi)}")

        return self._locate(prob, GRAZING, value, a, x, ps, t, ds, b=b, detail=detail)

    # -- branch switching at a period doubling -----------------------------------------------
    def _switch(self, prob, sp: Special, beyond: Point) -> bool:
        """Shoot the doubled orbit just past the doubling, from the critical point pushed
        along the eigenvector of the multiplier -1, and follow its branch."""
        M = self.point(sp.z, sp.p, 0, prob).M
        w, v = np.linalg.eig(M)
        vec = np.real(v[:, int(np.argmin(np.abs(w + 1.0)))])
        vec /= np.abs(vec / prob.zscale).max()
        two = _Problem(prob.model, prob.param, 2 * prob.period, prob.nper, prob.phi0,
                       prob.u_bound, prob.zscale, prob.pscale)
        off = max(20 * self.locate_tol, 1e-4 * prob.pscale)
        for side in (1.0, -1.0):  # past the doubling first (supercritical), then before it
            p = sp.p + side * self.direction * off
            for amp in (1e-3, 1e-2, 3e-2):
                z = self._doubled(two, p, sp.z + amp * vec)
                if z is None:
                    continue
                # the doubled branch heads the way the run was going
                q = len(z)
                t0 = np.zeros(q + 1)
                t0[q] = self.direction
                branch = self.points[-1].branch + 1
                kept = len(self.points), len(self.special), len(self.unlocated), sp.detail
                sp.detail += f"; switched onto the {two.period}P branch at {prob.param} = {p:.8g}"
                self.origin[branch] = "switch"
                self.follow(z, branch, two, p0=p, t0=t0)
                if self.origin.get(branch) != "closed":
                    return True
                # next to a nonsmooth doubling Newton can land on a "doubled" orbit
                # within 1e-5 of the critical one, which is the kP orbit again a step
                # farther on: forget that branch and take the next push
                del self.points[kept[0]:], self.special[kept[1]:], self.unlocated[kept[2]:]
                sp.detail, self.stopped = kept[3], ""
        sp.detail += ("; no doubled orbit found next to it" + (
            " (the multiplier jumps across -1: a nonsmooth doubling need have none)"
            if JUMPS in sp.detail else " (subcritical?)"))
        return False

    def _doubled(self, two, p, z0):
        """The ``two.period``-P orbit at ``p`` that Newton reaches from ``z0``, or None
        where it does not converge or reaches an orbit of a shorter period."""
        from .periodic import _newton

        S = two.setup(p)
        try:
            z = _newton(S, z0, two.period, min(self.tol, 1e-10), 30)[0]
        except HeavyhaulError:
            return None
        return z if _least_period(S.strobe(z, two.period), MERGED, two.zscale) == two.period \
            else None

    # -- the mirror ------------------------------------------------------------------------
    def _mirrors(self):
        """Each point's mirror image ``-z(t0 + T/2)`` and asymmetry; and for each located
        bifurcation the earlier one of the same kind, at the same parameter to ten
        ``locate_tol``, whose orbit is this one's mirror image (within 1e-2, scaled, and
        ten times nearer the image than the orbit itself; -1: none). Where the flow is
        odd a branch can pass an orbit and later its mirror image, whose multipliers are the
        same: their bifurcations are located twice, at one parameter value."""
        prob = self.prob
        images, asym = [], []
        for pt in self.points:
            S = prob.setup(pt.p)
            images.append(po.mirror_image(S, pt.z))
            asym.append(po.asymmetry(S, pt.strobe, images[-1]))
        twin = [-1] * len(self.special)
        if not self.mirror_flow:
            return np.array(images), np.array(asym), twin
        orbits = []
        for sp in self.special:
            if sp.z is None:
                orbits.append(None)
                continue
            S = prob.setup(sp.p)
            orbits.append((S, S.strobe(sp.z, sp.period), po.mirror_image(S, sp.z)))
        for i, (sp, oi) in enumerate(zip(self.special, orbits)):
            for j in range(i):
                oj, sj = orbits[j], self.special[j]
                if (oi is None or oj is None or sj.kind != sp.kind or sj.period != sp.period
                        or abs(sj.p - sp.p) > 10 * self.locate_tol):
                    continue
                S, strobe, image = oi
                near = po.asymmetry(S, oj[1], image)  # j's orbit from i's mirror image
                if near <= 1e-2 and near < 0.1 * po.asymmetry(S, oj[1], sp.z):  # not i itself
                    twin[i] = j
                    sp.detail += (f"; on the mirror image of the orbit of the {sj.kind} "
                                  f"located at {prob.param} = {sj.p:.8g} (same multipliers)")
                    break
        return np.array(images), np.array(asym), twin

    # -- result ------------------------------------------------------------------------------
    def dataset(self):
        import xarray as xr

        from .. import __version__

        prob = self.prob
        pts = self.points
        q = max(len(pt.z) for pt in pts)
        nmu = max(len(pt.mu) for pt in pts)
        nk = max(pt.period for pt in pts)
        Z = np.full((len(pts), nk, q), np.nan)
        MU = np.full((len(pts), nmu), np.nan, dtype=complex)
        for i, pt in enumerate(pts):
            Z[i, :pt.period, :len(pt.z)] = pt.strobe
            MU[i, :len(pt.mu)] = pt.mu
        unit, doc = prob.model.param_info(prob.param)
        S0 = prob.setup(pts[0].p)
        images, asym, twin = self._mirrors()
        sp = self.special
        ds = xr.Dataset(
            {"param": ("point", [pt.p for pt in pts], {"units": unit, "long_name": doc}),
             "strobe": (("point", "k", "state"), Z,
                        {"long_name": "the orbit's strobe points (nan beyond its period)"}),
             "multiplier_re": (("point", "j"), MU.real),
             "multiplier_im": (("point", "j"), MU.imag),
             "multiplier_abs": (("point", "j"), np.abs(MU)),
             "stable": ("point", np.array([np.abs(pt.mu).max() < 1.0 for pt in pts])),
             "period": ("point", np.array([pt.period for pt in pts])),
             "branch": ("point", np.array([pt.branch for pt in pts])),
             "events": ("point", np.array([pt.events for pt in pts]),
                        {"long_name": "switching events per orbit"}),
             "slowest_crossing": ("point", np.array([pt.slowest for pt in pts]),
                                  {"long_name": "slowest crossing of a switching surface "
                                                "(m/s for a contact edge)"}),
             "chatter_steps": ("point", np.array([pt.chatter for pt in pts])),
             "asymmetry": ("point", asym,
                           {"long_name": "scaled distance from the orbit's mirror image "
                                         "-z(t + T/2) to the orbit (0: symmetric)"}),
             "mirror_strobe": (("point", "state"), images[:, :q],
                               {"long_name": "strobe point of the orbit's mirror image"}),
             "special_mirror": ("special", np.array(twin, dtype=int),
                                {"long_name": "the earlier bifurcation whose orbit is this "
                                              "one's mirror image (-1: none)"}),
             "special_kind": ("special", np.array([s.kind for s in sp], dtype=object)),
             "special_param": ("special", np.array([s.p for s in sp], dtype=float),
                               {"units": unit}),
             "special_period": ("special", np.array([s.period for s in sp], dtype=int)),
             "special_detail": ("special", np.array([s.detail for s in sp], dtype=object)),
             "special_point": ("special", np.array([s.index for s in sp], dtype=int),
                               {"long_name": "the branch point it follows (it lies between "
                                             "that point and the next)"})},
            coords={"state": ("state", S0.names[:q])})
        named = {}
        for i, pt in enumerate(pts):  # the model's outputs at each point's strobe points
            S = prob.setup(pt.p)
            out = S.model.outputs(S.npre * S.h + np.arange(pt.period) * S.T, pt.strobe)
            for v in out.data_vars:
                if v in ("q", "qdot"):
                    continue
                if v not in named:
                    named[v] = (np.full((len(pts), nk), np.nan), out[v].attrs)
                named[v][0][i, :pt.period] = out[v].values
        for v, (vals, attrs) in named.items():
            ds[f"strobe_{v}"] = (("point", "k"), vals, attrs)
        ds.attrs.update(param=prob.param, start=self.start, stop=self.stop,
                        steps_per_period=prob.nper, phi0=prob.phi0, locate_tol=self.locate_tol,
                        tol=self.tol, max_jump=self.max_jump, stopped=self.stopped,
                        mirror_flow=int(self.mirror_flow),
                        preset=prob.model.name,
                        unlocated="\n".join(self.unlocated),
                        heavyhaul_version=__version__, **prob.model.attrs())
        return ds


def symmetry_summary(br) -> str:
    """One line on the branch's orbits and the mirror (z -> -z half a period on)."""
    if not br.attrs.get("mirror_flow", 0):
        return "the flow is not odd along the branch: no orbit has a mirror image"
    sym = br["asymmetry"].values <= po.SYMMETRIC_TOL
    p = br["param"].values
    runs, i = [], 0
    while i < len(sym):
        if sym[i]:
            j = i
            while j + 1 < len(sym) and sym[j + 1]:
                j += 1
            runs.append(f"{p[i]:.6g}" if i == j else f"{p[i]:.6g} to {p[j]:.6g}")
            i = j
        i += 1
    where = f" ({br.attrs['param']} = {', '.join(runs)})" if runs else ""
    return (f"the flow is odd (z -> -z half a period on): {int(sym.sum())} of {len(sym)} points "
            f"are symmetric orbits{where}, the others one of a mirror pair")


def _describe(kind, lo: Point, hi: Point) -> str:
    """The critical multiplier on either side of the located bracket. A multiplier that
    jumps across -1 or +1 instead of passing it (more than 1e-3 between the bracket's
    ends) is a nonsmooth bifurcation and is called so.

    The multiplier shown is the one that crosses: on the side with more real multipliers
    beyond the target (below -1, above +1) one of those, on the other side one of the
    rest, each the one that changed most across the bracket for its distance from the
    target (the others barely move over a located bracket). The one nearest the target
    on both sides was, for a jump from beyond to far inside at an 8P orbit whose other
    multipliers are all near 0, a multiplier near 0: "-0.000000 -> -0.000000"."""
    def real(pt):
        return pt.mu.real[np.abs(pt.mu.imag) <= 1e-9 * np.abs(pt.mu)]

    def beyond(r, target):
        return r < target if target < 0 else r > target

    def crossing(pt, other, target, out):
        r = real(pt)
        pool = r[beyond(r, target) == out]
        if pool.size == 0:  # no real multiplier on that side of the target
            pool = pt.mu.real
        change = np.abs(pool[:, None] - other.mu[None, :]).min(axis=1)
        return pool[int(np.argmax(change / (np.abs(pool - target) + 1e-12)))]

    if kind in (PD, FOLD, BP):
        target = -1.0 if kind == PD else 1.0
        out = beyond(real(lo), target).sum() > beyond(real(hi), target).sum()
        a, b = crossing(lo, hi, target, out), crossing(hi, lo, target, not out)
        text = f"multiplier {a:+.6f} -> {b:+.6f} (through {target:+.0f})"
        if abs(a - b) > 1e-3:
            text += JUMPS
        return text
    if kind == NS:
        def pair(pt):
            mu = pt.mu
            cx = np.abs(mu.imag) > 1e-9 * np.abs(mu)
            j = int(np.argmax(np.where(cx, np.abs(mu), -1)))
            return f"{abs(mu[j]):.6f} exp(+-i {abs(np.angle(mu[j])):.4f})"
        return f"multipliers {pair(lo)} -> {pair(hi)} (through the unit circle)"
    return ""

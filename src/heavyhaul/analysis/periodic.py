"""Periodic orbits of the forced chain: the monodromy matrix, shooting, Floquet multipliers.

The stroboscopic map ``P`` takes the state ``z = [y, s]`` (mechanical state and element
states) at the forcing phase ``phi0`` to the state one forcing period later, by the
event-aware RK4 steps of the sections (:mod:`heavyhaul.integrate.variational`). An
``nP`` orbit is a fixed point of ``P^n``; its **monodromy matrix** ``M = dP^n/dz`` comes
from the variational equations with the saltation matrix at every event, so it is the
derivative of the nonsmooth flow, impacts and branch switches included. Its eigenvalues
are the orbit's **Floquet multipliers**: the orbit is stable when all lie inside the unit
circle, and ``ln|mu_max| / (n T)`` is the largest Lyapunov exponent of a stable orbit
(the twin-trajectory exponent of :func:`heavyhaul.orbit_diagram` converges to it).

**Shooting** finds the orbit by Newton's method on ``P^n(z) - z = 0``, from a guess (by
default the state a simulation reaches after ``transient`` periods): it converges to
unstable orbits too, which no simulation shows. The map is non-autonomous (the phase is
fixed by the forcing), so no phase condition is needed.

Units: SI (m, m/s; the envelope gear's force state in N); times in s.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import HeavyhaulError, ModelWarning, ParameterError
from ..model import Model, as_model

STABLE, UNSTABLE = "stable", "unstable"


@dataclass(frozen=True)
class Flow:
    """The stroboscopic map at one state: where it goes, its derivative and the run's events.

    ``z``: the state after the run (``[y, s]``); ``matrix``: ``dz/dz0`` (None without the
    tangent); ``events``: switching-surface crossings; ``chatter``: steps where the sharp
    switch chattered (the derivative there is not that of a sliding flow);
    ``slowest_crossing``: ``(|dg/dt|, t, element, surface)`` of the slowest crossing, the
    distance from a grazing (0 there: no derivative)."""

    z: np.ndarray
    matrix: np.ndarray | None
    events: int
    chatter: int
    slowest_crossing: tuple[float, float, int, int]
    status: int
    steps: int
    t: float  # time at the end (or where the status was set), s
    surfaces: np.ndarray | None = None  # per (element, branch, surface): crossings, margin, rate
    log_volume: float = 0.0  # log of the mechanical phase volume's growth over the run
    log_saltation: float = 0.0  # the events' share of it


class Setup:
    """A model's stroboscopic map: packed chain, step and phase on its step grid."""

    def __init__(self, model: Model, steps_per_period=None, phi0: float = 0.0,
                 u_bound: float = 1.0):
        from ..integrate.step import default_step

        self.model = model = as_model(model)
        if not (isinstance(phi0, (int, float)) and math.isfinite(phi0)):
            raise ParameterError("phi0", "must be a finite phase in rad", phi0, "e.g. phi0=0")
        if not (isinstance(u_bound, (int, float)) and u_bound > 0 and math.isfinite(u_bound)):
            raise ParameterError("u_bound", "must be a finite number > 0", u_bound,
                                 "e.g. u_bound=1.0 (m)")
        self.T = 2 * math.pi / model.omega
        if steps_per_period is None:
            steps_per_period = round(self.T / default_step(model.chain, model.drive))
        if not (isinstance(steps_per_period, (int, np.integer)) and steps_per_period >= 4):
            raise ParameterError("steps_per_period", "must be an integer >= 4", steps_per_period,
                                 "e.g. steps_per_period=20000")
        self.nper = int(steps_per_period)
        self.h = self.T / self.nper
        self.npre = int(round((phi0 % (2 * math.pi)) / (2 * math.pi) * self.nper))
        self.phi0 = phi0
        self.u_bound = float(u_bound)
        self.pk = model.chain.pack()
        self.ch = self.pk.kernel()
        self.m = 2 * model.chain.n
        self.q = self.m + int(self.pk.n_state)
        self.names = ([f"q_{i}" for i in range(model.chain.n)]
                      + [f"qdot_{i}" for i in range(model.chain.n)]
                      + [f"s_{i}" for i in range(self.q - self.m)])

    def start(self, x0=None) -> np.ndarray:
        """``z`` of the model's initial state (element states unset: nan)."""
        return np.concatenate([self.model.initial(x0), self.pk.state0()])

    def settle(self, z, transient: int) -> np.ndarray:
        """The state at the strobe phase after ``transient`` periods from ``z`` at t = 0
        (as the orbit diagram's run reaches its first strobe point)."""
        fl = self.run(z, transient + self.npre / self.nper, tangent=False, step0=0)[0]
        return self.checked(fl, "the transient").z

    def run(self, z, periods: float, *, tangent: bool = True, every: int = 0,
            step0: int | None = None, V0=None) -> tuple[Flow, np.ndarray]:
        """The flow over ``periods`` forcing periods from ``z`` at the strobe phase (step
        ``step0``, default the phase's); rows saved every ``every`` steps."""
        from ..integrate import variational as V

        z = np.array(z, dtype=np.float64)
        if z.shape != (self.q,):
            raise ParameterError("z", f"must hold {self.q} numbers (state {', '.join(self.names)})",
                                 list(np.atleast_1d(z)), "pass a state of the model's size")
        n_steps = int(round(periods * self.nper))
        step0 = self.npre if step0 is None else int(step0)
        Vm = (np.eye(self.q) if V0 is None else np.array(V0, dtype=np.float64, order="C")) \
            if tangent else np.empty((self.q, 0))
        rows = np.full((n_steps // every if every else 0, self.q), np.nan)
        info = np.zeros(V.INFO_SIZE)
        stat = np.zeros(5, dtype=np.int64)
        surf = np.zeros((3, len(self.pk.kind), V.MAX_MODES, V.MAX_SWITCHES))
        V.flow(z, step0, self.h, n_steps, every, self.ch, Vm,
               self.u_bound, rows, info, stat, surf)
        fl = Flow(z, Vm if tangent else None, int(stat[3]), int(stat[4]),
                  (float(info[0]), float(info[1]), int(info[2]), int(info[3])), int(stat[0]),
                  int(stat[2]), (step0 + int(stat[2])) * self.h, surf,
                  float(info[V.I_DIVERGENCE] + info[V.I_LOG_SALTATION]),
                  float(info[V.I_LOG_SALTATION]))
        return fl, rows

    def strobe(self, z, n: int) -> np.ndarray:
        """The n strobe points from ``z``: ``z`` and the state after each of n - 1
        periods (nan rows where the run stopped)."""
        rows = self.run(z, n, tangent=False, every=self.nper)[1]
        return np.vstack([np.asarray(z, dtype=np.float64)[None], rows[:-1]])

    def checked(self, fl: Flow, what: str) -> Flow:
        if fl.status != 0:
            t = fl.t
            why = "a non-finite state" if fl.status == 1 else \
                f"an elongation beyond u_bound = {self.u_bound} m"
            raise HeavyhaulError(f"{what}: the integration reached {why} at t = {t:.6g} s "
                                 f"(step {fl.steps}); the orbit guess is too far off, or the "
                                 "motion diverges at these parameters")
        return fl


def flow_map(model, z=None, *, periods: int = 1, steps_per_period=None, phi0: float = 0.0,
             tangent: bool = True, u_bound: float = 1.0) -> Flow:
    """``P^periods`` at ``z`` (default: the model's initial state) and its derivative.

    >>> import heavyhaul as hh
    >>> fl = hh.flow_map("paper", periods=1)                        # doctest: +SKIP
    >>> fl.matrix.shape, fl.events                                  # doctest: +SKIP
    ((4, 4), 85)
    """
    S = Setup(model, steps_per_period, phi0, u_bound)
    z = S.start() if z is None else z
    return S.checked(S.run(z, periods, tangent=tangent)[0], "flow_map")


def finite_difference_matrix(model, z, *, periods: int = 1, steps_per_period=None,
                             phi0: float = 0.0, rel: float = 1e-6, one_sided: bool = False,
                             u_bound: float = 1.0) -> np.ndarray:
    """``dP^periods/dz`` by central differences of the flow (2 q + 1 runs; a coordinate's
    step is ``rel`` times its typical size), or forward differences with ``one_sided``
    (q + 1 runs): the check of the variational equations. Forward differences are the
    check where the map has a kink at ``z`` itself: the envelope gear sliding on an
    envelope at the strobe (its committed force lies on the clip), where the tangent is
    the derivative for perturbations into the locked band."""
    S = Setup(model, steps_per_period, phi0, u_bound)
    z = np.asarray(z, dtype=np.float64)
    scale = _scales(S, z)
    M = np.empty((S.q, S.q))
    if one_sided:
        base = S.checked(S.run(z, periods, tangent=False)[0], "finite differences").z
    for j in range(S.q):
        dz = np.zeros(S.q)
        dz[j] = rel * scale[j]
        hi = S.checked(S.run(z + dz, periods, tangent=False)[0], "finite differences").z
        if one_sided:
            M[:, j] = (hi - base) / dz[j]
            continue
        lo = S.checked(S.run(z - dz, periods, tangent=False)[0], "finite differences").z
        M[:, j] = (hi - lo) / (2 * dz[j])
    return M


def _scales(S: Setup, z) -> np.ndarray:
    """A typical size per coordinate: the largest displacement for every displacement,
    the largest velocity for every velocity; an element state as the length it stands
    for (the envelope gear's force over its locked stiffness, its elongation as one)."""
    from ..models import elements as el

    n = S.m // 2
    z = np.nan_to_num(np.asarray(z, dtype=np.float64))
    out = np.empty(S.q)
    out[:n] = xs = max(np.abs(z[:n]).max(), 1e-6)
    out[n:S.m] = max(np.abs(z[n:S.m]).max(), 1e-6)
    for e, (kind, so) in enumerate(zip(S.pk.kind, S.pk.soff)):
        if so < 0:
            continue
        fields = el.KINDS[kind].fields
        for i, name in enumerate(el.KINDS[kind].state):
            k = S.pk.p[S.pk.off[e] + fields.index("K_lock")] if name == "F" else 1.0
            out[S.m + so + i] = xs * k
    return out


# The mirror. The chain's force laws are odd in the elongations and rates, and so are its
# element states (the envelope gear's force and elongation), so with a zero-mean harmonic
# forcing the flow commutes with z -> -z, t -> t + T/2: the mirror image
# z'(t) = -z(t + T/2) of an orbit is an orbit too, with the same multipliers. An orbit is
# symmetric when it is its own mirror image, else one of a pair. Whether a model's flow
# commutes with the mirror is checked numerically on the orbit's own region (a bias, an
# asymmetric stop or an element state that is not odd breaks it).
SYMMETRIC, MIRROR_PAIR, NO_MIRROR = "symmetric", "one of a mirror pair", "no mirror symmetry"
# an asymmetry (scaled) at or below this is a symmetric orbit: Newton's tolerance on an
# even grid; on an odd one T/2 falls mid-step, the image is run on the half step's grid, and
# a symmetric orbit is off its image by the two grids' difference (1e-8 to 2e-7 on the
# paper preset's default grids)
SYMMETRIC_TOL = 1e-5
MIRROR_TOL = 1e-8  # the mirror check: |z_a + z_b| over two runs, scaled


def _half_grid(S: Setup) -> tuple[Setup, int]:
    """A grid with the strobe phase and the half period on it: ``S`` itself where its steps
    per period are even, else the grid of half its step (and the factor, 1 or 2)."""
    if S.nper % 2 == 0:
        return S, 1
    S2 = getattr(S, "_half", None)
    if S2 is None:
        S2 = S._half = Setup(S.model, 2 * S.nper, S.phi0, S.u_bound)
    return S2, 2


def mirror_image(S: Setup, z) -> np.ndarray:
    """``-z(t0 + T/2)``: the strobe point of the mirror image of the orbit through ``z``."""
    S2, k = _half_grid(S)
    fl = S2.run(z, 0.5, tangent=False, step0=k * S.npre)[0]
    return -S2.checked(fl, "the mirror image").z


def commutes_with_mirror(S: Setup, z, periods: int = 1) -> bool:
    """Whether the flow over ``periods`` from ``z`` and from ``-z`` half a period later are
    mirror images (to ``MIRROR_TOL`` of the state's size)."""
    S2, k = _half_grid(S)
    a = S2.run(z, periods, tangent=False, step0=k * S.npre)[0]
    b = S2.run(-np.asarray(z, dtype=np.float64), periods, tangent=False,
               step0=k * S.npre + S2.nper // 2)[0]
    if a.status or b.status:
        return False
    return float(np.abs((a.z + b.z) / _scales(S, a.z)).max()) <= MIRROR_TOL


def asymmetry(S: Setup, strobe, image) -> float:
    """How far an orbit is from its mirror image: the smallest scaled distance from the
    image's strobe point to the orbit's strobe points (0: the orbit is symmetric)."""
    strobe = np.atleast_2d(strobe)
    sc = np.max([_scales(S, s) for s in (*strobe, image)], axis=0)  # the same for the pair
    return float(min(np.abs((image - s) / sc).max() for s in strobe))


def symmetry(equivariant: bool, asym: float) -> str:
    return NO_MIRROR if not equivariant else SYMMETRIC if asym <= SYMMETRIC_TOL else MIRROR_PAIR


def periodic_orbit(model, *, period: int = 1, guess=None, transient: int = 300,
                   steps_per_period=None, phi0: float = 0.0, x0=None, tol: float = 1e-10,
                   max_iter: int = 40, samples: int = 2000, u_bound: float = 1.0):
    """The ``period``-P orbit through the strobe phase ``phi0``, by shooting.

    Parameters
    ----------
    model
        a :class:`heavyhaul.Model`, or a preset's Params, name or mapping.
    period
        n of the nP orbit sought (forcing periods).
    guess
        a state ``[y, s]`` (or just ``y``) on or near the orbit at the strobe phase; by
        default the state a run from ``x0`` reaches after ``transient`` periods.
    steps_per_period, phi0
        the RK4 grid (default from the step rule) and the strobe phase (rad, on the grid),
        as :func:`heavyhaul.orbit_diagram` takes them.
    tol
        Newton stops when ``|P^n(z) - z|`` is below ``tol`` times the state's size in
        each of displacements and velocities.
    samples
        points per period of the returned trajectory.

    Returns
    -------
    xarray.Dataset with ``strobe`` (the n strobe points, ``k`` x ``state``),
    ``multiplier_re``/``multiplier_im`` and ``multiplier_abs`` (Floquet multipliers of
    the n-period map, largest first), ``monodromy``, ``trajectory`` over the n periods
    (``t`` x ``state``); attrs ``stability``, ``minimal_period`` (k of a kP orbit found by
    an nP search, k dividing n), ``floquet_exponent`` (``ln|mu_max|/(nT)``,
    1/s), ``symmetry`` (``symmetric``: the orbit is its own mirror image
    ``-z(t + T/2)``; ``one of a mirror pair``: the flow is odd and the image, whose strobe
    point is ``mirror_strobe``, is another orbit with the same multipliers; ``no mirror
    symmetry``: the flow is not odd along the orbit), ``asymmetry`` (the scaled distance
    from the image to the orbit, 0 when symmetric), ``residual``, ``iterations``, ``events``, ``chatter_steps`` and
    ``slowest_crossing`` (m/s for a contact edge: near zero the orbit is close to a
    grazing, where the multipliers change abruptly).

    Raises
    ------
    HeavyhaulError
        when Newton does not converge (the message says how far it got and what to try).

    Examples
    --------
    >>> import heavyhaul as hh
    >>> ds = hh.periodic_orbit(hh.preset("paper", gear_model="envelope", omega=4.1,
    ...                        Cc=3790.0, **{"buffer.travel": 1.0}), transient=150)  # doctest: +SKIP
    >>> ds.attrs["stability"], ds["multiplier_re"].values[0]       # doctest: +SKIP
    ('unstable', -1.711...)
    """
    import xarray as xr

    from .. import __version__

    S = Setup(model, steps_per_period, phi0, u_bound)
    for name, v, lo, fix in (("period", period, 1, "e.g. period=2"),
                             ("transient", transient, 0, "e.g. transient=300"),
                             ("max_iter", max_iter, 1, "e.g. max_iter=40"),
                             ("samples", samples, 2, "e.g. samples=2000")):
        if not (isinstance(v, (int, np.integer)) and v >= lo):
            raise ParameterError(name, f"must be an integer >= {lo}", v, fix)
    if not (0 < tol < 1e-2):
        raise ParameterError("tol", "must lie in (0, 0.01)", tol, "e.g. tol=1e-10")
    if S.model.sharp_switch:
        warnings.warn("branch_switch = 'sharp': where the gear sticks the event step chatters "
                      "and the monodromy is that of the chattering map, not of a sliding flow "
                      "(the result's chatter_steps says whether it happened)", ModelWarning,
                      stacklevel=2)
    z = _guess(S, guess, x0, transient)
    z, M, fl, it, res = _newton(S, z, period, tol, max_iter)
    mu = np.linalg.eigvals(M)
    mu = mu[np.argsort(-np.abs(mu), kind="stable")]
    every = max(1, S.nper // samples)
    strobe = np.empty((period, S.q))
    traj = []
    zk = z.copy()
    for k in range(period):
        strobe[k] = zk
        f1, rows = S.run(zk, 1, tangent=False, every=every, step0=S.npre + k * S.nper)
        traj.append(rows)
        zk = f1.z
    traj = np.concatenate([z[None]] + traj)
    least = _least_period(strobe, tol * 100, _scales(S, z))
    image = mirror_image(S, z)
    asym, mirrored = asymmetry(S, strobe, image), commutes_with_mirror(S, z, period)
    t = (S.npre + np.arange(len(traj)) * every) * S.h
    mu_max = float(np.abs(mu[0]))
    ds = xr.Dataset(
        {"strobe": (("k", "state"), strobe, {"long_name": "the orbit's strobe points"}),
         "multiplier_re": ("j", mu.real, {"long_name": "Floquet multiplier, real part"}),
         "multiplier_im": ("j", mu.imag, {"long_name": "Floquet multiplier, imaginary part"}),
         "multiplier_abs": ("j", np.abs(mu), {"long_name": "|Floquet multiplier|"}),
         "monodromy": (("state", "state_0"), M,
                       {"long_name": f"derivative of the {period}-period strobe map"}),
         "trajectory": (("t", "state"), traj, {"long_name": "the orbit over its periods"}),
         "mirror_strobe": ("state", image, {"long_name": "strobe point of the mirror image "
                                            "-z(t + T/2) (an orbit too where the flow is odd)"})},
        coords={"state": ("state", S.names), "state_0": ("state_0", S.names),
                "t": ("t", t, {"units": "s"}), "k": ("k", np.arange(period))})
    named = S.model.outputs(t, traj)  # the model's observables along the orbit
    ds = ds.merge(named.drop_vars(["q", "qdot"]))
    strobe_named = S.model.outputs(S.npre * S.h + np.arange(period) * S.T, strobe)
    for v in strobe_named.data_vars:
        if v not in ("q", "qdot"):
            ds[f"strobe_{v}"] = ("k", strobe_named[v].values, strobe_named[v].attrs)
    ds.attrs.update(
        period=int(period), minimal_period=least, stability=STABLE if mu_max < 1.0 else UNSTABLE,
        floquet_exponent=math.log(mu_max) / (period * S.T) if mu_max > 0 else -math.inf,
        residual=res, iterations=it, events=fl.events, chatter_steps=fl.chatter,
        slowest_crossing=fl.slowest_crossing[0], slowest_crossing_t=fl.slowest_crossing[1],
        slowest_crossing_element=fl.slowest_crossing[2], asymmetry=asym,
        symmetry=symmetry(mirrored, asym), steps_per_period=S.nper,
        dt=S.h, phi0=phi0, omega=S.model.omega, preset=S.model.name,
        heavyhaul_version=__version__,
        **S.model.attrs())
    return ds


def _least_period(strobe, tol, scale) -> int:
    """The least k dividing n with the strobe points repeating after k to ``tol`` of each
    coordinate's ``scale`` (:func:`_scales`; an nP search that lands on a kP orbit, k | n,
    says so). Before 2026-12-22 the test was against ``tol`` times the largest coordinate,
    in whatever unit: with the envelope gear's force state (N) that let displacements
    differ by millimetres."""
    n = len(strobe)
    for k in range(1, n):
        if n % k == 0 and np.abs((strobe[k:] - strobe[:-k]) / scale).max() <= tol:
            return k
    return n


def _guess(S: Setup, guess, x0, transient) -> np.ndarray:
    if guess is not None:
        g = np.asarray(guess, dtype=np.float64).ravel()
        if g.shape == (S.m,):
            g = np.concatenate([g, S.pk.state0()])
        if g.shape != (S.q,) or not np.all(np.isfinite(g[:S.m])):
            raise ParameterError("guess", f"must be {S.m} (or {S.q}) finite numbers "
                                 f"({', '.join(S.names)})", list(g), "e.g. a strobe point of "
                                 "an orbit diagram, orbit_diagram(...)['strobe'][j, -1]")
        if np.isnan(g[S.m:]).any():  # element states as a run from rest would set them
            fl, _ = S.run(g, 0, tangent=False)
            g = fl.z
            S.guessed_state = True
        return g
    return S.settle(S.start(x0), transient)


def _newton(S: Setup, z, period, tol, max_iter):
    """Newton on ``P^n(z) - z`` with a backtracking line search on the scaled residual."""
    scale = _scales(S, z)

    def resid(zz):
        fl = S.run(zz, period)[0]
        if fl.status != 0:
            return fl, np.full(S.q, np.inf)
        return fl, (fl.z - zz) / scale

    fl, r = resid(z)
    S.checked(fl, "shooting")
    norm = float(np.abs(r).max())
    if norm <= tol:
        return z, fl.matrix, fl, 0, norm
    it = 0
    for it in range(1, max_iter + 1):
        A = fl.matrix - np.eye(S.q)
        try:
            dz = -np.linalg.solve(A, r * scale)
        except np.linalg.LinAlgError:
            raise HeavyhaulError("shooting: P^n - I is singular (a multiplier is 1: a fold "
                                 "or a continuum of orbits); try another period or parameter "
                                 "value") from None
        lam = 1.0
        for _ in range(12):
            fl2, r2 = resid(z + lam * dz)
            n2 = float(np.abs(r2).max())
            if n2 < norm or n2 <= tol:
                break
            lam *= 0.5
        else:
            break
        z, fl, r, norm = z + lam * dz, fl2, r2, n2
        if norm <= tol:
            return z, fl.matrix, fl, it, norm
    hint = ("; the guess gave no element states, so the envelope gear's force was set as "
            "from rest: give [y, s] (an orbit diagram's state_end with its "
            "element_state_end)") if getattr(S, "guessed_state", False) else ""
    raise HeavyhaulError(f"shooting for a {period}P orbit did not converge: residual {norm:.3g} "
                         f"(of the state's size) after {it} iterations, target {tol:g}; give a "
                         "better guess (a strobe point of the orbit diagram at this value, or "
                         f"more transient periods), or another period{hint}")

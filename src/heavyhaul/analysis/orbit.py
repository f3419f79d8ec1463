"""Orbit diagrams: section points over a swept parameter, with labels of the motion.

For every value of the swept parameter the system is integrated for
``transient`` forcing periods and then ``record`` more; the stroboscopic and
impact sections of the record, the largest Lyapunov exponent and a label
(``nP``, quasi-periodic, chaotic, diverged) come back as one xarray Dataset.
Any numeric parameter of any preset can be swept. A brute-force diagram like
this is an *orbit diagram*; continuation of periodic orbits is separate work.
"""

from __future__ import annotations

import math
import warnings
from typing import Callable, Sequence

import numpy as np

from .. import __version__
from ..errors import CoarseStepWarning, ModelWarning, ParameterError
from ..integrate import kernels as K
from ..integrate import lanes as LN
from ..integrate import sections as S
from ..integrate._cache import note_compiling
from ..integrate.step import (RK4_STABILITY, blend_rate_at, check_count, check_step as step_check,
                              default_step)
from ..model import Model, as_model
from ..sweep.local import run_points
from ..sweep.resume import resume_into
from ..models.elements import HARMONIC

SECTIONS = ("strobe", "impact")
# lane blocks where the points allow (heavyhaul.integrate.lanes), else one point at a
# time: "scalar" the plain-RK4 accelerator where it applies, "core" the generic kernel
KERNELS = ("lanes", "scalar", "core")
DEVICES = ("auto", "cpu", "cuda")
SEEDS = ("fixed", "continue")
LABEL_DIVERGED, LABEL_QP, LABEL_CHAOS, LABEL_UNRESOLVED, LABEL_APERIODIC, LABEL_NONE = (
    -1, -2, -3, -4, -5, 0)
LABELS = {LABEL_DIVERGED: "diverged", LABEL_QP: "quasi-periodic", LABEL_CHAOS: "chaotic",
          LABEL_UNRESOLVED: "unresolved", LABEL_APERIODIC: "aperiodic",
          LABEL_NONE: "not computed"}


def label_text(period: int) -> str:
    """``nP``, or quasi-periodic, chaotic, unresolved (aperiodic record but a clearly
    negative exponent: a period above ``max_period`` or a transient still decaying),
    aperiodic (no exponent computed to tell chaos from quasi-periodicity), diverged,
    not computed."""
    return LABELS.get(int(period), f"{int(period)}P")


def find_period(points: np.ndarray, tol: float, max_period: int) -> int:
    """Smallest P <= max_period with x[k+P] = x[k] (within ``tol`` of the state's size).

    ``points`` is (n, m) stroboscopic states. Returns 0 if none.
    """
    n = len(points)
    scale = max(float(np.abs(points).max()), 1e-300)
    for P in range(1, min(max_period, n - 1) + 1):
        if np.abs(points[P:] - points[:-P]).max() <= tol * scale:
            return P
    return 0


def classify(strobe: np.ndarray, lam: float, T: float, tol: float, max_period: int,
             lyap_tol: float) -> int:
    """The label code of one recorded trajectory (see :func:`label_text`).

    ``strobe``: (n, m) stroboscopic states; ``lam``: the largest exponent (1/s)
    or nan when none was computed; ``T``: the forcing period (s). Periodic if the
    strobe repeats (:func:`find_period`); else chaotic if ``lam*T > lyap_tol``,
    unresolved if ``lam*T < -lyap_tol``, quasi-periodic in between, aperiodic
    without an exponent.
    """
    per = find_period(strobe, tol, max_period)
    if per:
        return per
    if not np.isfinite(lam):
        return LABEL_APERIODIC  # without the exponent chaos is not told apart
    if lam * T > lyap_tol:
        return LABEL_CHAOS
    if lam * T < -lyap_tol:
        return LABEL_UNRESOLVED
    return LABEL_QP


def _check_int(name, v, lo, fix):
    if isinstance(v, bool) or not (isinstance(v, (int, np.integer)) and v >= lo):
        raise ParameterError(name, f"must be an integer >= {lo}", v, fix)


def _lane_min(v) -> int:
    """``lane_min`` checked (an integer >= 1), the lanes' default 16 where it is None."""
    if v is None:
        return LN.MIN_POINTS
    _check_int("lane_min", v, 1, "e.g. lane_min=4, or leave it out (16)")
    return int(v)


def orbit_diagram(params, param: str, values: Sequence[float], *, transient: int = 300,
                  record: int = 100, seed: str = "fixed", direction: str = "up",
                  integrator: str = "rk4_event", steps_per_period: int | None = None,
                  phi0: float = 0.0, x0=None, lyapunov: bool = True, d0: float = 1e-8,
                  tol: float = 1e-6, max_period: int = 32, lyap_tol: float = 0.02,
                  max_impacts_per_period: int = 16, u_bound: float = 1.0,
                  check_step: bool = False,
                  progress: Callable[[int, int], None] | None = None,
                  checkpoint: Callable[[xr.Dataset], None] | None = None,
                  resume: xr.Dataset | None = None, client=None,
                  kernel: str = "lanes", device: str = "auto",
                  rtol: float = 1e-7, lane_min: int | None = None) -> xr.Dataset:
    """Stroboscopic and impact sections, Lyapunov exponent and label per parameter value.

    Parameters
    ----------
    params
        a :class:`heavyhaul.Model`, or a preset's Params, name or mapping: the fixed
        parameters.
    param
        name of the swept numeric parameter (a preset's ``omega``, ``Ft``, ``Mv``,
        ``buffer.loading.xmax`` ...; a user model's ``element.field``, ``omega``, ``Ft``).
    values
        the values, in the units of the parameter.
    transient, record
        forcing periods discarded, then recorded.
    seed
        ``fixed`` (every point from ``x0``; points run in parallel) or
        ``continue`` (each point from the previous one's final state: follows an
        attractor, shows hysteresis; serial).
    direction
        ``up`` or ``down``: the order the values are visited in.
    integrator
        ``rk4_event``, ``rk4`` or ``dp5`` (adaptive Dormand-Prince 5(4) with event
        location, :mod:`heavyhaul.integrate.dp5`: its error control at ``rtol`` chooses
        every step; no ``steps_per_period``, no envelope gear, no sharp switch, no GPU,
        lanes or Dask: the points run on this machine's Numba threads; docs/integration.md).
    steps_per_period
        RK4 steps per forcing period, one for every point or one per point; default
        from :func:`heavyhaul.integrate.step.default_step` at each point. Not with dp5.
    rtol
        dp5's relative tolerance (``atol = 1e-3 rtol`` in m, m/s); ignored by rk4 and
        rk4_event.
    phi0
        forcing phase of the stroboscopic section (rad), rounded to the step grid (with
        dp5 exact: there is no grid).
    lyapunov, d0
        compute the largest Lyapunov exponent with a twin trajectory
        ``d0`` away (state units), renormalised every period.
    tol, max_period
        a period ``nP`` is found when the strobe points repeat after
        n periods within ``tol`` times the state's size, for n <= ``max_period``.
    lyap_tol
        an aperiodic point with ``lambda * T > lyap_tol`` is chaotic, else
        quasi-periodic.
    checkpoint
        called with the partial result after every batch (the CLI writes it
        to ``--out``, so that a killed sweep keeps its finished points).
    resume
        a partial result of the same sweep: its finished points are kept, the
        rest computed.
    client
        a ``distributed.Client``: with ``seed = "fixed"`` the points run as tasks
        on its workers (a few per task, one Numba thread per worker) instead of
        Numba threads here; results identical. Default: local, no server.
    kernel
        ``"lanes"`` (default): sweeps of at least 16 points run in SIMD lane blocks
        (:mod:`heavyhaul.integrate.lanes`, each lane with its own step; 2.8-2.9x the
        scalar sweep on the paper preset; a new chain structure compiles for 1-2
        minutes once). Points run one at a time where fewer than 16 share the
        parameters that choose a law's form (a gear's branch switch, the friction
        law). ``"scalar"``: one point at a time always; ``"core"``: the generic
        kernel only.
    lane_min
        with ``kernel = "lanes"``: the fewest points sharing a law's form that run on
        the lanes (default ``None``: 16, so that a few points do not wait for a lane
        module to compile). Lower it where that module is compiled already
        (``heavyhaul compile`` builds the paper preset's and the report's envelope
        gear's, with ``rk4_event``) and the points lie close in steps per period: a
        lane block costs about the same however few of its lanes hold points, and
        runs as long as its longest lane (docs/speed.md). The numbers differ from the
        scalar path's in their last bits.
    device
        ``"auto"`` (default): the CUDA path (:mod:`heavyhaul.integrate.gpu`, one GPU
        thread per point, float64) where numba-cuda finds a GPU and the points run
        from ``x0`` here (``seed = "fixed"``, no ``client``), else the CPU;
        ``"cuda"``: the GPU or an error; ``"cpu"``: never the GPU.
    check_step
        rerun every point at half the step and add ``label_half_step``,
        ``period_half_step`` and ``label_changed``: fixed-step RK4 on the stiff contact
        can manufacture periodicity at a coarse step; this says where. With dp5 the
        rerun is at half the tolerance (``rtol / 2``; ``attrs["check"]`` says which).
        With ``seed = "continue"`` (one core busy) and a second Numba thread, the rerun
        runs beside the first pass in another process, with the same numbers. With
        ``seed = "fixed"`` the rerun runs the Lyapunov twin only where the first label
        is chaotic, quasi-periodic or unresolved (``TWIN_LABELS``), which it needs to
        compare; elsewhere ``label_half_step`` says ``aperiodic`` for what would be one
        of those, and ``label_changed`` is the same.

    Returns
    -------
    xarray.Dataset over the swept parameter with ``strobe`` (period, state),
    ``impact_t``, ``impact_phase``, ``impact_state``, ``impact_side``,
    ``lyapunov`` (1/s), ``period`` (n of nP; -1 diverged, -2 quasi-periodic,
    -3 chaotic, -4 unresolved), ``label`` (:func:`label_text`), ``impacts_per_period``,
    ``dt`` and ``status``. With dp5 ``dt`` is the mean accepted step,
    ``steps_per_period`` the accepted steps per period, and ``steps_accepted``,
    ``steps_rejected``, ``events`` and ``rhs_evaluations`` count each point's work.

    Examples
    --------
    >>> import numpy as np, heavyhaul as hh
    >>> od = hh.orbit_diagram("paper", "omega", np.linspace(4, 6, 9), transient=30,
    ...                       record=30)                                  # doctest: +SKIP
    >>> list(od["label"].values), od["lyapunov"].values                  # doctest: +SKIP
    """
    model = as_model(params)
    values = model.sweep_values(param, values, "values", "e.g. values=numpy.linspace(4, 5.7, 400)")
    if seed not in SEEDS:
        raise ParameterError("seed", f"must be one of {', '.join(SEEDS)}", seed, "use seed='fixed'")
    if direction not in ("up", "down"):
        raise ParameterError("direction", "must be up or down", direction, "use direction='up'")
    if integrator not in K.METHODS:
        raise ParameterError("integrator", f"must be one of {', '.join(K.METHODS)}",
                             integrator, "use integrator='rk4_event'")
    dp = integrator == "dp5"
    if dp:
        _dp5_allowed(model, steps_per_period, rtol, client, device)
    kw = dict(transient=transient, record=record, seed=seed, direction=direction,
              integrator=integrator, phi0=phi0, x0=x0, lyapunov=lyapunov, d0=d0, tol=tol,
              max_period=max_period, lyap_tol=lyap_tol,
              max_impacts_per_period=max_impacts_per_period, u_bound=u_bound, kernel=kernel,
              device=device, rtol=float(rtol) if dp else None,
              lane_min=_lane_min(lane_min))
    beside = (_check_beside(model, param, values, steps_per_period, resume, kw)
              if check_step and seed == "continue" and not dp and client is None else None)
    try:
        ds = _orbit(model, param, values, steps_per_period, progress, checkpoint=checkpoint,
                    resume=resume, client=client, **kw)
    except BaseException:
        if beside is not None:
            beside.cancel()
        raise
    if check_step and ds.attrs["complete"]:
        if dp:  # the error control's own check: half the tolerance
            fine = _orbit(model, param, values, None, progress, client=client,
                          **{**kw, "rtol": kw["rtol"] / 2})
        else:
            nper = 2 * ds["steps_per_period"].values
            # run beside the first pass, unless that pass refined a step since it started
            fine = (beside.result(tuple(int(n) for n in nper), progress)
                    if beside is not None else None)
            if fine is None:
                fine = _half_step(model, param, values, nper, ds["period"].values, progress,
                                  client, kw)
        if not fine.attrs["complete"]:  # Ctrl-C in the check: the sweep is not finished
            ds.attrs["complete"] = 0
            return ds
        what = "half the tolerance" if dp else "half the step"
        ds["label_half_step"] = (param, fine["label"].values)
        ds["period_half_step"] = (param, fine["period"].values, fine["period"].attrs)
        ds["label_changed"] = (param, (fine["period"].values != ds["period"].values),
                               {"long_name": f"label differs at {what}"})
        ds.attrs["check_step"] = 1
        ds.attrs["check"] = "half tolerance" if dp else "half step"
    elif beside is not None:
        beside.cancel()
    return ds


# first-pass labels whose half-step check needs the exponent: the aperiodic ones it
# tells apart (any other first-pass label differs from every aperiodic one anyway)
TWIN_LABELS = (LABEL_QP, LABEL_CHAOS, LABEL_UNRESOLVED)


def _half_step(model, param, values, nper, period, progress, client, kw):
    """The half-step pass of ``check_step`` with points from x0: the Lyapunov twin runs
    only at the points whose first-pass label is one of ``TWIN_LABELS``. The check
    compares period codes, and a periodic or diverged first-pass label differs from
    every aperiodic code with or without the exponent, so ``label_changed`` is what a
    pass with the twin everywhere gives; ``label_half_step`` there says ``aperiodic``
    where that pass would say chaotic, quasi-periodic or unresolved. Where most points
    are periodic this is about a third of the check's work. The two groups keep the
    whole sweep's choice of kernel (lanes or one point at a time)."""
    import xarray as xr

    need = np.isin(period, TWIN_LABELS)
    values = np.asarray(values, dtype=np.float64).ravel()
    pk = model.at(param, float(values[0])).chain.pack()
    on_lanes = LN.takes(kw["kernel"], pk, K.METHODS[kw["integrator"]], len(values),
                        kw["lane_min"])
    if (kw["seed"] != "fixed" or not kw["lyapunov"] or client is not None
            or not _split_pays(int((~need).sum()), int(need.sum()), on_lanes)):
        return _orbit(model, param, values, nper, progress, client=client, **kw)
    lane_min = 1 if on_lanes else kw["lane_min"]
    label = np.empty(len(values), dtype=object)
    code = np.zeros(len(values), dtype=np.int64)
    complete, attrs, base = 1, {}, 0
    for idx, twin in ((np.flatnonzero(~need), False), (np.flatnonzero(need), True)):
        if idx.size == 0:
            continue
        part = _orbit(model, param, values[idx], nper[idx],
                      None if progress is None else
                      (lambda d, n, b=base: progress(b + d, len(values))),
                      client=client, **{**kw, "lyapunov": twin, "lane_min": lane_min})
        label[idx], code[idx] = part["label"].values, part["period"].values
        complete &= int(part.attrs["complete"])
        attrs = part["period"].attrs
        base += idx.size
        if not complete:  # Ctrl-C: the check is not finished
            break
    return xr.Dataset({"label": ("p", label), "period": ("p", code, attrs)},
                      attrs={"complete": complete})


def _split_pays(n_plain: int, n_twin: int, on_lanes: bool) -> bool:
    """Whether the half-step pass in two groups (``n_plain`` points without the twin,
    then ``n_twin`` with it) is less work than one with the twin everywhere: on the
    lanes in blocks (``NL`` points, or ``NL / 2`` and their twins), one at a time in
    trajectories. Counted so, not by the threads, so that the labels do not depend on
    their number."""
    if not n_plain:
        return False
    if on_lanes:
        nl = LN.NL
        return -(-n_plain // nl) + -(-n_twin // (nl // 2)) < -(-(n_plain + n_twin) // (nl // 2))
    return True


BESIDE_MIN_STEPS = 5e6  # fewer half-step steps (about 10 s): not worth a process start (~3 s)


def _check_beside(model, param, values, steps_per_period, resume, kw):
    """The half-step pass of a continued sweep, started in another process (its points
    run one after another on one core, so a second one is free), or None: one Numba
    thread, a short sweep, values that ``_orbit`` will refuse, a daemonic process (a
    pool's worker, which may not start one)."""
    import multiprocessing

    import numba

    from ..sweep.beside import Beside

    if (numba.get_num_threads() < 2 or kw["device"] == "cuda"
            or multiprocessing.current_process().daemon):
        return None
    try:
        pts = [model.at(param, float(v)) for v in np.asarray(values, dtype=np.float64).ravel()]
        nper = 2 * _steps_per_period(pts, steps_per_period, resume, param)
        if float(nper.sum()) * (int(kw["transient"]) + int(kw["record"])) < BESIDE_MIN_STEPS:
            return None
    except (ParameterError, ValueError, TypeError):
        return None  # the first pass says what is wrong
    return Beside(_orbit, (model, param, values, nper), kw, tuple(int(n) for n in nper))


def _steps_per_period(pts, steps_per_period, resume, param) -> np.ndarray:
    """Each point's steps per forcing period before a pass: ``steps_per_period``, or the
    default step's (at least those of a resumed sweep's refined points)."""
    if steps_per_period is not None:
        return np.broadcast_to(np.asarray(steps_per_period, dtype=np.int64), (len(pts),)).copy()
    nper = np.array([round(2 * math.pi / P.omega / default_step(P.chain, P.drive)) for P in pts])
    if resume is not None and "steps_per_period" in resume \
            and resume.sizes.get(param) == len(pts):  # its refined points stay so
        nper = np.maximum(nper, resume["steps_per_period"].values)
    return nper


def _dp5_allowed(model, steps_per_period, rtol, client, device):
    """Refuse, before anything runs, what integrator='dp5' does not take."""
    from ..integrate import dp5

    if steps_per_period is not None:
        raise ParameterError("steps_per_period", "is not taken by integrator='dp5' (its error "
                             "control chooses every step)", steps_per_period,
                             "leave steps_per_period out and set rtol (e.g. rtol=1e-7), or use "
                             "integrator='rk4_event'")
    if not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and 0 < rtol < 1):
        raise ParameterError("rtol", "must be a finite number in (0, 1)", rtol, "e.g. rtol=1e-7")
    if model.sharp_switch:
        raise ParameterError("branch_switch", "'sharp' is not taken by integrator='dp5': where "
                             "the gear sticks the state slides along V = 0 (a Filippov system), "
                             "which dp5 does not integrate (its switches chatter)", "sharp",
                             "use integrator='rk4_event' for the sharp switch, or "
                             "branch_switch='smooth'")
    dp5.refuse_state(model.chain.pack())
    if client is not None:
        raise ParameterError("client", "is not taken by integrator='dp5': its points run on "
                             "this machine's Numba threads", "a Dask client",
                             "run without client, or use integrator='rk4_event'")
    if device == "cuda":
        raise ParameterError("device", "'cuda' runs rk4 and rk4_event only; integrator='dp5' "
                             "runs on the CPU", device,
                             "use device='cpu' (or 'auto') with dp5, or integrator='rk4_event'")


def poincare(params="paper", *, transient: int = 300, record: int = 100,
             integrator: str = "rk4_event", steps_per_period: int | None = None,
             phi0: float = 0.0, x0=None, lyapunov: bool = True, tol: float = 1e-6,
             max_period: int = 32, rtol: float = 1e-7) -> xr.Dataset:
    """Poincare sections of one parameter set: the stroboscopic section (one point a
    forcing period, at phase ``phi0``) and the impact section (each crossing of the
    coupler's contact surface ``|Y| = d``), with the motion's label and its largest
    Lyapunov exponent (1/s).

    ``params``: a :class:`heavyhaul.Model`, or a preset's Params, name or mapping; the
    other arguments are those of :func:`orbit_diagram` (``transient`` and ``record`` in
    forcing periods). Returns :func:`orbit_diagram`'s Dataset at the one value of
    ``omega`` (rad/s) of ``params``; ``heavyhaul.plot.poincare`` draws it.

    >>> import heavyhaul as hh
    >>> sec = hh.poincare(hh.preset("paper", omega=5.654), record=60)  # doctest: +SKIP
    >>> str(sec["label"].values[0]), float(sec["lyapunov"].values[0])  # doctest: +SKIP
    """
    model = as_model(params)
    return orbit_diagram(model, "omega", [model.omega], transient=transient, record=record,
                         integrator=integrator, steps_per_period=steps_per_period, phi0=phi0,
                         x0=x0, lyapunov=lyapunov, tol=tol, max_period=max_period, rtol=rtol)


def estimate_time(params, param: str, values: Sequence[float], *, transient: int = 300,
                  record: int = 100, integrator: str = "rk4_event",
                  steps_per_period=None, lyapunov: bool = True, check_step: bool = False,
                  seed: str = "fixed", calibration: int = 2, kernel: str = "lanes",
                  rtol: float = 1e-7, recalibrate: bool = False,
                  lane_min: int | None = None) -> dict:
    """How long :func:`orbit_diagram` with these arguments will take here, in s: the
    middle value is run for ``calibration`` forcing periods, as one point or, where the
    sweep will run on the SIMD lanes, as a lane group of 16 (after a first call at 64
    steps per period that loads the compiled kernels, which the sweep would do anyway),
    and its time per point and RK4 step is scaled by every point's steps, the periods,
    the Numba threads the points share (``seed = "fixed"``; one after another with
    ``"continue"``; on the lanes whole blocks of 8 points with the twin or 16 without,
    however few of their lanes hold points, ``lane_min`` as :func:`orbit_diagram`'s) and
    the half-step rerun of ``check_step`` (twice the steps, the
    twin taken to run everywhere: at most that, since the rerun leaves it out at points
    that do not need it; with ``"continue"`` it runs beside the first pass, in another
    process). Returns
    ``seconds``, ``per_step`` (s per point and step), ``threads``, ``calibrated_at``
    (the value), ``calibration_s``, ``lanes`` (whether the lanes were calibrated) and
    ``remembered`` (the date of an earlier calibration, or None).

    A calibration is remembered on this machine (:func:`rates_file`), keyed by the
    model's structure and parameters, the swept parameter's name, the integrator, the
    kernel, the step and tolerance asked for and the version of the kernels: the same
    estimate later (the same sweep over another range, a resumed sweep, the same command
    again) reuses it and runs nothing, unless ``recalibrate``. The estimate takes one
    rate per step for every value of the swept parameter either way.

    With ``integrator = "dp5"`` the middle value runs ``calibration`` periods at ``rtol``
    (after a 2-period run that loads the kernels) and its time per period is scaled by
    the points and periods: dp5's steps do not follow a rule, so every point is taken to
    cost what the middle one did; ``check_step`` multiplies by 2.05 (half the tolerance
    costs about 5 % more evaluations, benchmarks/results/dp5.md); ``per_step`` is per
    accepted dp5 step.

    >>> estimate_time("paper", "omega", np.linspace(4, 6, 100))["seconds"]  # doctest: +SKIP
    """
    import time

    import numba

    model = as_model(params)
    values = model.sweep_values(param, values, "values", "e.g. values=[4.0, 5.0]")
    mid = int(np.argsort(values, kind="stable")[len(values) // 2])
    v = float(values[mid])
    threads = max(1, numba.get_num_threads()) if seed == "fixed" else 1
    used = min(threads, len(values))
    pk = model.chain.pack()
    lane_min = _lane_min(lane_min)
    on_lanes = (integrator != "dp5" and seed == "fixed"
                and LN.takes(kernel, pk, K.METHODS.get(integrator, -1), len(values),
                             lane_min))
    key = _rate_key(pk, param, integrator, on_lanes, lyapunov, kernel, steps_per_period, rtol)
    old = None if recalibrate else _rates().get(key)
    if integrator == "dp5":
        if old is None:
            kw = dict(transient=0, integrator="dp5", lyapunov=lyapunov, rtol=rtol,
                      steps_per_period=steps_per_period, device="cpu")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                orbit_diagram(model, param, [v], record=2, **kw)  # loads
                t0 = time.perf_counter()
                cal = orbit_diagram(model, param, [v], record=calibration, **kw)
                elapsed = time.perf_counter() - t0
            steps = float(cal["steps_accepted"].values[0]) or math.nan
            old = _remember(key, per_step=elapsed / steps, per_period=elapsed / calibration,
                            at=v, calibration_s=elapsed)
        work = len(values) * (transient + record) * (DP5_CHECK if check_step else 1)
        return dict(seconds=old["per_period"] * work / used, per_step=old["per_step"],
                    threads=used, calibrated_at=old["at"], calibration_s=old["calibration_s"],
                    lanes=False, remembered=old.get("date"))
    width = LN.MIN_POINTS if on_lanes else 1
    steps = None if steps_per_period is None else np.broadcast_to(
        np.asarray(steps_per_period, dtype=np.int64), values.shape)
    if old is None:
        kw = dict(transient=0, integrator=integrator, lyapunov=lyapunov, kernel=kernel)
        cal_steps = None if steps is None else int(steps[mid])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            orbit_diagram(model, param, [v] * width, record=2, steps_per_period=64, **kw)
            t0 = time.perf_counter()  # (that first call loaded the kernels)
            cal = orbit_diagram(model, param, [v] * width, record=calibration,
                                steps_per_period=cal_steps, **kw)
            elapsed = time.perf_counter() - t0
        n_cal = int(cal["steps_per_period"].values[0])
        # the lane group ran on the threads its blocks could fill; a single point on one
        share = min(threads, -(-width // (LN.NL // 2 if lyapunov else LN.NL))) if on_lanes else 1
        old = _remember(key, per_step=elapsed * share / (calibration * n_cal * width), at=v,
                        calibration_s=elapsed, h=_period(model, param, v) / n_cal)
    if steps is None:  # every point at the calibrated step (s), for its own period
        steps = np.array([_period(model, param, float(x)) for x in values]) / old["h"]
    work = float(np.sum(steps)) * (transient + record)
    if on_lanes:  # a lane block costs its whole width, however few of its lanes hold points
        width = LN.NL // 2 if lyapunov else LN.NL
        blocks = -(-len(values) // width)
        work *= blocks * width / len(values)
        used = min(threads, blocks)
    # the half-step rerun: twice the steps, beside the first pass where that runs on one core
    beside = (seed == "continue" and integrator != "dp5" and numba.get_num_threads() > 1
              and 2 * work >= BESIDE_MIN_STEPS)
    work *= (2 if beside else 3) if check_step else 1
    return dict(seconds=old["per_step"] * work / used, per_step=old["per_step"], threads=used,
                calibrated_at=old["at"], calibration_s=old["calibration_s"], lanes=on_lanes,
                remembered=old.get("date"))


def _period(model, param, v) -> float:
    return 2 * math.pi / model.at(param, v).omega


def rates_file():
    """Where :func:`estimate_time` keeps its calibrations: ``rates.json`` in
    ``$HEAVYHAUL_CACHE_DIR`` (default ``~/.cache/heavyhaul``)."""
    from ..integrate.codegen import cache_dir

    return cache_dir().parent / "rates.json"


def _rate_key(pk, param, *how) -> str:
    """The key of a calibration: packed chain ``pk``, the swept parameter, ``how`` it runs."""
    import hashlib

    from ..integrate._cache import sources_digest

    text = repr((__version__, sources_digest(), pk.minv.tolist(), pk.kind.tolist(),
                 pk.a.tolist(), pk.b.tolist(), pk.p.tolist(), param,
                 [np.asarray(x).tolist() for x in how]))
    return hashlib.sha1(text.encode()).hexdigest()[:20]


def _rates() -> dict:
    import json

    try:
        return json.loads(rates_file().read_text())
    except (OSError, ValueError):  # none yet, or unreadable: calibrate
        return {}


def _remember(key: str, **rate) -> dict:
    """Keep a calibration (the last ``RATES_KEPT``) for later estimates; return it as it
    will be read back later (no date yet when it was just measured)."""
    import datetime
    import json
    import os

    rates = _rates()
    rates.pop(key, None)
    rates[key] = dict(rate, date=datetime.date.today().isoformat())
    rates = dict(list(rates.items())[-RATES_KEPT:])
    path = rates_file()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(rates, indent=1))
        os.replace(tmp, path)
    except OSError:  # a read-only home: the estimate calibrates every time
        pass
    return dict(rate, date=None)


RATES_KEPT = 200


def _orbit(model: Model, param, values, steps_per_period, progress, *, transient, record, seed,
           direction, integrator, phi0, x0, lyapunov, d0, tol, max_period, lyap_tol,
           max_impacts_per_period, u_bound, kernel="lanes", device="cpu", checkpoint=None,
           resume=None, client=None, rtol=None, starts=None, lane_min=None):
    model = as_model(model)
    values = np.asarray(values, dtype=np.float64).ravel()
    _check_int("transient", transient, 0, "e.g. transient=300")
    _check_int("record", record, 2, "e.g. record=100")
    _check_int("max_period", max_period, 1, "e.g. max_period=32")
    if not (0 < tol < 1):
        raise ParameterError("tol", "must lie in (0, 1)", tol, "e.g. tol=1e-6")
    _check_int("max_impacts_per_period", max_impacts_per_period, 0,
               "e.g. max_impacts_per_period=16")
    for name, v, fix in (("d0", d0, "e.g. d0=1e-8"), ("u_bound", u_bound, "e.g. u_bound=1.0 (m)")):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ParameterError(name, "must be a finite number > 0", v, fix)
    if not (isinstance(phi0, (int, float)) and math.isfinite(phi0)):
        raise ParameterError("phi0", "must be a finite phase in rad", phi0, "e.g. phi0=0")
    dp = integrator == "dp5"
    if steps_per_period is not None:
        for v in np.atleast_1d(steps_per_period):
            _check_int("steps_per_period", v, 4, "e.g. steps_per_period=20000")
    order = np.argsort(values, kind="stable")
    if direction == "down":
        order = order[::-1]
    if not any(e.kind == HARMONIC for e in model.chain.elements):
        model.omega  # raises: no forcing period, no sections
    pts = [model.at(param, float(v)) for v in values]  # validates every value
    chains = [m.chain for m in pts]
    packs = [c.pack() for c in chains]
    ref = packs[0]
    for pk in packs[1:]:
        if not (np.array_equal(pk.kind, ref.kind) and np.array_equal(pk.a, ref.a)
                and np.array_equal(pk.off, ref.off)):
            raise ParameterError("values", f"must keep the chain's structure ({param} = 0 "
                                 "removes an element)", param, "sweep over non-zero values")
    y0 = model.initial(x0)
    m = y0.size
    # element states (the envelope gear's force and elongation) ride after the
    # mechanical state: nan at the first point (set from it), then carried on
    y0 = np.concatenate([y0, ref.state0()])
    if starts is not None:  # a start per point (a basin), element states set from each
        y0 = np.hstack([starts, np.tile(ref.state0(), (len(starts), 1))])
    T = np.array([2 * math.pi / P.omega for P in pts])
    if dp:
        return _orbit_dp5(model, param, values, progress, pts, packs, ref, y0, T, order,
                          transient=transient, record=record, seed=seed, direction=direction,
                          phi0=phi0, lyapunov=lyapunov, d0=d0, tol=tol, max_period=max_period,
                          lyap_tol=lyap_tol, max_impacts_per_period=max_impacts_per_period,
                          u_bound=u_bound, kernel=kernel, device=device,
                          checkpoint=checkpoint, resume=resume, client=client, rtol=rtol)
    nper = _steps_per_period(pts, steps_per_period, resume, param)
    if steps_per_period is not None:
        j = int(np.argmax(T / nper))  # the coarsest step of the sweep warns, once
        step_check(T[j] / nper[j], chains[j], pts[j].drive)
    check_count(int(nper.max()) * (transient + record), float((T / nper).min()),
                f"{transient + record} periods")
    if model.sharp_switch:
        warnings.warn("branch_switch = 'sharp' is a Filippov system: where the gear should "
                      "stick, fixed-step RK4 chatters across V = 0 and the labels depend on the "
                      "step (docs/model.md, Draft gears); check them with check_step=True",
                      ModelWarning, stacklevel=3)
    H = T / nper
    npre = _pre_steps(phi0, nper)
    contact_e = model.contact_element
    cap = max_impacts_per_period * record
    nv = len(values)
    out = dict(
        strobe=np.full((nv, record, m), np.nan), rt=np.full((nv, cap), np.nan),
        ry=np.full((nv, cap, m), np.nan), rs=np.zeros((nv, cap)),
        res=np.zeros((nv, S.RES_SIZE), dtype=np.int64), lam=np.full((nv, 1), np.nan),
        yend=np.full((nv, y0.shape[-1]), np.nan))
    done = np.zeros(nv, dtype=bool)
    minv = np.stack([pk.minv for pk in packs])
    PS = np.stack([pk.p for pk in packs])
    method = K.METHODS[integrator]
    dd = d0 if lyapunov else 0.0
    if kernel not in KERNELS:
        raise ParameterError("kernel", f"must be one of {', '.join(KERNELS)}", kernel,
                             "e.g. kernel='lanes'")
    kernel = _device_kernel(device, kernel, seed, client)
    job = dict(ref=ref, method=method, kernel=kernel, transient=transient, record=record,
               u_bound=u_bound, contact_e=contact_e, d0=dd,
               lane_min=_lane_min(lane_min))

    def partial():
        return _dataset(model, param, values, out, done, H, nper, T, integrator, transient,
                        record, seed, direction, phi0, tol, max_period, lyap_tol, lyapunov, d0,
                        True)

    if resume is not None:
        resume_into(resume, out, done, param, values, nper, transient, record, integrator, seed,
                    direction, lyapunov)
    def points():
        return dict(H=H, nper=nper, npre=npre, minv=minv, PS=PS)

    note_compiling(S.__file__)
    interrupted = run_points(job, points(), out, done, order, y0, seed=seed, client=client,
                             checkpoint=checkpoint, partial=partial, progress=progress)
    hl = _reached_stiffness(chains, pts, out, done, H)
    refined = np.zeros(nv, dtype=bool)
    if steps_per_period is None and not interrupted:
        # a default step never warns about itself: where a point's gears go deeper than
        # the step rule assumes, its step is refined to RK4's stability there and the
        # point rerun (with seed "continue", every point after it too: they follow it)
        bad = np.flatnonzero(done & (hl[:, 0] > RK4_STABILITY))
        if bad.size:
            nper[bad] = np.ceil(nper[bad] * hl[bad, 0] / (REFINE * RK4_STABILITY))
            H = T / nper
            npre = _pre_steps(phi0, nper)
            first = int(np.flatnonzero(np.isin(order, bad))[0])
            done[bad if seed == "fixed" else order[first:]] = False
            refined[bad] = True
            interrupted = run_points(job, points(), out, done, order, y0, seed=seed,
                                     client=client, checkpoint=checkpoint, partial=partial)
            hl = _reached_stiffness(chains, pts, out, done, H)
    _warn_stiff(hl)
    return _dataset(model, param, values, out, done, H, nper, T, integrator, transient, record,
                    seed, direction, phi0, tol, max_period, lyap_tol, lyapunov, d0, interrupted,
                    hl, refined)


DP5_CHECK = 2.05  # dp5's pass at rtol and at rtol / 2, in passes at rtol (measured)
REFINE = 0.9  # a refined default step puts h*lambda at this fraction of RK4's bound


def _orbit_dp5(model, param, values, progress, pts, packs, ref, y0, T, order, *, transient,
               record, seed, direction, phi0, lyapunov, d0, tol, max_period, lyap_tol,
               max_impacts_per_period, u_bound, kernel, device, checkpoint, resume, client,
               rtol):
    """The points by dp5 (``heavyhaul.integrate.dp5``) in ``run_points``' batches on the
    Numba threads: no step grid (the strobe at the exact phase ``phi0``), no step
    refinement (the error control meets the stiffness itself)."""
    from ..integrate import dp5

    if kernel not in KERNELS:
        raise ParameterError("kernel", f"must be one of {', '.join(KERNELS)}", kernel,
                             "e.g. kernel='lanes'")
    if device not in DEVICES:
        raise ParameterError("device", f"must be one of {', '.join(DEVICES)}", device,
                             "use device='auto'")
    if client is not None or device == "cuda":  # orbit_diagram refuses these first
        raise ParameterError("integrator", "'dp5' runs on this machine's CPU only (no Dask "
                             "client, no cuda)", "dp5", "use integrator='rk4_event'")
    nv = len(values)
    m = 2 * len(ref.minv)
    cap = max_impacts_per_period * record
    out = dict(
        strobe=np.full((nv, record, m), np.nan), rt=np.full((nv, cap), np.nan),
        ry=np.full((nv, cap, m), np.nan), rs=np.zeros((nv, cap)),
        res=np.zeros((nv, S.RES_SIZE), dtype=np.int64), lam=np.full((nv, 1), np.nan),
        yend=np.full((nv, y0.size), np.nan), cnt=np.zeros((nv, dp5.N_COUNT), dtype=np.int64))
    done = np.zeros(nv, dtype=bool)
    tpre = (phi0 % (2 * math.pi)) / (2 * math.pi) * T
    job = dict(ref=ref, method=K.DP5, kernel="dp5", transient=transient, record=record,
               u_bound=u_bound, contact_e=model.contact_element,
               d0=d0 if lyapunov else 0.0, tol=dp5.tolerances(rtol, u_bound=u_bound))
    args = (model, param, values, out, done, None, None, T, "dp5", transient, record, seed,
            direction, phi0, tol, max_period, lyap_tol, lyapunov, d0)

    def partial():
        return _dataset(*args, True, rtol=rtol)

    if resume is not None:
        resume_into(resume, out, done, param, values, None, transient, record, "dp5", seed,
                    direction, lyapunov, rtol=rtol)
    note_compiling(dp5.__file__)
    pts = dict(T=T, tpre=tpre, minv=np.stack([pk.minv for pk in packs]),
               PS=np.stack([pk.p for pk in packs]))
    interrupted = run_points(job, pts, out, done, order, y0, seed=seed, checkpoint=checkpoint,
                             partial=partial, progress=progress)
    return _dataset(*args, interrupted, rtol=rtol)


def _device_kernel(device, kernel, seed, client):
    """The kernel the points run on: ``"gpu"`` for ``device = "cuda"``, or ``"auto"`` with
    a GPU present and the points from x0 here; else ``kernel``."""
    from ..integrate import gpu

    if device not in DEVICES:
        raise ParameterError("device", f"must be one of {', '.join(DEVICES)}", device,
                             "use device='auto'")
    here = seed == "fixed" and client is None
    if device == "cuda":
        if not here:
            raise ParameterError("device", "cuda runs the points from x0 on this machine's GPU "
                                 "(seed='fixed', no client)", device,
                                 "use device='cpu' with seed='continue' or a Dask client")
        if not gpu.available(simulator=True):
            raise ParameterError("device", "cuda needs numba-cuda, an NVIDIA driver and a GPU",
                                 device, "use device='cpu', or pip install 'heavyhaul[cuda]'")
        return "gpu"
    return "gpu" if device == "auto" and here and gpu.available() else kernel


def _pre_steps(phi0, nper):
    """Steps from t = 0 to the strobe phase ``phi0`` (rad), on each point's step grid."""
    return np.round((phi0 % (2 * math.pi)) / (2 * math.pi) * nper).astype(np.int64)


def _reached_stiffness(chains, pts, out, done, H):
    """Per point (h*lambda, stroke): the smooth blend's rate at the deepest stroke of the
    recorded section points, times the step (the default step assumes the stroke at
    which the loading branch carries Ft)."""
    hl = np.zeros((len(pts), 2))
    for j in np.flatnonzero(done):
        states = np.concatenate([out["strobe"][j], out["ry"][j]])
        rate, reach, _ = blend_rate_at(chains[j], states)
        hl[j] = H[j] * rate, reach
    return hl


def _warn_stiff(hl):
    """Warn where a point's step is beyond RK4's stability at the stroke it reached."""
    bad = np.flatnonzero(hl[:, 0] > RK4_STABILITY)
    if bad.size:
        j = bad[int(np.argmax(hl[bad, 0]))]
        warnings.warn(f"{bad.size} point(s) reach a gear stroke where the step is beyond RK4's "
                      f"stability for the smooth blend (worst: stroke {hl[j, 1]:.3g} m, h*lambda "
                      f"= {hl[j, 0]:.2f} > {RK4_STABILITY}); their labels may be artefacts of "
                      "the step: rerun with check_step=True or more steps_per_period",
                      CoarseStepWarning, stacklevel=4)


DP5_COUNTERS = (("steps_accepted", "accepted dp5 steps"), ("steps_rejected",
                "rejected dp5 steps (error above the tolerance)"),
                ("events", "located switches (branch changes of any element, either copy)"),
                ("rhs_evaluations", "evaluations of the right-hand side, the twin's included"))


def _dp5_status(res) -> str:
    """What a dp5 point that stopped says (``res``: its kernel result)."""
    from ..integrate import dp5

    st, steps = int(res[S.P_STATUS]), int(res[S.P_STEP])
    if st == dp5.CHATTER:
        return (f"stopped after {steps} accepted steps: chatter, {dp5.MAX_STALL} switches in a "
                "row without progress in time (sliding on a switching surface, which dp5 does "
                "not integrate); rerun this point with integrator='rk4_event'")
    if st == dp5.TOO_SMALL:
        return (f"stopped after {steps} accepted steps: dp5's step fell below rounding; "
                "rerun this point with integrator='rk4_event' or a larger rtol")
    return (f"diverged after {steps} accepted steps: "
            f"{'non-finite state' if st == 1 else 'elongation beyond u_bound'}")


def _dataset(model, param, values, out, done, H, nper, T, integrator, transient, record, seed,
             direction, phi0, tol, max_period, lyap_tol, lyapunov, d0, interrupted, hl=None,
             refined=None, rtol=None):
    import xarray as xr

    nv = len(values)
    dp = integrator == "dp5"
    if dp:  # the mean accepted step and the accepted steps per period of each point
        phase = (phi0 % (2 * math.pi)) / (2 * math.pi)
        span = (phase + transient + record) * T
        acc = out["cnt"][:, 0].astype(np.float64)
        ran = done & (out["res"][:, S.P_STATUS] == 0) & (acc > 0)
        H = np.where(ran, span / np.where(ran, acc, 1.0), np.nan)
        nper = np.where(ran, acc * T / span, np.nan)
    period = np.zeros(nv, dtype=np.int64)
    per_period = np.full(nv, np.nan)
    status = np.array(["not computed"] * nv, dtype=object)
    lam = out["lam"][:, 0]
    for j in range(nv):
        if not done[j]:
            continue
        st = out["res"][j, S.P_STATUS]
        if st != 0 and dp:
            period[j] = LABEL_DIVERGED
            status[j] = _dp5_status(out["res"][j])
            continue
        if st != 0:
            period[j] = LABEL_DIVERGED
            status[j] = (f"diverged at t = {out['res'][j, S.P_STEP] * H[j]:.6g} s: "
                         f"{'non-finite state' if st == 1 else 'elongation beyond u_bound'}")
            continue
        status[j] = "ok" if out["res"][j, S.P_LOST] == 0 else \
            f"ok; {out['res'][j, S.P_LOST]} impacts beyond capacity not recorded"
        if refined is not None and refined[j]:
            status[j] += (f"; default step refined to {H[j]:.3g} s: the gears reach "
                          f"{hl[j, 1]:.3g} m, deeper than the step rule assumes")
        if hl is not None and hl[j, 0] > RK4_STABILITY:
            status[j] += (f"; step beyond RK4 stability at the reached stroke {hl[j, 1]:.3g} m "
                          f"(h*lambda = {hl[j, 0]:.2f})")
        period[j] = classify(out["strobe"][j], lam[j] if lyapunov else math.nan, T[j], tol,
                             max_period, lyap_tol)
        per_period[j] = out["res"][j, S.P_NIMP] / record
    unit, doc = model.param_info(param)
    coord = {param: (param, values, {"units": unit, "long_name": doc})}
    state = [f"x{i}" for i in range(out["strobe"].shape[2])]
    n = len(state) // 2
    state_names = [f"q_{i}" for i in range(n)] + [f"qdot_{i}" for i in range(n)]
    phase = np.mod(out["rt"] * (2 * math.pi / T[:, None]), 2 * math.pi)
    ds = xr.Dataset(
        {
            "strobe": ((param, "k", "state"), out["strobe"],
                       {"long_name": "stroboscopic section (state each forcing period)"}),
            "impact_t": ((param, "i"), out["rt"], {"units": "s", "long_name": "impact time"}),
            "impact_phase": ((param, "i"), phase,
                             {"units": "rad", "long_name": "forcing phase omega*t mod 2pi"}),
            "impact_state": ((param, "i", "state"), out["ry"],
                             {"long_name": "state at contact entry"}),
            "impact_side": ((param, "i"), out["rs"],
                            {"long_name": "+1 buff (Y = d, Ydot > 0), -1 draft (Y = -d, Ydot < 0), "
                                          "0 none"}),
            "lyapunov": (param, lam, {"units": "1/s", "long_name": "largest Lyapunov exponent"}),
            "period": (param, period, {"long_name": "n of nP; -1 diverged, -2 quasi-periodic, "
                                                    "-3 chaotic, -4 unresolved, -5 aperiodic, "
                                                    "0 not computed"}),
            "label": (param, np.array([label_text(p) for p in period], dtype=object)),
            "impacts_per_period": (param, per_period, {"long_name": "contact entries per period"}),
            "dt": (param, H, {"units": "s", "long_name": "mean accepted dp5 step" if dp
                              else "RK4 step"}),
            "kernel_result": ((param, "field"), out["res"],
                              {"long_name": "status, step, impacts, lost, chatter, merged"}),
            "state_end": ((param, "state"), out["yend"][:, :n * 2], {"long_name": "final state"}),
            "lyapunov_is_bound": (param, out["res"][:, S.P_MERGED] > 0,
                                  {"long_name": "the twin merged with the trajectory to rounding "
                                                "in some periods: lyapunov is an upper bound "
                                                "(strong contraction)"}),
            "chatter_steps": (param, out["res"][:, S.P_CHATTER],
                              {"long_name": "steps where the event method chattered "
                                            "(sharp switch sticking)"}),
            "steps_per_period": (param, nper if dp else nper.astype(np.int64),
                                 {"long_name": "accepted dp5 steps per period" if dp
                                  else "RK4 steps per period"}),
            **({} if not dp else {
                name: (param, out["cnt"][:, i], {"long_name": doc})
                for i, (name, doc) in enumerate(DP5_COUNTERS)}),
            "status": (param, status),
            **({} if hl is None else {"step_stiffness": (param, hl[:, 0], {
                "long_name": "h * the smooth blend's rate at the deepest recorded gear stroke; "
                             "above 2.78 (RK4's stability) the label may be an artefact"})}),
        },
        coords={**coord, "state": ("state", state_names)},
    )
    if out["yend"].shape[1] > 2 * n:
        ds["element_state_end"] = ((param, "element_state"), out["yend"][:, 2 * n:],
                                   {"long_name": "final force (N) and elongation (m) of each "
                                                 "envelope gear, in chain order (nan: not "
                                                 "computed)"})
    _named_coordinates(ds, model)
    ds.attrs.update(
        preset=model.name, swept=param, integrator=integrator, transient_periods=transient,
        record_periods=record, seed=seed, direction=direction, phi0=phi0, period_tol=tol,
        max_period=max_period, lyap_tol=lyap_tol, lyapunov=int(lyapunov), d0=d0,
        complete=int(not interrupted and bool(done.all())), heavyhaul_version=__version__,
        **({"rtol": float(rtol), "atol": float(rtol) * 1e-3} if dp else {}), **model.attrs())
    return ds


def _named_coordinates(ds: xr.Dataset, model: Model) -> None:
    """Add ``strobe_X1``, ``impact_Y`` ... (the model's kinematic outputs at the section
    states)."""
    new = {}
    for sec, var in (("strobe", "strobe"), ("impact", "impact_state")):
        arr = ds[var].values
        flat = arr.reshape(-1, arr.shape[-1])
        ok = ~np.isnan(flat[:, 0])  # the points recorded (the rest of the buffer is nan)
        named = model.output_values(np.zeros(int(ok.sum())), flat[ok], kinematic=True)
        for k, (v, attrs) in named.items():
            vals = np.full(len(flat), np.nan)
            vals[ok] = v
            new[f"{sec}_{k}"] = (ds[var].dims[:-1], vals.reshape(arr.shape[:-1]), dict(attrs))
    ds.update(new)  # one merge, no Dataset of outputs (make-bench-2026-12-25b.md)

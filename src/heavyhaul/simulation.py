"""One simulation of a preset: validate, integrate, and label the result."""

from __future__ import annotations

import math
import warnings
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from . import __version__
from .errors import CoarseStepWarning, DivergenceError, ModelWarning, ParameterError
from .integrate import kernels as K
from .integrate import codegen
from .integrate._cache import note_compiling
from .integrate.step import (RK4_STABILITY, STIFF_FACTOR, blend_rate_at, check_count, check_step,
                             default_step)
from .model import Model, as_model
from .models.chain import PRESET_OUTPUTS, preset_observables
from .models.elements import HARMONIC, STATE_SIZES
from .params import Params

DEFAULT_PERIODS = 50  # default t_end, in forcing periods
POINTS_PER_PERIOD = 2500  # default output density, per forcing period
U_BOUND = 1.0  # m: an element elongation beyond this is a divergence

# The named outputs of a preset run: name -> (long name, unit)
VARIABLES = {name: (doc, unit) for name, _, _, doc, unit in PRESET_OUTPUTS}

STATUS_TEXT = {K.NONFINITE: "the state became non-finite",
               K.BOUND: "an element's elongation exceeded u_bound"}


def as_params(params: Params | str | Mapping[str, Any] | None) -> Params:
    """Accept a Params, a preset name, or a mapping with an optional 'preset' key."""
    if isinstance(params, Params):
        return params
    if params is None:
        return Params("paper")
    if isinstance(params, str):
        return Params(params)
    values = dict(params)
    return Params(values.pop("preset", "paper"), values)


def _positive(name, value, fix):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ParameterError(name, "must be a finite number > 0", value, fix)


def simulate(params: Model | Params | str | Mapping[str, Any] | None = "paper",
             t_end: float | None = None, dt: float | None = None,
             x0: Sequence[float] | None = None, *, integrator: str = "rk4_event",
             save_every: int | None = None, t_save_from: float = 0.0,
             u_bound: float = U_BOUND, throw: bool = True,
             progress: Callable[[float], None] | None = None,
             s0: Sequence[float] | None = None,
             _refined: tuple[float, ...] = ()) -> xr.Dataset:
    """Integrate a model with fixed-step RK4 and return its time history.

    Parameters
    ----------
    params
        a :class:`heavyhaul.Model`, or a preset's Params, name, or mapping
        (``{"preset": "paper", "omega": 5.2}``).
    t_end
        end time (s); default ``DEFAULT_PERIODS`` forcing periods.
    dt
        step (s); default from the stiffest scale with an integer number of steps
        per forcing period (:func:`heavyhaul.integrate.step.default_step`), refined
        and rerun (up to three times, said in ``attrs["notes"]``) where the run's gear
        strokes go deeper than that rule assumes, so a default never warns about
        itself. A coarse given step warns (:class:`CoarseStepWarning`).
    x0
        initial state, the model's order (``[X1, X2, V1, V2]`` for ``paper``).
    integrator
        ``"rk4"`` (the paper's plain RK4) or ``"rk4_event"`` (split at
        switching surfaces, fourth order).
    save_every
        keep every n-th step; default about ``POINTS_PER_PERIOD`` per period.
    t_save_from
        drop output before this time (s), e.g. a transient.
    u_bound
        an element elongation (m) beyond which the run counts as diverged.
    throw
        raise :class:`DivergenceError` on divergence; if False return the rows
        computed before it with ``attrs["status"] = "diverged"``. Ctrl-C (between
        chunks of about ``CHUNK_STEPS`` steps) returns the rows before it with
        ``attrs["status"] = "interrupted"``.
    progress
        called with the fraction done, between chunks of a long run.
    s0
        the element state at the start (each envelope gear's force in N and elongation
        in m, in chain order: an orbit diagram's ``element_state_end``, so that a run
        from its ``state_end`` goes on where the point ended); default: as if locked
        from zero force at zero elongation.

    Notes
    -----
    An envelope gear's force state starts as if locked from zero force at zero
    stroke; ``x_end`` holds the mechanical state only, so a run restarted from it
    starts the gear afresh.

    Returns
    -------
    xarray.Dataset over ``t`` (s) with the model's named outputs (a preset's
    ``X1 X2 V1 V2 Y Ydot F_eq F_DGL F_DGR F_p a_car``; see :class:`heavyhaul.Model`),
    the chain state ``q``, ``qdot`` per mass, and the parameters (``param_*``), step,
    integrator, event counts and software version in ``attrs``; ``step_stiffness``
    is the smooth blend's ``h*lambda`` at the deepest gear stroke of the saved rows
    (0 without a smooth-blend gear; beyond RK4's 2.78 the run warns, with the time).

    Examples
    --------
    >>> import heavyhaul as hh
    >>> run = hh.simulate(hh.preset("paper", omega=5.2), t_end=20.0)   # doctest: +SKIP
    >>> float(run["Y"].max()), run.attrs["dt"]                         # doctest: +SKIP
    """
    model = as_model(params)
    if integrator not in K.FIXED_STEP:  # dp5 runs orbit sweeps only
        raise ParameterError("integrator", f"must be one of {', '.join(K.FIXED_STEP)} for a "
                             "simulation (dp5 runs orbit diagrams and Poincare sections only)",
                             integrator,
                             "use integrator='rk4_event' (or 'rk4' for the paper's plain RK4)")
    chain = model.chain
    y0 = model.initial(x0)
    forced = any(e.kind == HARMONIC for e in chain.elements)
    if not forced and (dt is None or t_end is None or save_every is None):
        raise ParameterError("dt", "and t_end and save_every must be given for a model without a "
                             "harmonic element (their defaults count forcing periods)", dt,
                             "give dt, t_end and save_every")
    period = 2 * math.pi / model.omega if forced else math.inf
    notes = []
    default_dt = dt is None or bool(_refined)
    if dt is None:
        dt = default_step(chain, model.drive)
    elif _refined:
        pass  # a default step refined for the stroke the run reached (below)
    else:
        notes += check_step(dt, chain, model.drive if forced else {"Ft": 0.0, "omega": 1.0})
    if t_end is None:
        t_end = DEFAULT_PERIODS * period
    _positive("t_end", t_end, "give the end time in s, e.g. t_end=20")
    _positive("u_bound", u_bound, f"the default is {U_BOUND} m")
    t_save_from = 0.0 if t_save_from is None else t_save_from
    if not (isinstance(t_save_from, (int, float)) and math.isfinite(t_save_from)
            and 0 <= t_save_from <= t_end):
        raise ParameterError("t_save_from", "must lie in [0, t_end]", t_save_from,
                             f"give a time between 0 and {t_end}")
    save_given = save_every is not None
    if save_every is None:
        save_every = max(1, round(period / POINTS_PER_PERIOD / dt))
    if isinstance(save_every, bool) or not (isinstance(save_every, (int, np.integer))
                                            and save_every >= 1):
        raise ParameterError("save_every", "must be an integer >= 1", save_every,
                             "e.g. save_every=10")
    if model.sharp_switch:
        msg = ("branch_switch = 'sharp' is a Filippov system: where the gear should stick, "
               "fixed-step RK4 chatters across V = 0 and the result depends on the step "
               "(docs/model.md, Draft gears); use branch_switch = 'smooth' for converged results")
        warnings.warn(msg, ModelWarning, stacklevel=2)
        notes.append(msg)

    check_count(int(t_end / dt), dt, f"t_end = {t_end} s")
    n_steps = int(round(t_end / dt))
    n_skip = min(int(math.ceil(t_save_from / dt - 1e-9)), n_steps)
    n_save = (n_steps - n_skip) // save_every + 1
    pk = chain.pack()
    out = np.empty((n_save, 2 * chain.n + pk.n_state))
    ylast = np.empty(2 * chain.n)
    stat = np.zeros(5, dtype=np.int64)
    n_tail = n_steps - n_skip - (n_save - 1) * save_every
    if s0 is not None:
        s0 = np.asarray(s0, dtype=np.float64).ravel()
        if s0.shape != (pk.n_state,) or not np.all(np.isfinite(s0)):
            raise ParameterError("s0", f"must be {pk.n_state} finite numbers (each envelope "
                                 "gear's force and elongation)", list(s0),
                                 "give an orbit diagram's element_state_end, or leave it out")
    n_ok, interrupted = _run_chunks(y0, float(dt), n_skip, n_save, int(save_every), n_tail,
                                    K.METHODS[integrator], float(u_bound), pk, out, ylast,
                                    stat, progress, s0=s0)
    status = "ok"
    if interrupted:
        status = "interrupted"
        notes.append(f"interrupted (Ctrl-C) at t = {stat[K.S_STEP] * dt:.6g} s of {t_end:g} s: "
                     f"the {n_ok} rows before it are kept")
    if stat[K.S_STATUS] != K.OK:
        t_fail = stat[K.S_STEP] * dt
        msg = (f"integration diverged at t = {t_fail:.6g} s (step {stat[K.S_STEP]} of "
               f"{n_steps}, dt = {dt:.3g} s): {STATUS_TEXT[int(stat[K.S_STATUS])]} "
               f"(u_bound = {u_bound} m); last good state {np.array2string(ylast, precision=4, max_line_width=10**6)}. "
               f"Try a smaller dt or check the parameters.")
        if throw:
            raise DivergenceError(msg, t_fail - dt, ylast.copy())
        status = "diverged"
        notes.append(msg)
    t = (n_skip + np.arange(n_ok) * save_every) * dt
    # The default step takes the blend's stiffness where the loading branch carries Ft;
    # a motion that goes deeper can leave RK4's stability: say so, with where.
    rate, reach, row = blend_rate_at(chain, out[:n_ok, :2 * chain.n])
    if (default_dt and rate * dt > RK4_STABILITY and status == "ok" and len(_refined) < 3
            and not interrupted):
        # the default step never warns about itself: rerun at the step the reached
        # stroke asks for (an integer number per forcing period)
        finer = period / math.ceil(period / (STIFF_FACTOR / rate))
        ds = simulate(model, t_end, finer, x0, integrator=integrator,
                      save_every=save_every if save_given else None, t_save_from=t_save_from,
                      u_bound=u_bound, throw=throw, progress=progress, s0=s0,
                      _refined=_refined + (float(dt),))
        ds.attrs["notes"] = "\n".join(
            [f"default step refined from {dt:.4g} s to {finer:.4g} s: the gear reaches a stroke "
             f"of {reach:.3g} m (t = {t[row]:.6g} s), where the smooth blend's rate is "
             f"{rate:.3g} 1/s"] + ([ds.attrs["notes"]] if ds.attrs["notes"] else []))
        return ds
    if rate * dt > RK4_STABILITY and status == "ok":  # a divergence is reported already
        msg = (f"the gear reaches a stroke of {reach:.3g} m at t = {t[row]:.6g} s, where the "
               f"smooth blend's rate is {rate:.3g} 1/s and the step is beyond RK4's stability "
               f"(h*lambda = {rate * dt:.2f} > {RK4_STABILITY}; saved rows only, so at least "
               f"this): the result may be an artefact of the step; use dt <= "
               f"{STIFF_FACTOR / rate:.3g} s or a larger v_eps")
        warnings.warn(msg, CoarseStepWarning, stacklevel=2)
        notes.append(msg)
    ds = model.outputs(t, out[:n_ok])
    ds.attrs.update(
        preset=model.name, integrator=integrator, dt=float(dt), t_end=float(t_end),
        save_every=int(save_every), t_save_from=float(t_save_from), u_bound=float(u_bound),
        x0=y0, x_end=ylast.copy(), t_last=float(stat[K.S_STEP] * dt), status=status, n_events=int(stat[K.S_EVENTS]),
        n_chatter_steps=int(stat[K.S_CHATTER]), step_stiffness=float(rate * dt),
        dt_default=float(_refined[0]) if _refined else float(dt) if default_dt else float("nan"),
        notes="\n".join(notes),
        heavyhaul_version=__version__,
        **model.attrs(),
    )
    return ds


CHUNK_STEPS = 2_000_000  # a long run is cut into kernel calls of about this many steps


def _run_chunks(y0, dt, n_skip, n_save, save_every, n_tail, method, u_bound, pk, out, ylast,
                stat, progress, fast=True, s0=None):
    """Run the kernel in chunks (for progress); return the number of rows saved and
    whether Ctrl-C stopped it (between chunks: the rows before it are kept, ``ylast``
    and ``stat[S_STEP]`` are those of the last kept row).

    Every method runs in the generic core (:func:`heavyhaul.integrate.kernels.integrate`);
    plain RK4 on a small stateless chain runs in the accelerator generated for its
    structure (:mod:`heavyhaul.integrate.codegen`) unless ``fast`` is False (same
    results to rounding). The element state (the envelope gear's force) carries
    over from chunk to chunk and is saved with each row in the columns of ``out``
    after the mechanical state.

    A chunk boundary lies on a saved row; the next chunk re-reads the branches
    from the state, which is what the event method holds there anyway.
    """
    total = n_skip + (n_save - 1) * save_every + n_tail
    note_compiling(K.__file__)
    kern = codegen.plain_kernel(pk) if fast and codegen.usable(pk, method) else K.integrate
    ch = pk.kernel()
    s = pk.state0() if s0 is None else s0.copy()
    rows_per_chunk = max(1, CHUNK_STEPS // save_every)
    y = y0.copy()
    counts = [0, 0, 0, 0]
    try:
        row = _chunks(kern, y, s, ch, dt, n_skip, n_save, save_every, n_tail, method, u_bound,
                      out, ylast, stat, progress, total, rows_per_chunk, counts)
    except KeyboardInterrupt:
        row, step = counts[2], counts[3]
        if row:
            ylast[:] = out[row - 1, :y.size]
        stat[K.S_STATUS] = K.OK
        stat[K.S_STEP] = step
        stat[K.S_EVENTS], stat[K.S_CHATTER] = counts[0], counts[1]
        return row, True
    return row, False


def _chunks(kern, y, s, ch, dt, n_skip, n_save, save_every, n_tail, method, u_bound, out, ylast,
            stat, progress, total, rows_per_chunk, counts):
    """The chunk loop of :func:`_run_chunks`; ``counts`` = [events, chatter, rows kept, steps
    kept], up to date after every chunk."""
    step = 0
    row = 0
    events = chatter = 0
    while True:
        first = row == 0
        rows = min(rows_per_chunk, n_save - row)
        skip = n_skip if first else save_every
        tail = n_tail if row + rows == n_save else 0
        kern(y, s, K.plan(step, dt, skip, rows, save_every, tail, method, u_bound), ch,
             out[row:row + rows], ylast, stat)
        events += stat[K.S_EVENTS]
        chatter += stat[K.S_CHATTER]
        done = int(stat[K.S_NSAVED])
        if stat[K.S_STATUS] != K.OK:
            stat[K.S_STEP] += step
            break
        step += stat[K.S_STEP]
        row += done
        counts[:] = [events, chatter, row, step]
        y = ylast.copy()
        if progress is not None:
            progress(step / max(total, 1))
        if row >= n_save:
            stat[K.S_STEP] = step
            break
    stat[K.S_EVENTS] = events
    stat[K.S_CHATTER] = chatter
    return row + (done if stat[K.S_STATUS] != K.OK else 0)


def trajectory(model, dt: float, y0=None, *, integrator: str = "rk4_event",
               u_bound: float = U_BOUND, chunk: int = 20_000):
    """Every step of a run, chunk by chunk, for as long as the caller takes them.

    A generator of arrays ``(chunk, 2n + n_state)``: rows ``[y, s]`` after each step
    from ``y0`` (default the model's), for runs that end on a condition rather than
    at a time (the impact test: until the gear is back at zero stroke). Element
    states and branches carry over from chunk to chunk as in :func:`simulate`. A
    divergence raises :class:`DivergenceError` with its time and last good state.
    """
    from .model import as_model
    model = as_model(model)
    pk = model.chain.pack()
    y = model.initial(y0).copy()
    m = y.size
    ch, s = pk.kernel(), pk.state0()
    ylast = np.empty(m)
    stat = np.zeros(K.STAT_SIZE, dtype=np.int64)
    if integrator not in K.FIXED_STEP:
        raise ParameterError("integrator", f"must be one of {', '.join(K.FIXED_STEP)} for a "
                             "trajectory", integrator, "use integrator='rk4_event'")
    method = K.METHODS[integrator]
    steps = 0
    note_compiling(K.__file__)
    while True:
        out = np.empty((chunk, m + pk.n_state))
        K.integrate(y, s, K.plan(steps, dt, 1, chunk, 1, 0, method, u_bound), ch, out, ylast,
                    stat)
        if stat[K.S_STATUS] != K.OK:
            t_fail = (steps + stat[K.S_STEP]) * dt
            raise DivergenceError(f"'{model.name}' diverged at t = {t_fail:.6g} s (dt = {dt:.3g}"
                                  f" s): {STATUS_TEXT[int(stat[K.S_STATUS])]} (u_bound = "
                                  f"{u_bound} m)", t_fail - dt, ylast.copy())
        yield out
        steps += chunk
        y = ylast.copy()


def n_state_columns(chain) -> int:
    """Columns saved after the mechanical state: the element state vector (the envelope
    gear's force and elongation, 2 per gear)."""
    return sum(STATE_SIZES[e.kind] for e in chain.elements)


def to_dataset(chain, P: Params, t: np.ndarray, ys: np.ndarray) -> xr.Dataset:
    """The named outputs of a preset's chain (see :meth:`heavyhaul.Model.outputs`)."""
    return Model(chain, tuple(P.preset.x0), P.preset.name, preset_observables(P, chain),
                 P).outputs(t, ys)


def params_of(ds: xr.Dataset) -> Params:
    """The Params a result was computed with (from its ``param_*`` attributes)."""
    vals = {k[6:]: v for k, v in ds.attrs.items() if k.startswith("param_")}
    for k, v in vals.items():
        if isinstance(v, np.generic):
            vals[k] = v.item()
    if "explicit_params" in ds.attrs:  # older files: every value counts as given
        given = set(filter(None, str(ds.attrs["explicit_params"]).split(",")))
        vals = {k: v for k, v in vals.items() if k in given}
    return Params(ds.attrs.get("preset", "paper"), vals)

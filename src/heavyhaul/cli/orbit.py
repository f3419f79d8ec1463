"""``heavyhaul orbit-diagram`` and ``heavyhaul poincare``: sections over a parameter."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from ..errors import ParameterError
from . import app
from .common import ConfigOpt, PresetOpt, SetOpt, numbers, resolve


def parse_values(rng: str | None, n: int | None, values: str | None, name: str = "--range"):
    """Values from ``A:B`` with ``--n`` points, or a comma list."""
    import numpy as np

    if values:
        try:
            vals = np.array([float(v) for v in values.split(",")])
        except ValueError:
            raise ParameterError("--values", "must be comma-separated numbers", values,
                                 "e.g. --values 4.0,4.5,5.0") from None
        if not np.all(np.isfinite(vals)):
            raise ParameterError("--values", "must be finite numbers", values,
                                 "e.g. --values 4.0,4.5,5.0")
        return vals
    if rng is None:
        raise ParameterError(name, "is required (or --values)", None, "e.g. --range 4:5.7 --n 400")
    try:
        lo, hi = (float(v) for v in rng.split(":"))
    except ValueError:
        raise ParameterError(name, "must be A:B", rng, "e.g. --range 4:5.7") from None
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise ParameterError(name, "must be A:B with finite A and B", rng, "e.g. --range 4:5.7")
    if not (n and n >= 1):
        raise ParameterError("--n", "must be an integer >= 1", n, "e.g. --n 400")
    if n > 1 and lo == hi:
        raise ParameterError(name, "must not be empty (A = B)", rng, "e.g. --range 4:5.7")
    if lo > hi:
        raise ParameterError(name, "must be A:B with A < B (the order of the sweep is "
                             "--direction's)", rng, f"use --range {hi:g}:{lo:g} --direction down")
    return np.linspace(lo, hi, n)


def _estimate(P, param, vals, n_diagrams, resume_file, **kw) -> float:
    """Say how long the sweep will take (a short calibration run); return the seconds."""
    from ..analysis.orbit import estimate_time
    from .progress import duration

    e = estimate_time(P, param, vals, **kw)
    share = 1.0
    if resume_file is not None and resume_file.exists():
        from ..results import load

        status = load(resume_file)["status"].values.astype(str)
        share = float((status == "not computed").mean()) if status.size else 1.0
    seconds = e["seconds"] * n_diagrams * share
    points = round(len(vals) * n_diagrams * share)
    typer.echo(f"estimate: about {duration(seconds)} for {points} point(s) x "
               f"{kw['transient'] + kw['record']} forcing periods on {e['threads']} thread(s) "
               f"(calibrated{' on ' + e['remembered'] if e['remembered'] else ''}: "
               f"{e['per_step'] * 1e6:.3g} us per point and "
               f"{'accepted dp5' if kw.get('integrator') == 'dp5' else 'RK4'} step at {param} = "
               f"{e['calibrated_at']:.6g}{', on the SIMD lanes' if e['lanes'] else ''})",
               err=True)
    return seconds


Common = dict(
    transient=typer.Option(300, "--transient", help="forcing periods discarded"),
    record=typer.Option(100, "--record", help="forcing periods recorded"),
    integrator=typer.Option("rk4_event", "--integrator", help="rk4_event, rk4 or dp5 (adaptive "
                            "Dormand-Prince 5(4) at --rtol; CPU only, no envelope gear or "
                            "sharp switch)"),
    rtol=typer.Option(1e-7, "--rtol", help="dp5's relative tolerance (atol = 1e-3 rtol); "
                      "ignored by rk4 and rk4_event"),
    steps=typer.Option(None, "--steps-per-period", help="RK4 steps per forcing period "
                       "[default: from the stiffest scale]"),
    phi0=typer.Option(0.0, "--phi0", help="forcing phase of the stroboscopic section, rad"),
    no_lyap=typer.Option(False, "--no-lyapunov", help="skip the Lyapunov exponent (2x faster)"),
    tol=typer.Option(1e-6, "--tol", help="period tolerance, relative to the state's size"),
    max_period=typer.Option(32, "--max-period", help="largest n of nP looked for"),
)


@app.command("orbit-diagram")
def orbit_cmd(
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
    param: str = typer.Option("omega", "--param", help="swept parameter (any numeric one)"),
    rng: str = typer.Option(None, "--range", help="A:B, in the parameter's unit"),
    n: int = typer.Option(100, "--n", help="number of values in --range"),
    values: str = typer.Option(None, "--values", help="explicit comma-separated values"),
    section: str = typer.Option("strobe", "--section", help="strobe or impact"),
    coord: str = typer.Option("X1", "--coord", help="plotted coordinate: X1 X2 V1 V2 Y Ydot"),
    seed: str = typer.Option("fixed", "--seed", help="fixed (x0 at every point) or continue"),
    direction: str = typer.Option("up", "--direction", help="up or down"),
    x0: str = typer.Option(None, "--x0", help="initial state, comma-separated: the state of "
                           "every point (--seed fixed) or of the first (continue) [default: "
                           "the preset's, see `heavyhaul params`]"),
    check_step: bool = typer.Option(False, "--check-step", help="rerun at half the step (rk4, "
                                    "rk4_event) or half the tolerance (dp5) and report the "
                                    "points whose label changed"),
    param2: str = typer.Option(None, "--param2", help="second parameter: one diagram per value "
                               "(3-D diagram as the paper's Figs. 15 and 19)"),
    values2: str = typer.Option(None, "--values2", help="comma-separated values of --param2"),
    transient: int = Common["transient"], record: int = Common["record"],
    integrator: str = Common["integrator"], steps: int = Common["steps"],
    phi0: float = Common["phi0"], no_lyap: bool = Common["no_lyap"], tol: float = Common["tol"],
    max_period: int = Common["max_period"], rtol: float = Common["rtol"],
    out: Path = typer.Option(Path("orbit.nc"), "--out", help="result, NetCDF; rewritten after "
                             "every batch, so a killed sweep keeps its finished points"),
    plot: Path = typer.Option(None, "--plot", help="figure, PNG"),
    resume: bool = typer.Option(False, "--resume", help="continue the partial sweep in --out"),
    dask: str = typer.Option(None, "--dask", help="run the points on a Dask cluster: its "
                             "scheduler address (tcp://host:8786), or 'local' for processes "
                             "on this machine [default: Numba threads here, no server]"),
    kernel: str = typer.Option("lanes", "--kernel", help="lanes (SIMD blocks of 16 points "
                               "where 16 or more share a law's form), scalar (one point at a "
                               "time) or core (the generic kernel)"),
    lane_min: int = typer.Option(None, "--lane-min", help="with --kernel lanes: the fewest "
                                 "points sharing a law's form that run on the lanes "
                                 "[default: 16]; lower where the lane module is compiled "
                                 "(heavyhaul compile builds the paper preset's and the "
                                 "envelope gear's, rk4_event) and the points lie close in "
                                 "steps per period"),
    device: str = typer.Option("auto", "--device", help="auto (a GPU where numba-cuda finds "
                               "one), cpu or cuda"),
):
    """Orbit diagram: section points, labels and Lyapunov exponents over a parameter.

    Labels: nP, quasi-periodic, chaotic, unresolved, aperiodic, diverged. The points
    run in parallel on all cores (or on a Dask cluster with --dask)."""
    from ..analysis.orbit import orbit_diagram
    from ..results import check_output, save
    from ..sweep import dask_client, orbit_stack
    from .progress import Reporter

    if section not in ("strobe", "impact"):
        raise ParameterError("--section", "must be strobe or impact", section, "use strobe")
    if coord not in ("X1", "X2", "V1", "V2", "Y", "Ydot"):
        raise ParameterError("--coord", "must be one of X1 X2 V1 V2 Y Ydot", coord, "use X1")
    check_output(out, "--out", (".nc",))
    if plot:
        check_output(plot, "--plot", (".png",))
    P, _ = resolve(preset, config, set_)
    vals = parse_values(rng, n, values)
    if param2 and not values2:
        raise ParameterError("--values2", "is required with --param2", None,
                             "e.g. --values2 1e5,2e5,3e5")
    x0v = numbers(x0, "--x0", "0.05,-0.05,0.01,0.05") if x0 else None
    kw = dict(transient=transient, record=record, seed=seed, direction=direction, x0=x0v,
              integrator=integrator, steps_per_period=steps, phi0=phi0, lyapunov=not no_lyap,
              tol=tol, max_period=max_period, check_step=check_step, kernel=kernel, device=device,
              rtol=rtol, lane_min=lane_min)
    if dask and integrator == "dp5":
        raise ParameterError("--dask", "is not taken by --integrator dp5: its points run on "
                             "this machine's Numba threads", dask,
                             "leave --dask out, or use --integrator rk4_event")
    n2 = len(parse_values(None, None, values2)) if param2 else 1
    seconds = None if dask else _estimate(
        P, param, vals, n2, out if resume else None, transient=transient, record=record,
        integrator=integrator, steps_per_period=steps, lyapunov=not no_lyap,
        check_step=check_step, seed=seed, kernel=kernel, rtol=rtol, lane_min=lane_min)
    total = len(vals) * n2 * (2 if check_step else 1)
    label = f"{param} sweep" + (f" x {param2}" if param2 else "")
    with dask_client(dask, seed) as client, Reporter(label, total, "points", seconds) as rep:
        offset = [0]

        def progress_for(v2=None):
            def prog(done, n):  # the check-step pass and the next diagram count on
                rep.update(offset[0] + done)
                if done == n:
                    offset[0] += n
            return prog

        if param2:
            if resume:
                raise ParameterError("--resume", "works for one swept parameter", param2,
                                     "rerun the stacked diagram without --resume")
            ds, results = orbit_stack(P, param, vals, param2, parse_values(None, None, values2),
                                      progress_for=progress_for, client=client, **kw)
        else:
            from ..results import load
            ds = orbit_diagram(P, param, vals, progress=progress_for(),
                               checkpoint=lambda d: save(d, out),
                               resume=load(out) if resume else None, client=client, **kw)
            results = [ds]
    save(ds, out)
    for r in results:
        counts = {}
        for lb in r["label"].values:
            counts[str(lb)] = counts.get(str(lb), 0) + 1
        head = "" if param2 is None else f"{param2} = {r.attrs[f'stack_{param2}']:g}: "
        typer.echo(head + ", ".join(f"{k}: {v}" for k, v in counts.items()))
        if check_step and "label_changed" in r:
            changed = r[param].values[r["label_changed"].values]
            what = "tolerance" if integrator == "dp5" else "step"
            typer.echo(f"  label changed at half the {what} at {param} = "
                       f"{', '.join(f'{c:.6g}' for c in changed) or 'none'}")
    typer.echo(f"wrote {out}")
    if plot:
        from .. import plot as PL  # matplotlib: imported only when a figure is drawn

        if param2 is None:
            PL.orbit(ds, plot, coord=coord, section=section)
        else:
            PL.orbit_stack(ds, plot, param2=param2, coord=coord, section=section)
        typer.echo(f"wrote {plot}")
    if not results[-1].attrs["complete"]:
        typer.echo("interrupted: the points computed so far are saved; the rest are "
                   "labelled 'not computed'", err=True)
        sys.exit(130)


@app.command("poincare")
def poincare_cmd(
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
    transient: int = Common["transient"], record: int = Common["record"],
    integrator: str = Common["integrator"], steps: int = Common["steps"],
    phi0: float = Common["phi0"], no_lyap: bool = Common["no_lyap"], tol: float = Common["tol"],
    max_period: int = Common["max_period"], rtol: float = Common["rtol"],
    out: Path = typer.Option(Path("poincare.nc"), "--out", help="result, NetCDF"),
    plot: Path = typer.Option(None, "--plot", help="figure, PNG"),
    section: str = typer.Option("both", "--section", help="strobe, impact or both (the figure)"),
):
    """Stroboscopic and impact Poincare sections of one parameter set, with its label."""
    from ..analysis.orbit import poincare
    from ..results import check_output, save

    if section not in ("strobe", "impact", "both"):
        raise ParameterError("--section", "must be strobe, impact or both", section,
                             "use --section both")
    check_output(out, "--out", (".nc",))
    if plot:
        check_output(plot, "--plot", (".png",))
    P, _ = resolve(preset, config, set_)
    _estimate(P, "omega", [P["omega"]], 1, None, transient=transient, record=record,
              integrator=integrator, steps_per_period=steps, lyapunov=not no_lyap, rtol=rtol)
    ds = poincare(P, transient=transient, record=record, integrator=integrator,
                  steps_per_period=steps, phi0=phi0, lyapunov=not no_lyap, tol=tol,
                  max_period=max_period, rtol=rtol)
    save(ds, out)
    typer.echo(f"omega = {P['omega']:g}: {ds['label'].values[0]}, lambda = "
               f"{ds['lyapunov'].values[0]:.4g} 1/s, {ds['impacts_per_period'].values[0]:.3g} "
               f"impacts per period -> {out}")
    if plot:
        from .. import plot as PL

        PL.poincare(ds, plot, section=section)
        typer.echo(f"wrote {plot}")

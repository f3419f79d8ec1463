"""``heavyhaul periodic-orbit``: an nP orbit by shooting, its Floquet multipliers."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import recorded_warnings
from . import app
from .common import ConfigOpt, PresetOpt, SetOpt, numbers, resolve, run_options

RUN_KEYS = {"period", "guess", "transient", "steps_per_period", "phi0", "tol", "max_iter",
            "x0", "out"}


@app.command("periodic-orbit")
def periodic_cmd(
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
    period: int = typer.Option(None, "--period", help="n of the nP orbit sought [default: 1]"),
    guess: str = typer.Option(None, "--guess", help="a state near the orbit at the strobe phase, "
                              "comma-separated [default: where --transient periods lead]"),
    transient: int = typer.Option(None, "--transient",
                                  help="periods run to reach the guess [default: 300]"),
    steps: int = typer.Option(None, "--steps-per-period", help="RK4 steps per forcing period "
                              "[default: from the stiffest scale]"),
    phi0: float = typer.Option(None, "--phi0", help="forcing phase of the strobe points, rad"),
    tol: float = typer.Option(None, "--tol", help="Newton's tolerance, relative to the state's "
                              "size [default: 1e-10]"),
    max_iter: int = typer.Option(None, "--max-iter", help="Newton iterations [default: 40]"),
    x0: str = typer.Option(None, "--x0", help="initial state of the run to the guess"),
    out: Path = typer.Option(None, "--out", help="result file, .nc [default: orbit.nc]"),
    plot: bool = typer.Option(False, "--plot", help="also draw the orbit and its multipliers"),
):
    """Find a periodic orbit by shooting (stable or not) and print its Floquet multipliers."""
    from ..analysis.periodic import periodic_orbit
    from ..params import describe
    from ..results import check_output, save

    P_, run = resolve(preset, config, set_)
    opts = run_options(run, RUN_KEYS, dict(
        period=period, guess=guess, transient=transient, steps_per_period=steps, phi0=phi0,
        tol=tol, max_iter=max_iter, x0=x0, out=out))
    for key, example in (("guess", "0.05,-0.05,0.01,0.05"), ("x0", "0.05,-0.05,0.01,0.05")):
        if isinstance(opts.get(key), str):
            opts[key] = numbers(opts[key], f"--{key.replace('_', '-')}", example)
    out_path = check_output(opts.pop("out", "orbit.nc"), suffixes=(".nc",))
    with recorded_warnings() as caught:
        ds = periodic_orbit(P_, **opts)
    for w in caught:
        typer.echo(f"warning: {w.message}", err=True)
    save(ds, out_path)
    a = ds.attrs
    typer.echo(f"{describe(a)}: {a['minimal_period']}P orbit at omega = {a['omega']:.6g} rad/s, "
               f"{a['stability']} (Newton: {a['iterations']} iterations, residual "
               f"{a['residual']:.2g}; {a['events']} switch events per {a['period']} period(s), "
               f"slowest crossing {a['slowest_crossing']:.3g} m/s) -> {out_path}")
    typer.echo(f"symmetry: {a['symmetry']} (asymmetry {a['asymmetry']:.3g}; the mirror image "
               "-z(t + T/2) is in mirror_strobe)")
    typer.echo("Floquet multipliers of the strobe map over the orbit (largest first):")
    for re_, im_, ab in zip(ds["multiplier_re"].values, ds["multiplier_im"].values,
                            ds["multiplier_abs"].values):
        typer.echo(f"  {re_:+.6g} {im_:+.6g}i   |mu| = {ab:.6g}")
    typer.echo(f"Floquet exponent ln|mu_max|/(nT) = {a['floquet_exponent']:.6g} 1/s")
    if a["chatter_steps"]:
        typer.echo(f"warning: {a['chatter_steps']} steps chattered (the sharp switch sticking): "
                   "the multipliers are those of the chattering map", err=True)
    if plot:
        from .. import plot as P

        f = out_path.with_suffix(".png")
        P.periodic_orbit(ds, f)
        typer.echo(f"wrote {f}")

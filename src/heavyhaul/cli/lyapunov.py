"""``heavyhaul lyapunov``: every Lyapunov exponent of one parameter set."""

from __future__ import annotations

import typer

from ..errors import recorded_warnings
from . import app
from .common import ConfigOpt, PresetOpt, SetOpt, resolve, run_options

RUN_KEYS = {"transient", "record", "steps_per_period", "phi0", "x0"}


@app.command("lyapunov")
def lyapunov_cmd(
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
    transient: int = typer.Option(None, "--transient", help="forcing periods discarded [300]"),
    record: int = typer.Option(None, "--record", help="forcing periods averaged over [300]"),
    steps: int = typer.Option(None, "--steps-per-period", help="RK4 steps per forcing period "
                              "[default: from the stiffest scale]"),
    phi0: float = typer.Option(None, "--phi0", help="forcing phase of the renormalisations, rad"),
):
    """All Lyapunov exponents (1/s) from the variational equations with saltation."""
    from ..analysis.lyapunov import lyapunov_exponents
    from ..params import describe
    from .progress import Reporter

    P_, run = resolve(preset, config, set_)
    opts = run_options(run, RUN_KEYS, dict(
        transient=transient, record=record, steps_per_period=steps, phi0=phi0))
    with recorded_warnings() as caught, \
            Reporter("recorded periods", opts.get("record", 300), unit="periods") as rep:
        r = lyapunov_exponents(P_, progress=lambda k, n: rep.update(k), **opts)
    for w in caught:
        typer.echo(f"warning: {w.message}", err=True)
    typer.echo(f"{describe(P_.to_attrs() | {'preset': P_.preset.name})}: Lyapunov exponents "
               f"over {r['periods']} periods, {r['steps_per_period']} RK4 steps per period (1/s):")
    typer.echo("  " + "  ".join(f"{v:+.6g}" for v in r["exponents"]))
    typer.echo(f"sum {r['sum']:+.6g} 1/s; the flow's mean phase-volume contraction "
               f"{r['contraction']:+.6g} 1/s (saltation share {r['saltation']:+.3g})")
    if abs(r["sum"] - r["contraction"]) > 1e-3 * max(abs(r["contraction"]), 1.0):
        typer.echo("note: the two differ, so the step does not resolve the fastest modes: the "
                   "lowest exponents are the RK4 map's, not the flow's (the largest are "
                   "unaffected); --steps-per-period resolves them", err=True)
    if r["chatter_steps"]:
        typer.echo(f"warning: {r['chatter_steps']} steps chattered (the sharp switch sticking): "
                   "the exponents are those of the chattering map", err=True)

"""``heavyhaul simulate``: one run of a preset, written to NetCDF or CSV."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import ParameterError, recorded_warnings
from . import app
from .common import ConfigOpt, PresetOpt, SetOpt, resolve, run_options

RUN_KEYS = {"t_end", "dt", "x0", "integrator", "save_every", "t_save_from", "u_bound", "out"}


@app.command("simulate")
def simulate_cmd(
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
    t_end: float = typer.Option(None, "--t-end", help="end time, s [default: 50 forcing periods]"),
    dt: float = typer.Option(None, "--dt", help="RK4 step, s [default: from the stiffest scale]"),
    x0: str = typer.Option(None, "--x0", help="initial state, comma-separated (preset order)"),
    integrator: str = typer.Option(None, "--integrator",
                                   help="rk4_event (default) or rk4 (the paper's plain RK4)"),
    save_every: int = typer.Option(None, "--save-every", help="keep every n-th step"),
    t_save_from: float = typer.Option(None, "--t-save-from", help="drop output before, s"),
    out: Path = typer.Option(None, "--out", help="result file, .nc or .csv [default: run.nc]"),
    plot: bool = typer.Option(False, "--plot", help="also draw time history and phase planes"),
):
    """Integrate a preset and write its time history (units in the file)."""
    from ..results import check_output, save
    from ..params import describe
    from ..simulation import simulate
    from .progress import Reporter

    P_, run = resolve(preset, config, set_)
    opts = run_options(run, RUN_KEYS, dict(
        t_end=t_end, dt=dt, x0=x0, integrator=integrator, save_every=save_every,
        t_save_from=t_save_from, out=out))
    if isinstance(opts.get("x0"), str):
        try:
            opts["x0"] = [float(v) for v in opts["x0"].split(",")]
        except ValueError:
            raise ParameterError("--x0", "must be comma-separated numbers", opts["x0"],
                                 "e.g. --x0 0.05,-0.05,0.01,0.05") from None
    out_path = check_output(opts.pop("out", "run.nc"))  # before any work
    with recorded_warnings() as caught, \
            Reporter("integrating", 1.0, unit="") as rep:
        ds = simulate(P_, progress=rep.update, **opts)
    for w in caught:
        typer.echo(f"warning: {w.message}", err=True)
    save(ds, out_path)
    if ds.attrs["status"] == "interrupted":
        typer.echo(f"interrupted at t = {ds.attrs['t_last']:.6g} s: the {ds.sizes['t']} rows "
                   f"before it are saved in {out_path}", err=True)
        raise typer.Exit(130)
    a = ds.attrs
    typer.echo(f"{describe(a)}: {ds.sizes['t']} rows, t = 0..{a['t_end']:.4g} s, "
               f"dt = {a['dt']:.4g} s ({a['integrator']}, {a['n_events']} switch events, "
               f"{a['n_chatter_steps']} chattering steps) -> {out_path}")
    if plot:
        from .. import plot as P  # matplotlib: imported only when a figure is drawn

        for draw, name in ((P.time_history, "_time.png"), (P.phase_planes, "_phase.png")):
            f = out_path.with_name(out_path.stem + name)
            draw(ds, f)
            typer.echo(f"wrote {f}")

"""``heavyhaul analyse``: time history, phase planes and Poincare maps of one parameter set."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import recorded_warnings
from . import app
from .common import ConfigOpt, PresetOpt, SetOpt, resolve


@app.command("analyse")
def analyse_cmd(
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
    transient: int = typer.Option(200, "--transient", help="forcing periods discarded"),
    record: int = typer.Option(60, "--record", help="forcing periods recorded"),
    integrator: str = typer.Option("rk4_event", "--integrator", help="rk4_event or rk4"),
    out_dir: Path = typer.Option(Path("analysis"), "--out-dir", help="folder for data and figures"),
):
    """One parameter set, four views: time history, phase planes, Poincare maps, label."""
    from .. import plot as PL
    from ..analysis.orbit import orbit_diagram
    from ..results import check_folder, save
    from ..simulation import simulate

    check_folder(out_dir)
    P, _ = resolve(preset, config, set_)
    out_dir.mkdir(parents=True, exist_ok=True)
    T = 2 * 3.141592653589793 / P["omega"]
    with recorded_warnings() as caught:
        run = simulate(P, t_end=(transient + record) * T, t_save_from=transient * T,
                       integrator=integrator)
        sec = orbit_diagram(P, "omega", [P["omega"]], transient=transient, record=record,
                            integrator=integrator)
    for w in {str(w.message) for w in caught}:
        typer.echo(f"warning: {w}", err=True)
    files = [save(run, out_dir / "run.nc"), save(sec, out_dir / "sections.nc"),
             out_dir / "time.png", out_dir / "phase.png", out_dir / "poincare.png"]
    PL.time_history(run, files[2])
    PL.phase_planes(run, files[3], t_from=float(run["t"][0]))
    PL.poincare(sec, files[4])
    typer.echo(f"omega = {P['omega']:g} rad/s, Ft = {P['Ft']:g} N: {sec['label'].values[0]}, "
               f"largest Lyapunov exponent {sec['lyapunov'].values[0]:.4g} 1/s, "
               f"{sec['impacts_per_period'].values[0]:.3g} impacts per period")
    for f in files:
        typer.echo(f"wrote {f}")

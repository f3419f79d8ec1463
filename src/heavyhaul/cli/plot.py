"""``heavyhaul plot``: time history and phase planes of a saved run."""

from __future__ import annotations

from pathlib import Path

import typer

from .. import plot as P
from ..results import check_folder, load
from . import app


@app.command("plot")
def plot_cmd(run: Path = typer.Argument(..., help="a run written by `heavyhaul simulate --out X.nc`"),
             out_dir: Path = typer.Option(None, "--out-dir", help="folder for the PNGs "
                                          "[default: beside the run]")):
    """Draw the time history and the phase planes (Y-Ydot, X1-V1), paper Figs. 8 and 14."""
    folder = check_folder(out_dir or run.parent)
    ds = load(run)
    folder.mkdir(parents=True, exist_ok=True)
    for draw, name in ((P.time_history, "time"), (P.phase_planes, "phase")):
        draw(ds, folder / f"{run.stem}_{name}.png")
        typer.echo(f"wrote {folder / f'{run.stem}_{name}.png'}")

"""``heavyhaul plot``: the figures of any saved heavyhaul result."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import ParameterError
from . import app


def figures_of(ds) -> tuple[str, list]:
    """What a result is, and its figures as (suffix, draw) pairs; refuses anything else."""
    from .. import plot as P

    a = ds.attrs
    if a.get("kind") == "impact_test":
        return "impact test", [("loops", P.impact_loops)]
    if "swept" in a and "strobe" in ds:
        draws = [("orbit", P.orbit)]
        if ds.sizes[a["swept"]] == 1:  # one point: its Poincare maps
            draws = [("poincare", P.poincare)]
        return "orbit diagram", draws
    if "t" in ds.dims and "q" in ds and "X1" in ds:
        return "run", [("time", P.time_history), ("phase", P.phase_planes)]
    raise ParameterError("file", "must be a heavyhaul result (a run, an orbit diagram or "
                         "Poincare sections, an impact test)", a.get("kind", "unknown"),
                         "give a file written by simulate, orbit-diagram, poincare or "
                         "impact-test")


@app.command("plot")
def plot_cmd(result: Path = typer.Argument(..., help="a result written by simulate, "
                                           "orbit-diagram, poincare or impact-test (.nc)"),
             out_dir: Path = typer.Option(None, "--out-dir", help="folder for the PNGs "
                                          "[default: beside the result]")):
    """Draw the figures of a result: a run's time history and phase planes (paper Figs. 8
    and 14), an orbit diagram, Poincare maps, impact loops."""
    from ..results import check_folder, load

    folder = check_folder(out_dir or result.parent)
    ds = load(result)
    what, draws = figures_of(ds)
    folder.mkdir(parents=True, exist_ok=True)
    for name, draw in draws:
        path = folder / f"{result.stem}_{name}.png"
        draw(ds, path)
        typer.echo(f"wrote {path} ({what})")

"""``heavyhaul plot``: the figures of any saved heavyhaul result."""

from __future__ import annotations

import math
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
    if "stacked_over" in a and "strobe" in ds:
        return "stacked orbit diagram", [("stack", P.orbit_stack)]
    if "swept" in a and "strobe" in ds:
        draws = [("orbit", P.orbit)]
        if ds.sizes[a["swept"]] == 1:  # one point: its Poincare maps
            draws = [("poincare", P.poincare)]
        return "orbit diagram", draws
    if "stable" in ds and "special_kind" in ds and "param" in a:
        return "continued branch", [("branch", P.branch)]
    if "t" in ds.dims and "X1" in ds and "Y" in ds:  # a run, from NetCDF or CSV
        return "run", [("time", P.time_history), ("phase", P.phase_planes)]
    raise ParameterError("file", "must be a heavyhaul result (a run, an orbit diagram or "
                         "Poincare sections, an impact test)", a.get("kind", "unknown"),
                         "give a file written by simulate, orbit-diagram, poincare, "
                         "impact-test or continue")


@app.command("plot")
def plot_cmd(result: Path = typer.Argument(..., help="a result written by simulate (.nc or "
                                           ".csv), orbit-diagram, poincare, impact-test or "
                                           "continue"),
             out_dir: Path = typer.Option(None, "--out-dir", help="folder for the PNGs "
                                          "[default: beside the result]"),
             t_from: float = typer.Option(None, "--t-from", help="a run's window starts, s "
                                          "[default: the last 6 forcing periods of a long run]"),
             t_to: float = typer.Option(None, "--t-to", help="a run's window ends, s "
                                        "[default: the run's end]"),
             diagram: Path = typer.Option(None, "--diagram", help="a branch's: an orbit "
                                          "diagram (.nc) to draw under it"),
             coord: str = typer.Option(None, "--coord", help="a branch's plotted coordinate "
                                       "[Y for a preset]"),
             span: str = typer.Option(None, "--range", metavar="LO:HI", help="a branch's "
                                      "parameter axis [default: all the branch and diagram]")):
    """Draw the figures of a result: a run's time history and phase planes (paper Figs. 8
    and 14), an orbit diagram, Poincare maps, impact loops, a continued branch (over an
    orbit diagram with --diagram)."""
    from functools import partial

    from ..results import check_folder, load

    folder = check_folder(out_dir or result.parent)
    ds = load(result)
    what, draws = figures_of(ds)
    if what == "run":
        from .. import plot as P

        P.window(ds, t_from, t_to)  # a window outside the run is refused before drawing
        draws = [(name, partial(draw, t_from=t_from, t_to=t_to)) for name, draw in draws]
    elif t_from is not None or t_to is not None:
        raise ParameterError("--t-from", "and --t-to choose a run's time window", what,
                             "drop them for this result")
    if what == "continued branch":
        have = sorted(v[7:] for v in ds.data_vars if v.startswith("strobe_"))
        if coord is not None and coord not in have:
            raise ParameterError("--coord", "must be a coordinate the branch recorded", coord,
                                 f"use one of {', '.join(have)}")
        od = None
        if diagram is not None:
            od = load(diagram)
            if figures_of(od)[0] != "orbit diagram":
                raise ParameterError("--diagram", "must be an orbit diagram file",
                                     str(diagram), "give a file heavyhaul orbit-diagram wrote")
        lims = None
        if span is not None:
            try:
                lims = tuple(float(v) for v in span.split(":"))
                ok = len(lims) == 2 and lims[0] < lims[1] and all(map(math.isfinite, lims))
            except ValueError:
                ok = False
            if not ok:
                raise ParameterError("--range", "must be LO:HI, finite, with LO < HI", span,
                                     "e.g. --range 5.5:5.56")
        draws = [(name, partial(draw, coord=coord, diagram=od, lims=lims))
                 for name, draw in draws]
    elif diagram is not None or coord is not None or span is not None:
        raise ParameterError("--diagram", "--coord and --range are a continued branch's", what,
                             "drop them for this result")
    folder.mkdir(parents=True, exist_ok=True)
    for name, draw in draws:
        path = folder / f"{result.stem}_{name}.png"
        draw(ds, path)
        typer.echo(f"wrote {path} ({what})")

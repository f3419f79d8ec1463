"""``heavyhaul continue``: a branch of periodic orbits followed in a parameter."""

from __future__ import annotations

import warnings
from pathlib import Path

import typer

from ..errors import ParameterError, recorded_warnings
from . import app
from .common import ConfigOpt, PresetOpt, SetOpt, parse_assignments, resolve, run_options

RUN_KEYS = {"period", "transient", "steps_per_period", "phi0", "step", "max_step",
            "max_points", "tol", "locate_tol", "switch", "max_period", "max_jump", "out"}


@app.command("continue")
def continue_cmd(
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
    from_: str = typer.Option(..., "--from", metavar="NAME=VALUE",
                              help="where the branch starts, e.g. omega=5.6"),
    param: str = typer.Option(None, "--param", help="the continuation parameter "
                              "[default: the name in --from]"),
    to: float = typer.Option(..., "--to", help="the value to head for"),
    period: int = typer.Option(None, "--period", help="n of the nP orbit at the start [1]"),
    switch: bool = typer.Option(None, "--switch/--no-switch", help="at a period doubling, "
                                "follow the doubled branch [default: --no-switch]"),
    max_period: int = typer.Option(None, "--max-period", help="largest nP switched onto [16]"),
    transient: int = typer.Option(None, "--transient", help="periods run to the first "
                                  "orbit's guess [300]"),
    steps: int = typer.Option(None, "--steps-per-period", help="RK4 steps per forcing period, "
                              "fixed along the branch [default: the finer of the step rule's "
                              "at both ends]"),
    phi0: float = typer.Option(None, "--phi0", help="forcing phase of the strobe points, rad"),
    step: float = typer.Option(None, "--step", help="first arclength step, fraction of the "
                               "range [0.01]"),
    max_step: float = typer.Option(None, "--max-step", help="largest step, fraction [0.5]"),
    max_points: int = typer.Option(None, "--max-points", help="points at most [400]"),
    tol: float = typer.Option(None, "--tol", help="Newton's tolerance, relative [1e-9]"),
    locate_tol: float = typer.Option(None, "--locate-tol", help="bifurcations are located to "
                                     "this, in the parameter's unit [1e-5 of the range]"),
    max_jump: float = typer.Option(None, "--max-jump", help="a corrected point farther than "
                                   "this many steps from its prediction is another orbit's: "
                                   "refused, the step halved (inf: accept any) [1]"),
    out: Path = typer.Option(None, "--out", help="result file, .nc [default: branch.nc]"),
    plot: bool = typer.Option(False, "--plot", help="draw the branch over the orbit diagram"),
    coord: str = typer.Option(None, "--coord", help="plotted coordinate [Y for a preset]"),
    diagram: Path = typer.Option(None, "--diagram", help="an orbit diagram (.nc) of the same "
                                 "settings to draw under the branch [default: computed]"),
    diagram_points: int = typer.Option(41, "--diagram-points",
                                       help="points of the computed orbit diagram (0: none)"),
    diagram_periods: str = typer.Option("150,50", "--diagram-periods",
                                        help="its transient and recorded periods"),
):
    """Follow a periodic orbit in a parameter (stable and unstable), locating period
    doublings, folds, Neimark-Sacker points and grazings; write and draw the branch."""
    from ..analysis.continuation import continue_orbit, symmetry_summary
    from ..params import describe
    from ..results import check_output, load, save
    from .progress import Reporter

    P_, run = resolve(preset, config, set_)
    start = parse_assignments([from_], "--from", "omega=5.6")
    (name, value), = start.items()
    if param is not None and param != name:
        raise ParameterError("--param", f"must be the parameter --from names ({name})", param,
                             f"use --from {param}=VALUE")
    try:
        start_value = float(value)
    except ValueError:
        raise ParameterError("--from", "must be NAME=NUMBER", from_, "e.g. --from omega=5.6") from None
    opts = run_options(run, RUN_KEYS, dict(
        period=period, transient=transient, steps_per_period=steps, phi0=phi0, step=step,
        max_step=max_step, max_points=max_points, tol=tol, locate_tol=locate_tol,
        switch=switch, max_period=max_period, max_jump=max_jump, out=out))
    out_path = check_output(opts.pop("out", "branch.nc"), suffixes=(".nc",))
    if diagram is not None and not diagram.exists():
        raise ParameterError("--diagram", "must be an existing orbit diagram file", str(diagram),
                             "give a file heavyhaul orbit-diagram wrote, or leave it out")
    P_ = P_.replace(**{name: start_value}) if name in P_ else P_
    with recorded_warnings() as caught, \
            Reporter(f"continuing in {name}", abs(to - start_value), unit="") as rep:
        br = continue_orbit(P_, name, start_value, to, progress=lambda p, n: rep.update(
            min(abs(p - start_value), abs(to - start_value))), **opts)
    for w in caught:
        typer.echo(f"warning: {w.message}", err=True)
    save(br, out_path)
    typer.echo(f"{describe(br.attrs, (name,))}: {br.sizes['point']} points from {name} = "
               f"{start_value:g} ({br.attrs['stopped']}) -> {out_path}")
    typer.echo(f"  {symmetry_summary(br)}")
    for kind, p, n, detail in zip(br["special_kind"].values, br["special_param"].values,
                                  br["special_period"].values, br["special_detail"].values):
        typer.echo(f"  {kind} of the {n}P orbit at {name} = {p:.8g}: {detail}")
    for text in filter(None, br.attrs.get("unlocated", "").split("\n")):
        typer.echo(f"  {text}")
    if not br.sizes["special"]:
        typer.echo("  no bifurcation on the branch")
    if plot:
        from .. import plot as P
        from ..analysis.orbit import orbit_diagram
        import numpy as np

        od = None
        if diagram is not None:
            od = load(diagram)
        elif diagram_points > 0:
            tr, rec = (int(v) for v in diagram_periods.split(","))
            lo, hi = sorted((start_value, to))
            vals = np.linspace(lo, hi, diagram_points)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                with Reporter("orbit diagram", len(vals)) as rep2:
                    od = orbit_diagram(P_, name, vals, transient=tr, record=rec,
                                       steps_per_period=br.attrs["steps_per_period"],
                                       phi0=br.attrs["phi0"],
                                       progress=lambda done, n: rep2.update(done))
            save(od, out_path.with_name(out_path.stem + "_diagram.nc"))
        f = out_path.with_suffix(".png")
        P.branch(br, f, coord=coord, diagram=od)
        typer.echo(f"wrote {f}")

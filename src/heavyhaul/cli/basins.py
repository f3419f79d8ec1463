"""``heavyhaul basins``: which attractor each initial state of a grid reaches."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import ParameterError, recorded_warnings
from . import app
from .common import ConfigOpt, PresetOpt, SetOpt, numbers, partial_file, resolve


def _pair(text, option, cast, example):
    try:
        a, b = (cast(v) for v in text.replace(":", ",").split(","))
    except ValueError:
        raise ParameterError(option, "must be two numbers", text, f"e.g. {option} {example}") from None
    return a, b


@app.command("basins")
def basins_cmd(
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
    x: str = typer.Option("q_0", "--x", help="state coordinate across (q_i or qdot_i)"),
    y: str = typer.Option("qdot_0", "--y", help="state coordinate up, or 'phase': the "
                          "forcing's phase at the start (rad)"),
    x_range: str = typer.Option(..., "--x-range", help="A:B, m or m/s"),
    y_range: str = typer.Option(..., "--y-range", help="A:B, m, m/s or rad"),
    n: str = typer.Option("21,21", "--n", help="grid points across,up"),
    transient: int = typer.Option(300, "--transient", help="forcing periods discarded"),
    record: int = typer.Option(60, "--record", help="forcing periods recorded"),
    steps: int = typer.Option(None, "--steps-per-period", help="RK4 steps per forcing period "
                              "[default: from the stiffest scale]"),
    x0: str = typer.Option(None, "--x0", help="the state the other coordinates are held at"),
    out: Path = typer.Option(Path("basins.nc"), "--out", help="result, .nc (written after "
                             "every grid row; an existing partial file is resumed)"),
    plot: bool = typer.Option(False, "--plot", help="draw the basins beside --out (.png)"),
    dask: str = typer.Option(None, "--dask", help="run the starts on a Dask cluster: its "
                             "scheduler address (tcp://host:8786), or 'local' for processes "
                             "on this machine [default: Numba threads here, no server]"),
):
    """Which attractor each start of a grid of initial states reaches, and each basin's
    share (resumable: rerun the same command after an interruption)."""
    from ..analysis.basins import basins
    from ..params import describe
    from ..results import check_output, save
    from ..sweep import dask_client
    from .progress import Reporter

    P_, _ = resolve(preset, config, set_)
    nx, ny = _pair(n, "--n", int, "21,21")
    xr_, yr_ = _pair(x_range, "--x-range", float, "-0.05:0.05"), \
        _pair(y_range, "--y-range", float, "-1:1")
    x0v = numbers(x0, "--x0", "0.05,-0.05,0.01,0.05") if x0 else None
    out = check_output(out, suffixes=(".nc",))
    resume = partial_file(out)
    with recorded_warnings() as caught, dask_client(dask) as client, \
            Reporter("starts", nx * ny) as rep:
        try:
            ds = basins(P_, x, y, x_range=xr_, y_range=yr_, n=(nx, ny), x0=x0v,
                        transient=transient, record=record, steps_per_period=steps,
                        checkpoint=lambda d: save(d, out), resume=resume,
                        progress=lambda done, total: rep.update(done), client=client)
        except KeyboardInterrupt:
            typer.echo(f"interrupted: the finished rows are in {out}; run the same command "
                       "to go on", err=True)
            raise typer.Exit(130)
    for w in caught:
        typer.echo(f"warning: {w.message}", err=True)
    save(ds, out)
    typer.echo(f"{describe(ds.attrs)}: {nx} x {ny} starts over {x} x {y} -> {out}")
    for k in range(ds.sizes["attractor_id"]):
        sp = ", ".join(f"{v:.5g}" for v in ds["attractor_strobe"].values[k])
        typer.echo(f"  attractor {k}: {ds['attractor_label'].values[k]}, "
                   f"{100 * ds['attractor_fraction'].values[k]:.1f} % of the starts, exponent "
                   f"{ds['attractor_exponent'].values[k]:.4g} 1/s, strobe point [{sp}]")
    if plot:
        from .. import plot as P

        f = out.with_suffix(".png")
        P.basins(ds, f)
        typer.echo(f"wrote {f}")

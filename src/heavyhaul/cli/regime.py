"""``heavyhaul regime-map``: the kind of motion over two parameters."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import ParameterError, recorded_warnings
from . import app
from .common import ConfigOpt, PresetOpt, SetOpt, partial_file, resolve
from .orbit import Common


def parse_axis(text: str, option: str):
    """``NAME=A:B:N`` -> (name, N values from A to B)."""
    import numpy as np

    example = "omega=3:7:80" if option == "--x" else "Cc=2e3:6e3:40"
    try:
        name, spec = text.split("=", 1)
        a, b, n = spec.split(":")
        a, b, n = float(a), float(b), int(n)
    except ValueError:
        raise ParameterError(option, "must be NAME=A:B:N", text, f"e.g. {option} {example}") from None
    if n < 1 or not (np.isfinite(a) and np.isfinite(b)) or (n > 1 and a >= b):
        raise ParameterError(option, "must be NAME=A:B:N with finite A < B and N >= 1", text,
                             f"e.g. {option} {example}")
    return name.strip(), np.linspace(a, b, n)


@app.command("regime-map")
def regime_cmd(
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
    x: str = typer.Option(..., "--x", help="across: NAME=A:B:N (N values from A to B)"),
    y: str = typer.Option(..., "--y", help="up: NAME=A:B:N"),
    transient: int = Common["transient"], record: int = Common["record"],
    integrator: str = typer.Option("rk4_event", "--integrator", help="rk4_event or rk4"),
    steps: int = Common["steps"], no_lyap: bool = Common["no_lyap"], tol: float = Common["tol"],
    max_period: int = Common["max_period"],
    check_step: bool = typer.Option(False, "--check-step", help="rerun every point at half "
                                    "the step; hatch the cells whose label changed"),
    peak_periods: int = typer.Option(2, "--peak-periods", help="forcing periods after the "
                                     "transient over which the peak coupler force is taken "
                                     "(a second run of each point; 0: none)"),
    out: Path = typer.Option(Path("regime.nc"), "--out", help="result, .nc (written after "
                             "every row; an existing partial file is resumed)"),
    plot: bool = typer.Option(False, "--plot", help="draw the map beside --out: label, "
                              "exponent, impacts and peak force (.png each)"),
    dask: str = typer.Option(None, "--dask", help="run the points on a Dask cluster: its "
                             "scheduler address (tcp://host:8786), or 'local' for processes "
                             "on this machine [default: Numba threads here, no server]"),
):
    """The label of the motion (nP, quasi-periodic, chaotic, diverged), the exponent, the
    impacts per period and the peak coupler force over a grid of two parameters, every
    point from x0 (resumable: rerun the same command after an interruption)."""
    from ..analysis.regime import regime_map
    from ..params import describe
    from ..results import check_output, save
    from ..sweep import dask_client
    from .progress import Reporter

    P_, _ = resolve(preset, config, set_)
    xname, xs = parse_axis(x, "--x")
    yname, ys = parse_axis(y, "--y")
    out = check_output(out, suffixes=(".nc",))
    resume = partial_file(out)
    with recorded_warnings() as caught, dask_client(dask) as client, \
            Reporter("points", len(xs) * len(ys)) as rep:
        try:
            ds = regime_map(P_, xname, xs, yname, ys, transient=transient, record=record,
                            integrator=integrator, steps_per_period=steps,
                            lyapunov=not no_lyap, tol=tol, max_period=max_period,
                            check_step=check_step, peak_periods=peak_periods,
                            checkpoint=lambda d: save(d, out), resume=resume,
                            progress=lambda done, total: rep.update(done), client=client)
        except KeyboardInterrupt:
            typer.echo(f"interrupted: the finished rows are in {out}; run the same command "
                       "to go on", err=True)
            raise typer.Exit(130)
    for w in caught:
        typer.echo(f"warning: {w.message}", err=True)
    save(ds, out)
    if not ds.attrs["complete"]:
        typer.echo(f"interrupted: the finished rows are in {out}; run the same command to go "
                   "on", err=True)
        raise typer.Exit(130)
    labels = [str(v) for v in ds["label"].values.ravel()]
    share = ", ".join(f"{lb} {labels.count(lb)}" for lb in dict.fromkeys(sorted(labels)))
    typer.echo(f"{describe(ds.attrs, (xname, yname))}: {len(xs)} x {len(ys)} points over "
               f"{xname} x {yname} -> {out}\n  labels: {share}")
    if plot:
        from .. import plot as P

        fields = ["label", "lyapunov", "impacts_per_period"] + \
            (["peak_force"] if peak_periods else [])
        for f in fields:
            path = out.with_name(f"{out.stem}_{f}.png")
            P.regime_map(ds, path, field=f)
            typer.echo(f"wrote {path}")

"""``heavyhaul impact-test`` and ``heavyhaul gear-info``: the draft gear on its own."""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import ParameterError
from . import app
from .common import (ConfigOpt, PresetOpt, SetOpt, cli_words, flags_of, parse_assignments,
                     resolve)

GearOpt = typer.Option(None, "--gear", help="gear preset: printed, mt2, mt3 (= --set gear=...)")
ModelOpt = typer.Option(None, "--model",
                        help="gear element: eq8, eq8_solid, envelope (= --set gear_model=...)")


def _params(preset, config, set_, gear, model):
    sets = list(set_ or [])
    if gear is not None:
        sets.append(f"gear={gear}")
    if model is not None:
        sets.append(f"gear_model={model}")
    return resolve(preset, config, sets)[0]


def _floats(text: str, name: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ParameterError(name, "must be comma-separated numbers", text,
                             "e.g. --v0 3,5,7,9") from None


@app.command("impact-test")
def impact_cmd(
    gear: str = GearOpt, model: str = ModelOpt,
    v0: str = typer.Option("3,5,7,9", "--v0", help="impact speeds, km/h, comma-separated"),
    target: str = typer.Option("wagon", "--target", help="wagon (standing) or barrier (rigid)"),
    target_mass: float = typer.Option(None, "--target-mass", help="standing wagon, kg [default: Mv]"),
    dt: float = typer.Option(1e-5, "--dt", help="RK4 step, s"),
    out: Path = typer.Option(Path("impact.nc"), "--out", help="result file (.nc)"),
    plot: Path = typer.Option(None, "--plot", help="figure file [default: beside --out]"),
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
):
    """Wagon of mass Mv into a standing wagon or a barrier through the gear: loops and energies."""
    from .. import plot as PL
    from ..analysis.impact import impact_test
    from ..results import check_output, save

    check_output(out, "--out", (".nc",))
    check_output(plot or out.with_suffix(".png"), "--plot", (".png",))
    P = _params(preset, config, set_, gear, model)
    ds = impact_test(P, _floats(v0, "--v0"), target=target, target_mass=target_mass, dt=dt)
    save(ds, out)
    fig = plot or out.with_suffix(".png")
    PL.impact_loops(ds, fig)
    from rich.console import Console  # (here: rich's import costs every CLI call 0.03 s)
    from rich.table import Table

    table = Table(title=f"impact test: {P.describe()}; Mv = {P['Mv']:.4g} kg into a {target}")
    for col in ("v0 km/h", "F max MN", "x max mm", "E in kJ", "E abs kJ", "ratio %", "solid",
                "dF/F dt/2"):
        table.add_column(col, justify="right")
    for i, v in enumerate(ds["v0"].values):
        r = {k: ds[k].values[i] for k in ds.data_vars if ds[k].dims == ("v0",)}
        table.add_row(f"{v:g}", f"{r['peak_force'] / 1e6:.3f}", f"{r['max_travel'] * 1e3:.1f}",
                      f"{r['energy_in'] / 1e3:.1f}", f"{r['absorbed'] / 1e3:.1f}",
                      f"{100 * r['ratio']:.1f}", "yes" if r["solid"] else "no",
                      f"{r['peak_change_half_step']:.1e}")
    Console().print(table)
    for r in ds["status"].values:
        if r != "ok":
            typer.echo(f"warning: {r}", err=True)
    typer.echo(f"wrote {out}\nwrote {fig}")


@app.command("gear-info")
def gear_info_cmd(
    gear: str = GearOpt, model: str = ModelOpt,
    travel: float = typer.Option(None, "--travel", help="close to this stroke, m [default: buffer.travel]"),
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
):
    """Close the gear quasi-statically to its travel and back: force, capacity, absorption."""
    from ..gears import RATED, characteristics

    P = _params(preset, config, set_, gear, model)
    c = characteristics(P, travel)
    rated = RATED.get(P["gear"])
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{P.describe()}: the gear closed to {c.travel * 1e3:.1f} mm")
    for col in ("figure", "this gear", "published (TB/T 2915)"):
        table.add_column(col, justify="right")
    table.add_row("force at travel (MN)", f"{c.force / 1e6:.3f}",
                  f"<= {rated['force'] / 1e6:.2f}" if rated else "-")
    table.add_row("capacity (kJ)", f"{c.capacity / 1e3:.1f}",
                  f">= {rated['capacity'] / 1e3:.0f}" if rated else "-")
    table.add_row("absorption ratio (%)", f"{100 * c.ratio:.1f}",
                  f">= {100 * rated['ratio']:.0f}" if rated else "-")
    Console().print(table)


@app.command("fit-gear")
def fit_cmd(
    data: Path = typer.Argument(..., help="CSV record: columns x, F, optional v or branch "
                                          "(load/unload), in the order measured; units in "
                                          "the header (x [mm], F [kN]; SI if none)"),
    model: str = typer.Option("envelope", "--model",
                              help="envelope (Eq. 8 with locked segments at the turning "
                                   "points, K_lock fitted too) or eq8 (sharp switch)"),
    loss: str = typer.Option("soft_l1", "--loss", help="soft_l1 (robust), linear, huber, cauchy, arctan"),
    weight: str = typer.Option("uniform", "--weight", help="uniform or relative"),
    f_scale: float = typer.Option(None, "--f-scale", help="robust loss scale, N [default: 1 % of the peak force]"),
    fix: list[str] = typer.Option(None, "--fix", help="hold a free parameter, KEY=VALUE (repeatable)"),
    out: Path = typer.Option(None, "--out", help="preset file to write [default: <data>_fit.toml "
                             "in the current folder]"),
    plot: Path = typer.Option(None, "--plot", help="figure [default: beside --out]"),
    preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt,
):
    """Fit a gear model to a measured force-displacement record; write a preset file."""
    import numpy as np

    from .. import plot as PL
    from ..analysis.fit import fit_gear
    from ..results import check_output

    out = check_output(out or Path(data.stem + "_fit.toml"), "--out", (".toml",))
    check_output(plot or out.with_suffix(".png"), "--plot", (".png",))
    P = resolve(preset, config, set_)[0]
    held = {}
    for k, v in parse_assignments(fix or [], "--fix", "buffer.loading.p=1").items():
        try:
            held[k] = float(v)
        except ValueError:
            raise ParameterError("--fix", "takes KEY=NUMBER", f"{k}={v}",
                                 "e.g. --fix buffer.loading.p=1") from None
    import warnings

    from ..errors import FitWarning

    with warnings.catch_warnings():  # said below, once, as the command's error
        warnings.simplefilter("ignore", FitWarning)
        fit = fit_gear(data, model, P, loss=loss, weight=weight, f_scale=f_scale, fix=held)
    q = fit.quality
    if q.ok:  # a failed or poor fit writes no preset: the other commands would run it
        out.write_text(fit.preset_toml())
    resid = out.with_name(out.stem + "_residuals.csv")
    rec = fit.record
    np.savetxt(resid, np.c_[rec.x, rec.F, fit.predicted, fit.residuals], delimiter=",",
               header="x [m],F [N],F_fit [N],F_fit - F [N]", comments="", fmt="%.6e")
    fig = plot or out.with_suffix(".png")
    PL.gear_fit(fit, fig)
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{model} fit: {len(fit.record.x)} points, residual rms "
                        f"{fit.rms:.4g} N, record noise {q.noise:.4g} N")
    for col in ("parameter", "value", "± 1 sigma (local)"):
        table.add_column(col, justify="right")
    for name, v, s in fit.table():
        table.add_row(name, f"{v:.5g}", f"{s:.2g}")
    for name, (v, s) in fit.figures.items():
        table.add_row(name, f"{v:.5g}", f"{s:.2g}", style="bold")
    Console().print(table)
    if not q.ok:
        typer.echo(f"wrote {resid}\nwrote {fig}\nwrote no preset ({out}): the fit is not usable")
        typer.echo(f"error: {cli_words(q.message(model), flags_of('fit-gear'))}", err=True)
        raise typer.Exit(1)
    typer.echo(f"wrote {out} (use it with --config {out})\nwrote {resid}\nwrote {fig}")

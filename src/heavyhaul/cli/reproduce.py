"""``heavyhaul reproduce``: the paper's analyses rerun, written as a report."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from . import app

# what each mode cost on two 2-core machines (docs/report.md), said before it starts
EXPECTED = {"quick": "2-5 minutes on 2 cores (first run; cached runs are loaded)",
            "full": "10-45 minutes on 2 cores (first run; cached runs are loaded)"}


@app.command("reproduce")
def reproduce_cmd(
    full: bool = typer.Option(False, "--full/--quick", help="the full report at its default "
                              "resolution, or the quick one (minutes) [default: --quick]"),
    out: Path = typer.Option(Path("report"), "--out", help="the report's folder: index.html, "
                             "index.md, img/, data/, runs/ (the cached runs)"),
    only: list[str] = typer.Option(None, "--only", help="a section to run (repeatable): "
                                   "gears, omega, amplitude, maps, cascade, procedure"),
):
    """Run the paper's analyses and write the report: each of the paper's statements
    beside what the model gives, with the figures and commands behind it. Runs are
    cached by their inputs under --out/runs: a second call recomputes only what changed."""
    from ..report import SECOND, reproduce

    mode = "full" if full else "quick"
    typer.echo(f"reproduce ({mode}): {EXPECTED[mode]}; report in {out}/", err=True)
    t0 = time.perf_counter()
    last = [0.0]

    def progress(name, done, total):
        now = time.perf_counter()
        if now - last[0] > 10:
            last[0] = now
            unit = "runs" if name.startswith(SECOND) else "points"
            typer.echo(f"  {name}: {done}/{total} {unit}, {now - t0:.0f} s", err=True)

    def finished(run):
        typer.echo(f"  {run.name}: {'loaded' if run.cached else 'computed'} "
                   f"({run.seconds:.0f} s{' when computed' if run.cached else ''})", err=True)

    try:
        page = reproduce(out, mode, progress=progress, only=only or None, on_run=finished)
    except KeyboardInterrupt:
        typer.echo(f"interrupted: the finished runs (and a sweep's finished points) are in "
                   f"{out}/runs; run the same command to go on", err=True)
        raise typer.Exit(130)
    typer.echo(f"report: {page} (and {page.with_suffix('.md')}), "
               f"{time.perf_counter() - t0:.0f} s")

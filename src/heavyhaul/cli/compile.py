"""``heavyhaul compile``: the kernels into Numba's cache now, not on the first run."""

from __future__ import annotations

import typer

from . import app


@app.command("compile")
def compile_cmd():
    """Compile the integration kernels into Numba's cache (make setup runs this once the
    package is installed): what the first run would otherwise compile on its way, once
    per installation, and the SIMD lane modules (rk4_event) of the paper preset's gear
    and of the envelope gear with the report's settings, each in a process of its own
    beside it: 4-6 minutes on 2 cores. Cached kernels are loaded, not compiled again.
    Other lane modules compile on their first use, and say so."""
    import time

    from ..precompile import compile_kernels

    t0 = time.perf_counter()
    compile_kernels(say=typer.echo)  # (the lane modules' time overlaps the others')
    typer.echo(f"compile: {time.perf_counter() - t0:.0f} s; later runs load these kernels")

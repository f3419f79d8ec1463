"""``heavyhaul compile``: the kernels into Numba's cache now, not on the first run."""

from __future__ import annotations

import typer

from . import app


@app.command("compile")
def compile_cmd():
    """Compile the integration kernels into Numba's cache (make setup runs this once the
    package is installed): what the first run would otherwise compile on its way, 1.5-2
    minutes on 2 cores, once per installation. Cached kernels are loaded, not
    compiled again. The SIMD lane modules (sweeps of 16 points or more) compile on their
    first use, and say so."""
    from ..precompile import compile_kernels

    done = compile_kernels(say=typer.echo)
    typer.echo(f"compile: {sum(s for _, s in done):.0f} s; later runs load these kernels")

"""The ``heavyhaul`` command line: one module a command, no model logic here."""

from __future__ import annotations

import os
import sys

import typer

os.environ.setdefault("MPLBACKEND", "Agg")  # the commands write figures, they show none

from ..errors import HeavyhaulError, ParameterError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode=None,  # help texts say [params], [default: x] literally
                  help="Nonlinear longitudinal dynamics of heavy-haul train couplers (SI units).")

def _version(value: bool) -> None:
    if value:
        from .. import __version__
        typer.echo(f"heavyhaul {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", is_eager=True, callback=_version,
                                       help="print the version and exit")) -> None:
    """Nonlinear longitudinal dynamics of heavy-haul train couplers (SI units)."""


from . import analyse as _analyse  # noqa: E402,F401
from . import basins as _basins  # noqa: E402,F401
from . import compile as _compile  # noqa: E402,F401
from . import continuation as _continuation  # noqa: E402,F401
from . import gears as _gears  # noqa: E402,F401
from . import lyapunov as _lyapunov  # noqa: E402,F401
from . import orbit as _orbit  # noqa: E402,F401
from . import params as _params  # noqa: E402,F401
from . import periodic as _periodic  # noqa: E402,F401
from . import plot as _plot  # noqa: E402,F401
from . import regime as _regime  # noqa: E402,F401
from . import reproduce as _reproduce  # noqa: E402,F401
from . import simulate as _simulate  # noqa: E402,F401


def _message(exc: HeavyhaulError) -> str:
    """An error in the words of the command that ran (its flags, not Python arguments)."""
    from .common import flags_of, in_cli_words

    if not isinstance(exc, ParameterError):
        return str(exc)
    names = [a for a in sys.argv[1:] if not a.startswith("-")]
    return in_cli_words(exc, flags_of(names[0] if names else ""))


def notes_to_stderr() -> None:
    """Show the ``heavyhaul`` logger's INFO messages (e.g. that the kernels are compiling,
    on a first run) as ``note:`` lines on stderr."""
    import logging

    log = logging.getLogger("heavyhaul")
    if not any(getattr(h, "_heavyhaul_notes", False) for h in log.handlers):
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("note: %(message)s"))
        handler._heavyhaul_notes = True
        log.addHandler(handler)
    log.setLevel(logging.INFO)


def main() -> None:
    """Entry point: a HeavyhaulError becomes one line on stderr and exit code 2."""
    notes_to_stderr()
    try:
        code = app(standalone_mode=False)  # a typer.Exit inside returns its code here
        if isinstance(code, int) and code:
            sys.exit(code)
    except HeavyhaulError as exc:
        typer.echo(f"error: {_message(exc)}", err=True)
        sys.exit(2)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        typer.echo("interrupted: nothing was saved", err=True)
        sys.exit(130)
    except Exception as exc:  # usage errors of the click that typer carries
        show, code = getattr(exc, "show", None), getattr(exc, "exit_code", None)
        if callable(show) and isinstance(code, int):
            show()  # a usage error, or the help (no arguments)
            sys.exit(code)
        raise

"""Options shared by commands: preset, config file, --set."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import typer

from ..errors import ParameterError, _shown
from ..params import Params, load_config

PresetOpt = typer.Option(None, "--preset", metavar="NAME",
                         help="model preset: paper, twocar [default: paper]")
ConfigOpt = typer.Option(None, "--config", metavar="FILE",
                         help="TOML file with preset, [params] and [run]")
SetOpt = typer.Option(None, "--set", metavar="KEY=VALUE",
                      help="parameter override (repeatable)")


def parse_assignments(items: list[str], option: str = "--set",
                      example: str = "omega=5.2") -> dict[str, str]:
    """Parse the ``KEY=VALUE`` strings of a repeatable option (``--set``, ``--fix``)."""
    out = {}
    for item in items:
        if "=" not in item:
            raise ParameterError(option, "takes KEY=VALUE", item, f"e.g. {option} {example}")
        key, value = item.split("=", 1)
        out[key.strip()] = value.strip()
    return out


def numbers(text: str, option: str, example: str) -> list[float]:
    """Comma-separated finite numbers from an option, or a ParameterError naming it."""
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = None
    if vals is None or not all(math.isfinite(v) for v in vals):
        raise ParameterError(option, "must be comma-separated finite numbers", text,
                             f"e.g. {option} {example}")
    return vals


def resolve(preset: str | None, config: str | None, sets: list[str] | None
            ) -> tuple[Params, dict[str, Any]]:
    """Parameters from preset < config file < --set; and the config's [run] table."""
    cfg = load_config(config) if config else {"preset": None, "params": {}, "run": {}}
    values = dict(cfg["params"])
    given = parse_assignments(sets or [])
    values.update(given)
    origin = {k: Path(config).name for k in cfg["params"] if k not in given}
    return Params(preset or cfg["preset"] or "paper", values, origin), cfg["run"]


def run_options(run: dict[str, Any], keys: set[str], given: dict[str, Any]) -> dict[str, Any]:
    """A command's options: its run file's ``[run]`` table (only ``keys`` allowed), with
    the flags given on the command line (not None) over it."""
    unknown = set(run) - keys
    if unknown:
        raise ParameterError("[run]", f"takes only {', '.join(sorted(keys))}",
                             ", ".join(sorted(unknown)), "remove or rename the key")
    return {**run, **{k: v for k, v in given.items() if v is not None}}


# -- errors in the command line's words -------------------------------------------------
# The library's errors name Python arguments (``t_end``, ``e.g. t_end=20``); a command
# shows them as its flags (``--t-end``, ``e.g. --t-end 20``), model parameters as --set.

ALIASES = {"lyapunov": "--no-lyapunov", "client": "--dask"}  # where the names differ
_ARG = re.compile(r"(?<![\w.-])([A-Za-z_][\w.]*)=('[^']*'|\[[^\]]*\]|\{[^}]*\}|[^\s,;)]+)")


def command_flags(command) -> dict[str, str]:
    """Python-style names of a click command's options -> their long flag."""
    flags = {}
    for p in getattr(command, "params", ()):
        longs = [o for o in getattr(p, "opts", ()) if o.startswith("--")]
        if longs:
            flags[longs[0][2:].replace("-", "_")] = longs[0]
            flags.setdefault(p.name, longs[0])
    flags.update({k: v for k, v in ALIASES.items() if v in flags.values()})
    return flags


def _model_param(name: str) -> bool:
    from ..params import PRESETS

    return any(name == p.name for pr in PRESETS.values() for p in pr.params)


def flags_of(command_name: str) -> dict[str, str]:
    """:func:`command_flags` of a heavyhaul command, by its name."""
    from typer.main import get_command

    from . import app

    return command_flags(get_command(app).commands.get(command_name))


def in_cli_words(exc: ParameterError, flags: dict[str, str]) -> str:
    """``exc``'s message with Python arguments as the command's flags."""
    name = flags.get(exc.name, exc.name)
    if name == exc.name and "--set" in flags.values() and _model_param(exc.name):
        name = f"--set {exc.name}"
    return (f"{name} {cli_words(exc.rule, flags)}; got {_shown(exc.value)}. "
            f"Fix: {cli_words(exc.fix, flags)}.")


def cli_words(text: str, flags: dict[str, str]) -> str:
    """``text`` with every ``name=value`` of a Python argument as ``--flag value``."""
    def arg(m):
        name, value = m.group(1), m.group(2)
        if value[:1] in "'\"":
            value = value[1:-1]
        elif value[:1] == "[":
            value = ",".join(v.strip() for v in value[1:-1].split(","))
        elif value[:1] == "{":  # {'key': 1.0} -> key=1.0, as --fix takes it
            value = ",".join(f"{k.strip().strip(chr(39))}={v.strip()}" for k, v in
                             (kv.split(":", 1) for kv in value[1:-1].split(",") if ":" in kv))
        flag = flags.get(name)
        if flag and value in ("True", "False"):  # a switch; --no-x says x=False
            on = (value == "True") != flag.startswith("--no-")
            return flag if on else f"(no {flag})"
        if flag:
            return f"{flag} {value}"
        if "--set" in flags.values() and _model_param(name):
            return f"--set {name}={value}"
        return m.group(0)

    return _ARG.sub(arg, text)


def partial_file(out: Path, rows: str = "rows"):
    """The partial result in ``out`` to resume (saying so on stderr), or None: a grid's
    finished rows (``row_done``) are kept by the command that rewrites it."""
    from ..results import load

    if not out.exists():
        return None
    old = load(out)
    if old.attrs.get("complete", 0):
        return None
    typer.echo(f"resuming {out}: {int(old['row_done'].sum())} of {old.sizes['y']} {rows} done",
               err=True)
    return old

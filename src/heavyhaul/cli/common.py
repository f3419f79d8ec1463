"""Options shared by commands: preset, config file, --set."""

from __future__ import annotations

from typing import Any

import typer

from ..params import Params, load_config, parse_assignments

PresetOpt = typer.Option(None, "--preset", metavar="NAME",
                         help="model preset: paper, twocar [default: paper]")
ConfigOpt = typer.Option(None, "--config", metavar="FILE",
                         help="TOML file with preset, [params] and [run]")
SetOpt = typer.Option(None, "--set", metavar="KEY=VALUE",
                      help="parameter override (repeatable)")


def resolve(preset: str | None, config: str | None, sets: list[str] | None
            ) -> tuple[Params, dict[str, Any]]:
    """Parameters from preset < config file < --set; and the config's [run] table."""
    cfg = load_config(config) if config else {"preset": None, "params": {}, "run": {}}
    values = dict(cfg["params"])
    values.update(parse_assignments(sets or []))
    return Params(preset or cfg["preset"] or "paper", values), cfg["run"]

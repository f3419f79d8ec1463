"""``heavyhaul params``: every parameter with unit, default and source."""

from __future__ import annotations

from ..params import PRESETS
from . import app
from .common import ConfigOpt, PresetOpt, SetOpt, resolve


@app.command("params")
def params_cmd(preset: str = PresetOpt, config: str = ConfigOpt, set_: list[str] = SetOpt):
    """List the parameters of a preset: name, value, unit, source, meaning."""
    P, _ = resolve(preset, config, set_)
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"preset '{P.preset.name}': {P.preset.description}", title_justify="left")
    for col in ("name", "value", "unit", "source", "meaning"):
        table.add_column(col, overflow="fold")
    from ..gears import GEARS

    from_gear = GEARS[P["gear"]] if "gear" in P else {}
    for name in P:
        spec = P.spec(name)
        val = P[name]
        mark = "" if val == spec.default else " *"
        source = spec.source
        if name in from_gear and name not in P.explicit:
            source = f"gear preset '{P['gear']}' (heavyhaul.gears; docs/model.md, Draft gears)"
        table.add_row(name, f"{val}{mark}", spec.unit, source, spec.doc)
    con = Console(width=160)
    con.print(table)
    con.print(f"x0 default: {list(P.preset.x0)}  {P.preset.x0_doc}")
    con.print("* = changed from the default.  Presets: " + ", ".join(PRESETS))


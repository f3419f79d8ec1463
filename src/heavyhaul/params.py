"""Parameters: names, units, defaults, sources and rules, and the presets.

Every number the model uses is a named parameter here; nothing is a hidden
constant. Names follow the paper's symbols (``M_L``, ``Kc``, ``omega``,
``buffer.loading.F0`` ...). Each parameter records where its default comes from:
a table or section of the paper, or "assumption" where the paper gives none
(``docs/model.md`` states each assumption and its source).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from .errors import ParameterError


@dataclass(frozen=True)
class Param:
    """One model parameter.

    ``rule`` is one of ``positive``, ``nonnegative``, ``finite``, ``unit_interval``
    (0 < value <= 1), ``bool`` or ``choice`` (one of ``choices``).
    """

    name: str
    default: float | str | bool
    unit: str
    source: str
    doc: str
    rule: str = "finite"
    choices: tuple[str, ...] = ()

    def check(self, value: Any) -> float | str | bool:
        """Return ``value`` converted to this parameter's type, or raise ParameterError."""
        if self.rule == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise ParameterError(
                    self.name, f"must be one of {', '.join(self.choices)}", value,
                    f"use e.g. {self.name}='{self.choices[0]}'")
            return value
        if self.rule == "bool":
            if isinstance(value, bool):
                return value
            if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
                return value.lower() in ("true", "1", "yes")
            if isinstance(value, (int, float)) and value in (0, 1):
                return bool(value)
            raise ParameterError(self.name, "must be true or false", value,
                                 f"use {self.name}=true or false")
        try:
            if isinstance(value, bool):
                raise TypeError
            x = float(value)
        except (TypeError, ValueError):
            raise ParameterError(self.name, f"must be a number in {self.unit or '1'}", value,
                                 f"give a number, e.g. {self.name}={self.default}") from None
        if not math.isfinite(x):
            raise ParameterError(self.name, "must be finite", value,
                                 f"give a finite number, e.g. {self.name}={self.default}")
        bad = {
            "positive": x <= 0,
            "nonnegative": x < 0,
            "unit_interval": not (0 < x <= 1),
            "finite": False,
        }[self.rule]
        if bad:
            cond = {"positive": "> 0", "nonnegative": ">= 0", "unit_interval": "in (0, 1]"}[self.rule]
            raise ParameterError(self.name, f"must be {cond}", value,
                                 f"choose a value {cond} (default {self.default} {self.unit})")
        return x


def _p(name, default, unit, source, doc, rule="finite", choices=()):
    return Param(name, default, unit, source, doc, rule, tuple(choices))


_A = "assumption (docs/model.md)"

_BUFFER_TABLE = {  # paper Table 1, 7 km/h fit: (loading, unloading)
    "F0": ((-3.6e4, -2.699e4), "N", "static term"),
    "F1": ((3.6e4, 2.699e4), "N", "exponential stiffening amplitude"),
    "F2": ((0.0103, -0.2033), "N", "second exponential amplitude"),
    "F4": ((1.5e4, 1.2e4), "N", "dynamic (rate-dependent) amplitude"),
    "g1": ((16.00, 0.03279), "1/m", "exponential rate gamma_1"),
    "xmax": ((0.20, 0.20), "m", "reference stroke x_max"),
    "p": ((1.12, 1.45), "1", "stroke exponent"),
}


def _buffer_params() -> list[Param]:
    out = []
    for i, branch in enumerate(("loading", "unloading")):
        for key, (vals, unit, doc) in _BUFFER_TABLE.items():
            rule = "positive" if key in ("xmax", "p") else "finite"
            out.append(_p(f"buffer.{branch}.{key}", vals[i], unit, "paper Table 1",
                          f"Eq. 8 {doc}, {branch} branch", rule))
        out.append(_p(f"buffer.{branch}.g2", 0.0, "1/m", _A,
                      f"Eq. 8 exponential rate gamma_2, {branch} branch"))
        out.append(_p(f"buffer.{branch}.F3", 0.0, "N", _A, f"Eq. 8 constant F3, {branch} branch"))
    return out


COMMON: tuple[Param, ...] = (
    _p("M_L", 415.0, "kg", "paper Table 2", "left coupler (equivalent) mass", "positive"),
    _p("M_R", 415.0, "kg", "paper Table 2", "right coupler (equivalent) mass", "positive"),
    _p("Mv", 1.0e5, "kg", "paper Section 3.3 (P = 1)",
       "wagon total mass (tare + load); Eq. 9 car acceleration, car bodies of 'twocar'",
       "positive"),
    _p("M0", 2.0e4, "kg", "paper Table 2",
       "wagon tare mass; informational, the equations use Mv", "positive"),
    _p("cospsi", 0.9775, "1", "paper Table 2", "cosine of the coupler contact angle psi",
       "unit_interval"),
    _p("d", 0.010, "m", "paper Table 2", "coupler slack half-width (coupling clearance)",
       "nonnegative"),
    _p("mu", 0.2, "1", "paper Section 3.1", "friction coefficient at the coupler contact",
       "nonnegative"),
    _p("Kc", 1.0e8, "N/m", _A, "coupler contact stiffness", "positive"),
    _p("Cc", 2.0e4, "N s/m", _A, "coupler contact damping (about 5 % of critical)",
       "nonnegative"),
    _p("no_adhesion", False, "", _A + "; off = as printed",
       "clip the contact normal force so that it never pulls", "bool"),
    _p("friction", "printed", "", _A + "; 'printed' = paper Eq. 6",
       "friction law: 'printed' (mu sin(psi) N) or 'coulomb' (opposes sliding)",
       "choice", ("printed", "coulomb")),
    _p("friction_eps", 1.0e-3, "m/s", _A, "velocity scale of the smooth Coulomb sign",
       "positive"),
    _p("Ft", 5.0e5, "N", "paper Section 3.1", "excitation amplitude (Eq. 3)"),
    _p("omega", 5.654, "rad/s", "paper Section 3.1 / Fig. 7(a)", "excitation frequency",
       "positive"),
    _p("phi", 0.0, "rad", _A, "excitation phase"),
    _p("drive", "right", "", "docs/model.md, Equations of motion",
       "where F_p acts: 'right' coupler, or 'both' as printed Eq. 1",
       "choice", ("right", "both")),
    *_buffer_params(),
    _p("g3", 1.0, "1", _A, "Eq. 8 velocity decay gamma_3 (both branches)", "nonnegative"),
    _p("vmax", 7 / 3.6, "m/s", _A + " (7 km/h impact speed of the fit)",
       "Eq. 8 reference velocity (both branches)", "positive"),
    _p("r", 1.0, "1", _A, "Eq. 8 velocity exponent (both branches)", "positive"),
    _p("branch_switch", "smooth", "", "docs/model.md, Draft gears",
       "loading/unloading switch: 'sharp' (as printed; a Filippov system that RK4 "
       "chatters on) or 'smooth' (tanh blend)", "choice", ("smooth", "sharp")),
    _p("v_eps", 0.01, "m/s", _A, "velocity scale of the smooth branch blend", "positive"),
    _p("gear", "printed", "", "docs/model.md, Draft gears; heavyhaul.gears",
       "draft-gear preset whose values apply unless given: 'printed' (Table 1), 'mt2', 'mt3'",
       "choice", ("printed", "mt2", "mt3")),
    _p("gear_model", "eq8", "", "docs/model.md, Draft gears",
       "draft-gear element: 'eq8' (as printed, no stroke limit), 'eq8_solid' (solid beyond "
       "buffer.travel), 'envelope' (force state between the Eq. 8 branches as envelopes) or "
       "'envelope_located' (the same, its lock/clip transitions located as events by "
       "rk4_event)", "choice", ("eq8", "eq8_solid", "envelope", "envelope_located")),
    _p("buffer.travel", 0.083, "m", "MT-2/MT-3 rated travel (TB/T 2915, docs/model.md, Draft gears)",
       "gear travel; beyond it the gear is solid (eq8_solid, envelope)", "positive"),
    _p("buffer.K_solid", 5.0e8, "N/m", _A + " (order 1e8-1e9 N/m)",
       "stiffness of the solid gear beyond its travel", "nonnegative"),
    _p("buffer.K_lock", 1.0e9, "N/m", "assumption",
       "locked stiffness of the envelope gear between its envelopes", "positive"),
)

TWOCAR: tuple[Param, ...] = (
    _p("K_train", 5.0e6, "N/m", "assumption",
       "stiffness holding the left car body (the rest of the train); 0 = free body",
       "nonnegative"),
    _p("C_train", 1.4e5, "N s/m", "assumption",
       "damping holding the left car body (about 10 % of critical with Mv)", "nonnegative"),
)


@dataclass(frozen=True)
class Preset:
    """A named model: its parameters, the chain it builds and its initial state."""

    name: str
    description: str
    params: tuple[Param, ...]
    x0: tuple[float, ...]
    x0_doc: str
    overrides: Mapping[str, Any] = field(default_factory=dict)


PRESETS: dict[str, Preset] = {
    "paper": Preset(
        "paper",
        "The paper's 2-DOF model: ground-buffer-M_L-contact-M_R-buffer-ground, F_p on M_R.",
        COMMON,
        (0.05, -0.05, 0.01, 0.05),
        "[X1, X2, V1, V2] (m, m, m/s, m/s), paper Section 3.1",
    ),
    "twocar": Preset(
        "twocar",
        "Car bodies as masses: ground-(K_train,C_train)-Mv-buffer-M_L-contact-M_R-buffer-Mv, "
        "F_p on the right car body.",
        COMMON + TWOCAR,
        (0.0, 0.05, -0.05, 0.0, 0.0, 0.01, 0.05, 0.0),
        "[x_body_L, x_L, x_R, x_body_R, then their velocities] (absolute, m and m/s); "
        "couplers as in the paper, bodies at rest",
    ),
}


class Params(Mapping[str, Any]):
    """An immutable, validated set of parameter values of one preset.

    >>> P = Params("paper", {"omega": 5.2, "buffer.loading.xmax": 0.3})
    >>> P["omega"], P.spec("omega").unit
    (5.2, 'rad/s')
    """

    def __init__(self, preset: str = "paper", values: Mapping[str, Any] | None = None,
                 origin: Mapping[str, str] | None = None):
        """``values`` override the preset's defaults; ``origin`` names, for some of them,
        where they came from (a config file's name): titles and results say so."""
        if preset not in PRESETS:
            raise ParameterError("preset", f"must be one of {', '.join(PRESETS)}", preset,
                                 "use preset='paper'")
        self.preset = PRESETS[preset]
        specs = {p.name: p for p in self.preset.params}
        vals = {name: p.default for name, p in specs.items()}
        vals.update(self.preset.overrides)
        explicit = {}
        for key, value in (values or {}).items():
            if key not in specs:
                raise ParameterError(key, f"is not a parameter of preset '{preset}'", value,
                                     f"see `heavyhaul params --preset {preset}`"
                                     + _did_you_mean(key, specs))
            explicit[key] = specs[key].check(value)
        if "gear" in specs:
            from .gears import GEARS

            vals.update(GEARS[explicit.get("gear", vals["gear"])])
        vals.update(explicit)
        self._values = MappingProxyType(vals)
        self._explicit = MappingProxyType(explicit)
        self._origin = MappingProxyType({k: str(v) for k, v in (origin or {}).items()
                                         if k in explicit})
        self._specs = specs

    def __getstate__(self):  # picklable (a sweep's other process): the views as dicts
        return {k: dict(v) if isinstance(v, MappingProxyType) else v
                for k, v in vars(self).items()}

    def __setstate__(self, state):
        vars(self).update({k: MappingProxyType(v) if k in ("_values", "_explicit", "_origin")
                           else v for k, v in state.items()})

    def __getitem__(self, key):
        return self._values[key]

    def __iter__(self):
        return iter(self._values)

    def __len__(self):
        return len(self._values)

    def spec(self, key: str) -> Param:
        return self._specs[key]

    def replace(self, **values) -> "Params":
        """A copy with some values changed (keys with dots go through ``**{...}``).

        Values not given explicitly keep following the ``gear`` preset.
        """
        merged = dict(self._explicit)
        merged.update(values)
        origin = {k: v for k, v in self._origin.items() if k not in values}
        return Params(self.preset.name, merged, origin)

    def as_attrs(self) -> dict[str, float | str | int]:
        """Values as NetCDF-safe attributes (bools as 0/1)."""
        return {k: int(v) if isinstance(v, bool) else v for k, v in self._values.items()}

    def to_attrs(self) -> dict[str, float | str | int]:
        """Every value as ``param_<name>`` attributes, and ``explicit_params``: the names
        that were given (so that :func:`heavyhaul.simulation.params_of` restores a
        Params that still follows its gear preset)."""
        out = {f"param_{k}": v for k, v in self.as_attrs().items()}
        out["explicit_params"] = ",".join(self._explicit)
        if self._origin:
            out["config"] = ",".join(sorted(set(self._origin.values())))
            out["config_params"] = ",".join(self._origin)
        out["what_ran"] = describe(dict(out, preset=self.preset.name))
        return out

    @property
    def origin(self) -> Mapping[str, str]:
        """For values read from a config file: that file's name."""
        return self._origin

    @property
    def explicit(self) -> Mapping[str, Any]:
        """The values that were given, not taken from defaults or the gear preset."""
        return self._explicit

    def __repr__(self):
        changed = dict(self._explicit)
        return f"Params({self.preset.name!r}, {changed!r})"

    def describe(self) -> str:
        """What these parameters are, in one line: see :func:`describe`."""
        return describe(dict(self.to_attrs(), preset=self.preset.name))


def _count(keys) -> str:
    return f"{len(keys)} value{'s' if len(keys) != 1 else ''}"


def _short(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def describe(attrs: Mapping[str, Any], skip: tuple[str, ...] = ()) -> str:
    """One line that says which model ran, from a result's attributes: the preset, the
    gear (its preset, or the config file its values came from) and every parameter
    that differs from the preset's defaults (``skip``: e.g. the swept one).

    >>> describe({**preset("paper", Cc=2e3).to_attrs(), "preset": "paper"})
    'preset paper, gear printed (eq8), Cc = 2000 N s/m'
    """
    name = attrs.get("preset")
    if name not in PRESETS:
        return f"model {attrs.get('model', 'unnamed')}"
    base = Params(str(name))
    given = [k for k in str(attrs.get("explicit_params", "")).split(",") if k]
    from_cfg = set(str(attrs.get("config_params", "")).split(","))
    cfg = str(attrs.get("config", ""))

    def value(k):
        v = attrs.get(f"param_{k}", base.get(k))
        if base.spec(k).rule == "bool":
            v = bool(v)
        return v.item() if hasattr(v, "item") else v

    changed = [k for k in given if k in base and k not in skip and value(k) != base[k]]
    gear_keys = [k for k in changed if k.startswith("buffer.")]
    gear = f"gear {value('gear') if 'gear' in base else '-'} ({value('gear_model')}"
    if gear_keys and cfg and all(k in from_cfg for k in gear_keys):
        gear = f"gear from {cfg} ({value('gear_model')}, {_count(gear_keys)}"
    elif gear_keys:
        gear += f", {_count(gear_keys)} changed"
    gear += ")"
    rest = [k for k in changed if k not in gear_keys and k not in ("gear", "gear_model")]
    unit = {k: base.spec(k).unit for k in rest}
    items = [f"{k} = {_short(value(k))}" + (f" {unit[k]}" if unit[k] not in ("", "1") else "")
             for k in rest]
    if len(items) > 6:
        items = items[:6] + [f"{len(items) - 6} more"]
    return ", ".join([f"preset {name}", gear] + items)


def _did_you_mean(key: str, names) -> str:
    import difflib

    close = difflib.get_close_matches(key, list(names), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def from_config(path: str | Path, **values) -> Params:
    """The Params of a TOML run file (its ``preset`` and ``[params]``), with
    ``values`` on top; the file's values remember where they came from.

    >>> P = from_config("examples/paper.toml", Ft=4e5)       # doctest: +SKIP
    """
    cfg = load_config(path)
    merged = {**cfg["params"], **values}
    origin = {k: Path(path).name for k in cfg["params"] if k not in values}
    return Params(cfg["preset"] or "paper", merged, origin)


def load_config(path: str | Path) -> dict[str, Any]:
    """Read a TOML run file: ``preset``, a ``[params]`` table and a ``[run]`` table.

    Nested tables flatten with dots, so ``[params.buffer.loading] F0 = -3.6e4``
    sets ``buffer.loading.F0``.

    >>> load_config("examples/paper.toml")["params"]      # doctest: +SKIP
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError("config", "must name an existing file", str(path),
                             "check the path") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError("config", "must be valid TOML", str(path), str(exc)) from None
    unknown = set(data) - {"preset", "params", "run"}
    if unknown:
        raise ParameterError("config", "has only the keys preset, [params], [run]",
                             ", ".join(sorted(unknown)), "move parameters under [params]")
    return {
        "preset": data.get("preset"),
        "params": _flatten(data.get("params", {})),
        "run": dict(data.get("run", {})),
    }


def preset(name: str = "paper", **values) -> Params:
    """The parameters of preset ``name`` with some values changed.

    Dotted names go through a dict: ``preset("paper", **{"buffer.loading.xmax": 0.3})``.

    >>> preset("paper", Ft=4e5)["Ft"]   # N
    400000.0
    """
    return Params(name, values)

"""``models/_dispatch.py``: the dispatchers over element kinds, written from the registry.

Each kind declares its laws once, in ``elements.KINDS[...].laws`` (a call per protocol
function, in the argument names of the dispatcher below); a function a kind does not
declare takes the default. :func:`source` writes, for every protocol function, one
``if kind == ...`` chain of those calls, and ``element_forces``, the right-hand side's
loops over the elements of each kind. ``elements`` calls :func:`ensure` when it is
imported: the file is rewritten if the registry changed, so it is always the
registry's, and being a file in the package, Numba caches the kernels that inline it.
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

from . import elements as el  # partly imported when elements calls ensure(): KINDS is there

TARGET = Path(__file__).with_name("_dispatch.py")

# name, arguments, default when a kind does not declare it (None: every kind must; a
# statement function's default is a statement), what it is
PROTOCOL = (
    ("force", "kind, p, o, s, so, u, w, t, mode", None,
     "Force of element ``kind`` on branch ``mode`` (its sign: see ``elements``); "
     "``s[so:]`` is its state."),
    ("force_natural", "kind, p, o, s, so, u, w, t", None,
     "Force on the branch the state is on (plain RK4), in one pass."),
    ("partials", "kind, p, o, s, so, u, w, t, mode, d", "no_partials(d)",
     "``d[0] = dF/du`` (N/m), ``d[1] = dF/dw`` (N s/m), ``d[2 + i] = dF/ds_i`` on branch "
     "``mode`` (``d`` holds ``2 + MAX_STATE``)."),
    ("natural_mode", "kind, p, o, s, so, u, w", "0",
     "The branch the element is on at (u, w) and its state ``s[so:]``."),
    ("switching", "kind, p, o, u, w, mode, k", "math.nan",
     "Switching function ``k`` that bounds branch ``mode`` (nan: no such surface); linear "
     "in the state."),
    ("switching_state", "kind, p, o, s, so, u, w, a, mode, k",
     "switching(kind, p, o, u, w, mode, k)",
     "A switching function that reads the element's state ``s[so:]`` and the rate's "
     "derivative ``a`` (the located envelope gear's); by default the kind's ``switching``."),
    ("transition", "kind, mode, k", "mode",
     "The branch entered when switching function ``k`` of ``mode`` crosses zero."),
    ("inside", "kind, mode, k", "0.0",
     "Sign of switching function ``k`` on the inside of branch ``mode`` (0: none)."),
    ("stored_energy", "kind, p, o, u", "0.0", "Energy (J) the element stores at ``u``."),
    ("dissipation", "kind, p, o, s, so, u, w, t, mode",
     "force(kind, p, o, s, so, u, w, t, mode) * w",
     "Power (W) it takes out beyond what it stores: ``F w - d(stored)/dt`` (by default its "
     "whole ``F w``)."),
    ("init_state", "kind, p, o, s, so, u, w", "",
     "Give a stateful element its initial state where it has none (nan)."),
    ("commit_state", "kind, p, o, s, so, u, w", "", "After an accepted step: its new state."),
    ("commit_branch", "kind, p, o, s, so, u, w, mode", "",
     "On the event path, at an event and at a step's end: the state of an element whose "
     "branches read it, from branch ``mode``."),
    ("state_scale", "kind, p, o, i", "0.0",
     "The length (m) one unit of state ``i`` stands for in a separation (0: a state that "
     "records the elongation; a perturbed copy sets it to its own)."),
)
STATEMENTS = ("partials", "init_state", "commit_state", "commit_branch")


def _code(kind) -> str:
    """The constant naming a kind's code in ``elements`` (``SPRING`` ...)."""
    return kind.name.upper()


def _law(kind, name):
    laws = kind.laws
    if name in laws:
        return laws[name]
    if name == "force_natural":
        return laws["force"]
    return None


def _dispatcher(name, args, default, doc):
    body = textwrap.wrap(doc, 84)
    body[0] = '    """' + body[0]
    body[1:] = ["    " + b for b in body[1:]]
    body[-1] += '"""'
    lines = ['@njit(inline="always")', f"def {name}({args}):", *body]
    if name == "partials":
        lines += ["    for i in range(MAX_STATE):", "        d[2 + i] = 0.0"]
    # the kinds that share a call share one test, in the order of their first kind
    groups: dict[str, list] = {}
    for k in el.KINDS:
        if _law(k, name):
            groups.setdefault(_law(k, name), []).append(k)
    declared = list(groups.items())
    if default is None:  # every kind declares it: the last kind's call is the fall-through
        last_call = _law(el.KINDS[-1], name)
        declared = [(call, ks) for call, ks in declared if call != last_call]
    for call, ks in declared:
        lines.append("    if " + " or ".join(f"kind == {_code(k)}" for k in ks) + ":")
        if name in STATEMENTS:
            lines += [f"        {call}", "        return"]
        else:
            lines.append(f"        return {call}")
    if default is None:
        lines.append(f"    return {last_call}")
    elif name in STATEMENTS:
        if default:
            lines.append(f"    {default}")
        elif not declared:
            lines.append("    pass")
    else:
        lines.append(f"    return {default}")
    return lines


def _uses(call, *names):
    return any(re.search(rf"\b{n}\b", call) for n in names)


def _element_forces():
    lines = ['@njit(inline="always")',
             "def element_forces(t, y, s, ch, fe, modes, frozen):",
             '    """``fe[e]``: the force of every element at (t, y), one loop per kind (the kind',
             "    known inside it), on the branches ``modes`` if ``frozen``, else on the natural",
             '    ones."""',
             "    n = ch.minv.shape[0]",
             "    p = ch.p"]
    for k in el.KINDS:
        frozen, natural = _law(k, "force"), _law(k, "force_natural")
        code = _code(k)
        lines += [f"    for j in range(ch.kstart[{code}], ch.kstart[{code} + 1]):",
                  "        e = ch.order[j]",
                  "        o = ch.off[e]"]
        if _uses(frozen + natural, "so"):
            lines.append("        so = ch.soff[e]")
        if _uses(frozen + natural, "u", "w"):
            lines.append("        u, w = _uw(y, n, ch.a[e], ch.b[e])")
        if frozen == natural:
            lines.append(f"        fe[e] = {frozen}")
        else:
            on_branch = re.sub(r"\bmode\b", "modes[e]", frozen)
            lines += ["        if frozen:", f"            fe[e] = {on_branch}",
                      "        else:", f"            fe[e] = {natural}"]
    return lines


def _wrapped(head, names, tail, width=92):
    lines, cur = [], head
    for i, n in enumerate(names):
        piece = n + (", " if i < len(names) - 1 else tail)
        if len(cur) + len(piece.rstrip()) > width:
            lines.append(cur.rstrip())
            cur = " " * len(head) + piece
        else:
            cur += piece
    return lines + [cur]


def source() -> str:
    """The text of ``_dispatch.py`` for the registry as it is."""
    calls = " ".join(c for k in el.KINDS for c in k.laws.values()) + " ".join(
        d for _, _, d, _ in PROTOCOL if d)
    names = sorted({m for m in re.findall(r"\b([A-Za-z_]\w*)\(", calls)}
                   - {name for name, *_ in PROTOCOL} | {_code(k) for k in el.KINDS}
                   | {"MAX_STATE", "_uw"})
    out = ['"""The dispatchers over element kinds, generated from the registry',
           "(``elements.KINDS[...].laws``) by heavyhaul.models._generate; do not edit: the",
           'import of heavyhaul.models.elements rewrites this file when the registry changes."""',
           "", "import math", "", "from numba import njit", "",
           *_wrapped("from .elements import (", names, ")"), "", ""]
    for name, args, default, doc in PROTOCOL:
        out += _dispatcher(name, args, default, doc) + ["", ""]
    out += _element_forces()
    return "\n".join(out) + "\n"


def ensure() -> None:
    """Rewrite ``_dispatch.py`` if it is not the registry's (atomically)."""
    import os

    text = source()
    try:
        if TARGET.read_text() == text:
            return
    except OSError:
        pass
    tmp = TARGET.with_suffix(f".{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, TARGET)
    except OSError as exc:
        raise ImportError(f"{TARGET} is not the element registry's and cannot be rewritten "
                          f"({exc}): reinstall heavyhaul") from None

"""The longitudinal chain: masses on a line joined by force elements.

A model is data. :class:`Chain` lists masses and elements; :meth:`Chain.pack`
turns it into the flat run-time arrays the compiled kernels take, so changing
a parameter never recompiles anything. The presets of
:mod:`heavyhaul.params` are built here (docs/model.md, Presets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import elements as el


BLOCK_SIZES = el.BLOCK_SIZES
STATEFUL = tuple(k.code for k in el.KINDS if k.state)


@dataclass(frozen=True)
class Element:
    """A force element between nodes ``a`` and ``b`` (-1 = ground).

    ``F(u = x_a - x_b, w = v_a - v_b)`` acts as ``-F`` on ``a`` and ``+F`` on ``b``.
    ``params`` is the packed block of :mod:`heavyhaul.models.elements`.
    """

    name: str
    kind: int
    a: int
    b: int
    params: tuple[float, ...]


@dataclass(frozen=True)
class Observable:
    """A named output of a run: ``source`` ``x``/``v`` (mass ``index``) or ``u``/``w``/``F``
    (elongation, rate, force of element ``index``), divided by ``per``."""

    name: str
    source: str
    index: int
    long_name: str
    units: str
    per: float = 1.0

    @property
    def kinematic(self) -> bool:
        """True if it follows from the mechanical state alone (no force law)."""
        return self.source != "F"


@dataclass(frozen=True)
class Packed:
    """Run-time arrays of a chain: inverse masses, element tables, parameters.

    ``off`` is each element's offset into ``p``, ``soff`` into the element state
    vector (-1: no state); ``order`` lists the elements by kind, kind ``k`` at
    ``order[kstart[k]:kstart[k+1]]``.
    """

    minv: np.ndarray
    kind: np.ndarray
    a: np.ndarray
    b: np.ndarray
    off: np.ndarray
    soff: np.ndarray
    p: np.ndarray
    order: np.ndarray
    kstart: np.ndarray
    n_state: int

    @property
    def has_state(self) -> bool:
        """True if an element keeps a state between steps (the envelope gear)."""
        return self.n_state > 0

    def state0(self) -> np.ndarray:
        """The element state before a run: nan, set from the initial mechanical state."""
        return np.full(self.n_state, np.nan)

    def kernel(self):
        """The bundle the compiled kernels take (:class:`heavyhaul.integrate.kernels.Chain`)."""
        from ..integrate.kernels import chain_of
        return chain_of(self)


@dataclass(frozen=True)
class Chain:
    """Masses (kg) with names, and the elements that join them."""

    masses: tuple[float, ...]
    mass_names: tuple[str, ...]
    elements: tuple[Element, ...]

    @property
    def n(self) -> int:
        return len(self.masses)

    def index(self, name: str) -> int:
        """Position of element ``name`` in :attr:`elements`."""
        for i, e in enumerate(self.elements):
            if e.name == name:
                return i
        raise KeyError(name)

    @property
    def has_state(self) -> bool:
        """True if an element carries a state between steps (the envelope gear)."""
        return any(e.kind in STATEFUL for e in self.elements)

    def pack(self) -> Packed:
        offs, soffs, flat = [], [], []
        n_state = 0
        for e in self.elements:
            size = BLOCK_SIZES[e.kind]
            if len(e.params) != size:
                raise ValueError(f"element {e.name!r} ({el.KIND_NAMES[e.kind]}) takes {size} "
                                 f"parameters, got {len(e.params)}")
            offs.append(len(flat))
            flat.extend(e.params)
            ns = el.STATE_SIZES[e.kind]
            soffs.append(n_state if ns else -1)
            n_state += ns
        kind = np.array([e.kind for e in self.elements], dtype=np.int64)
        order = np.argsort(kind, kind="stable").astype(np.int64)
        kstart = np.searchsorted(kind[order], np.arange(el.N_KINDS + 1)).astype(np.int64)
        return Packed(
            minv=1.0 / np.asarray(self.masses, dtype=np.float64),
            kind=kind,
            a=np.array([e.a for e in self.elements], dtype=np.int64),
            b=np.array([e.b for e in self.elements], dtype=np.int64),
            off=np.array(offs, dtype=np.int64),
            soff=np.array(soffs, dtype=np.int64),
            p=np.array(flat, dtype=np.float64),
            order=order, kstart=kstart, n_state=n_state,
        )


def contact_block(P) -> tuple[float, ...]:
    """Packed parameters of the coupler contact (Eqs. 4-7) from parameters ``P``."""
    cospsi = P["cospsi"]
    sinpsi = math.sqrt(max(0.0, 1.0 - cospsi * cospsi))
    return (
        P["Kc"] / cospsi,
        P["Cc"],
        P["d"],
        cospsi,
        P["mu"] * sinpsi,
        1.0 if P["no_adhesion"] else 0.0,
        0.0 if P["friction"] == "printed" else 1.0,
        P["friction_eps"],
    )


def eq8_block(P, sharp: bool = False) -> tuple[float, ...]:
    """Packed parameters of the Eq. 8 draft gear from parameters ``P``.

    ``gear_model = "eq8"`` packs no stroke limit (travel infinite), as printed;
    the other models the solid stop at ``buffer.travel``. ``sharp`` forces the
    sharp branch switch (the quasi-static characteristic).
    """
    out = []
    for branch in ("loading", "unloading"):
        for key in ("F0", "F1", "F2", "F3", "F4", "g1", "g2", "xmax", "p"):
            out.append(float(P[f"buffer.{branch}.{key}"]))
    switch = P["branch_switch"] == "sharp" or sharp
    stop = P["gear_model"] != "eq8"
    out += [P["g3"], P["vmax"], P["r"],
            float(el.SWITCH_SHARP if switch else el.SWITCH_SMOOTH), P["v_eps"],
            P["buffer.travel"] if stop else math.inf, P["buffer.K_solid"] if stop else 0.0]
    assert len(out) == el.EQ8_SIZE
    return tuple(out)


def gear_element(P, sharp: bool = False) -> tuple[int, tuple[float, ...]]:
    """Kind and packed block of the draft gear that ``P["gear_model"]`` selects:
    ``eq8`` (printed), ``eq8_solid`` (with stroke limit), ``envelope`` or
    ``envelope_located`` (the same gear, its transitions located as events)."""
    block = eq8_block(P, sharp)
    if P["gear_model"] == "envelope":
        return el.ENVELOPE, block + (P["buffer.K_lock"],)
    if P["gear_model"] == "envelope_located":
        return el.ENVELOPE_LOCATED, block + (P["buffer.K_lock"],)
    return el.EQ8, block


def harmonic_block(P) -> tuple[float, ...]:
    return (P["Ft"], P["omega"], P["phi"])


# What a preset run writes (both presets name their elements alike): name, source,
# element, long name, unit.
PRESET_OUTPUTS = (
    ("X1", "u", "buffer_L", "left coupler displacement (gear stroke)", "m"),
    ("X2", "u", "buffer_R", "right coupler displacement (gear stroke)", "m"),
    ("V1", "w", "buffer_L", "left coupler velocity", "m/s"),
    ("V2", "w", "buffer_R", "right coupler velocity", "m/s"),
    ("Y", "u", "contact", "relative displacement X1 - X2", "m"),
    ("Ydot", "w", "contact", "relative velocity V1 - V2", "m/s"),
    ("F_eq", "F", "contact", "coupler contact force (Eq. 4)", "N"),
    ("F_DGL", "F", "buffer_L", "left draft-gear force (Eq. 8)", "N"),
    ("F_DGR", "F", "buffer_R", "right draft-gear force (Eq. 8)", "N"),
    ("F_p", "F", "drive", "excitation force (Eq. 3)", "N"),
    ("a_car", "F", "buffer_L", "car-body acceleration F_DGL/(2 Mv) (Eq. 9)", "m/s2"),
)


def preset_observables(P, chain: Chain) -> tuple[Observable, ...]:
    """The named outputs of a preset's chain (``PRESET_OUTPUTS``); ``a_car`` is the left
    gear's force over the car mass ``2 Mv`` (Eq. 9)."""
    return tuple(Observable(name, src, chain.index(e), doc, unit,
                            2 * P["Mv"] if name == "a_car" else 1.0)
                 for name, src, e, doc, unit in PRESET_OUTPUTS)


def build_chain(P) -> Chain:
    """The chain of preset ``P.preset`` with the values of ``P``.

    ``paper``: [ground]-buffer_L-M_L-contact-M_R-buffer_R-[ground], F_p on M_R
    (and on M_L with ``drive = "both"``), docs/model.md, Equations of motion.
    ``twocar``: [ground]-train-body_L-buffer_L-M_L-contact-M_R-buffer_R-body_R,
    F_p on body_R (and body_L with ``drive = "both"``), section 8.
    """
    (gk, gear), contact, drive = gear_element(P), contact_block(P), harmonic_block(P)
    name = P.preset.name
    if name == "paper":
        elements = [
            Element("buffer_L", gk, 0, -1, gear),
            Element("contact", el.CONTACT, 0, 1, contact),
            Element("buffer_R", gk, 1, -1, gear),
            Element("drive", el.HARMONIC, -1, 1, drive),
        ]
        if P["drive"] == "both":
            elements.append(Element("drive_L", el.HARMONIC, -1, 0, drive))
        return Chain((P["M_L"], P["M_R"]), ("coupler_L", "coupler_R"), tuple(elements))
    if name == "twocar":
        elements = []
        if P["K_train"] > 0 or P["C_train"] > 0:
            elements.append(Element("train", el.SPRING, 0, -1, (P["K_train"], P["C_train"], 0.0)))
        elements += [
            Element("buffer_L", gk, 1, 0, gear),
            Element("contact", el.CONTACT, 1, 2, contact),
            Element("buffer_R", gk, 2, 3, gear),
            Element("drive", el.HARMONIC, -1, 3, drive),
        ]
        if P["drive"] == "both":
            elements.append(Element("drive_L", el.HARMONIC, -1, 0, drive))
        return Chain((P["Mv"], P["M_L"], P["M_R"], P["Mv"]),
                     ("body_L", "coupler_L", "coupler_R", "body_R"), tuple(elements))
    raise KeyError(name)

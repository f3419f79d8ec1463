"""Draft-gear presets and their quasi-static characteristics (docs/model.md, Draft gears).

A gear preset is a set of parameter values (``buffer.*``, ``g3``, ``gear_model``)
that the parameter ``gear`` applies to any chain preset: ``--set gear=mt2``.
Values given explicitly still win over the gear's.

``printed``
    Paper Table 1 as printed (the defaults of the parameters themselves):
    Eq. 8 with no stroke limit and a very weak unloading branch.
``mt2``, ``mt3``
    The same Eq. 8 form with a stroke limit, shaped to meet the published
    characteristics quoted in docs/model.md, Draft gears (TB/T 2915 and vendors'
    data sheets; the standard itself is not available to this project):

    ======  ============  =====================  ===============  ================
    gear    rated travel  force at rated travel  rated capacity   absorption ratio
    ======  ============  =====================  ===============  ================
    MT-2    83 mm         <= 2.27 MN             >= 50 kJ         >= 80 %
    MT-3    83 mm         <= 2.0 MN              >= 45 kJ         >= 80 %
    ======  ============  =====================  ===============  ================

    The curve shape is an assumption, not a fit to a measured curve:
    exponential stiffening (``g1 = 30 1/m``) on a small linear term, and an
    unloading branch at 15 % of the loading one (friction wedges hold the
    force back on release). Rate dependence is off (``g3 = 0``): the published
    figures are quasi-static. Beyond the travel the gear goes solid
    (``buffer.K_solid`` = 5e8 N/m, the spec's order 1e8-1e9 N/m). What the
    presets give is computed by :func:`characteristics` and checked by
    ``tests/test_gears.py``; ``heavyhaul gear-info --gear mt2`` prints it.

Capacity is the work of the loading branch over the rated travel; the
absorption ratio is the loop area (loading minus unloading work) over it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping

from .errors import ParameterError

if TYPE_CHECKING:  # numpy loads with characteristics(), not with the gear table
    import numpy as np

RATED = {  # published figures (docs/model.md, Draft gears): travel m, max force N, capacity J
    "mt2": dict(travel=0.083, force=2.27e6, capacity=50e3, ratio=0.80),
    "mt3": dict(travel=0.083, force=2.0e6, capacity=45e3, ratio=0.80),
}


def _shape(F1, F4, unload=0.15, g1=30.0, xmax=0.083):
    vals: dict[str, Any] = {}
    for branch, scale in (("loading", 1.0), ("unloading", unload)):
        vals.update({f"buffer.{branch}.F0": -F1 * scale, f"buffer.{branch}.F1": F1 * scale,
                     f"buffer.{branch}.F2": 0.0, f"buffer.{branch}.g2": 0.0,
                     f"buffer.{branch}.F3": 0.0, f"buffer.{branch}.F4": F4 * scale,
                     f"buffer.{branch}.g1": g1, f"buffer.{branch}.xmax": xmax,
                     f"buffer.{branch}.p": 1.0})
    vals.update({"g3": 0.0, "buffer.travel": 0.083, "buffer.K_solid": 5e8,
                 "gear_model": "eq8_solid"})
    return vals


GEARS: dict[str, Mapping[str, Any]] = {
    "printed": {},
    "mt2": _shape(F1=1.9e5, F4=1.0e5),
    "mt3": _shape(F1=1.7e5, F4=0.9e5),
}


@dataclass(frozen=True)
class Characteristics:
    """A gear closed quasi-statically to ``travel`` and released (SI units)."""

    x: np.ndarray  # stroke, m (0 .. travel)
    f_load: np.ndarray  # loading force, N
    f_unload: np.ndarray  # unloading force, N
    travel: float  # m
    force: float  # force at the end of the stroke, N
    capacity: float  # loading work, J
    released: float  # unloading work (returned), J

    @property
    def absorbed(self) -> float:
        return self.capacity - self.released

    @property
    def ratio(self) -> float:
        return self.absorbed / self.capacity if self.capacity > 0 else math.nan


def characteristics(params, travel: float | None = None, n: int = 2001) -> Characteristics:
    """Close the gear of ``params`` quasi-statically to ``travel`` (default its rated
    travel) and back, through the compiled element the chain uses.

    Eq. 8 models take each branch (sharp switch) at a creeping velocity (1e-6 m/s); the envelope
    model is driven along the stroke and back, its force state following.

    >>> import heavyhaul as hh
    >>> c = characteristics(hh.preset("paper", gear="mt2"))          # doctest: +SKIP
    >>> c.force / 1e6, c.capacity / 1e3, 100 * c.ratio   # MN, kJ, %: 2.202, 58.4, 85.0
    """
    from .models.chain import gear_element
    from .integrate.kernels import drive_element

    if travel is not None and not (isinstance(travel, (int, float)) and math.isfinite(travel)
                                   and travel > 0):
        raise ParameterError("travel", "must be a finite stroke > 0 (m)", travel,
                             "e.g. travel=0.083")
    travel = float(params["buffer.travel"] if travel is None else travel)
    import numpy as np

    x = np.linspace(0.0, travel, n)
    kind, block = gear_element(params, sharp=True)
    p = np.asarray(block, dtype=np.float64)
    path = np.concatenate([x, x[::-1]])  # the top twice: on loading, then on unloading
    v = np.concatenate([np.full(n, 1e-6), np.full(n, -1e-6)])
    f = np.empty_like(path)
    drive_element(kind, p, path, v, f)
    f_load, f_unload = f[:n], f[n:][::-1]
    return Characteristics(x, f_load, f_unload, travel, float(f_load[-1]),
                           float(np.trapezoid(f_load, x)), float(np.trapezoid(f_unload, x)))

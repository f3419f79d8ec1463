"""heavyhaul: nonlinear longitudinal dynamics of heavy-haul train couplers.

The paper's 2-DOF coupler-buffer model (coupler slack with contact angle and
friction, the MT-2 friction draft gear of Eq. 8) as a chain of compiled force
elements, integrated with fixed-step RK4; SI units throughout. The documentation
is in ``docs/`` (``make docs`` builds it as a site).

The names below load on first use, so that ``import heavyhaul`` (and the command
line's ``--help``) does not pay for Numba, xarray and matplotlib until needed.

>>> import heavyhaul as hh
>>> run = hh.simulate("paper", t_end=20.0)             # doctest: +SKIP
>>> sec = hh.poincare("paper", omega=5.654)             # doctest: +SKIP
"""

from __future__ import annotations

from importlib import import_module

from ._simd import prefer_wide_vectors

prefer_wide_vectors()  # before any @njit of the process (see heavyhaul._simd)
from ._lazydask import watch as _watch_xarray

_watch_xarray()  # xarray's first Dataset without importing dask.array (heavyhaul._lazydask)
from ._lazyblas import watch as _watch_numba_blas

_watch_numba_blas()  # Numba's first call without importing scipy.linalg (heavyhaul._lazyblas)
from ._lazyregistry import watch as _watch_numba_cache

_watch_numba_cache()  # cached kernels load without Numba's registries (heavyhaul._lazyregistry)
from .errors import (CoarseStepWarning as CoarseStepWarning, DivergenceError as DivergenceError,
                     FitWarning as FitWarning, HeavyhaulError as HeavyhaulError,
                     ModelWarning as ModelWarning, ParameterError as ParameterError)

#: public name -> (module, attribute): the top-level Python API
_API = {
    "Params": ("params", "Params"), "preset": ("params", "preset"),
    "PRESETS": ("params", "PRESETS"), "load_config": ("params", "load_config"),
    "Model": ("model", "Model"),
    "simulate": ("simulation", "simulate"),
    "orbit_diagram": ("analysis.orbit", "orbit_diagram"),
    "poincare": ("analysis.orbit", "poincare"),
    "orbit_stack": ("sweep.grid", "orbit_stack"),
    "impact_test": ("analysis.impact", "impact_test"),
    "gear_characteristics": ("gears", "characteristics"),
    "fit_gear": ("analysis.fit", "fit_gear"), "read_record": ("analysis.fit", "read_record"),
    "synthetic_record": ("analysis.fit", "synthetic_record"),
    "lyapunov_spectrum": ("analysis.lyapunov", "lyapunov_spectrum"),
    "periodic_orbit": ("analysis.periodic", "periodic_orbit"),
    "flow_map": ("analysis.periodic", "flow_map"),
    "continue_orbit": ("analysis.continuation", "continue_orbit"),
    "lyapunov_exponents": ("analysis.lyapunov", "lyapunov_exponents"),
    "basins": ("analysis.basins", "basins"),
    "regime_map": ("analysis.regime", "regime_map"),
    "save": ("results", "save"), "load": ("results", "load"),
    "plot": ("plot", None),
    "simulate_model": ("model", "simulate_model"), "model_orbit": ("model", "model_orbit"),
}

__all__ = sorted(_API) + ["CoarseStepWarning", "DivergenceError", "FitWarning",
                          "HeavyhaulError", "ModelWarning", "ParameterError", "__version__"]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("heavyhaul")
    except PackageNotFoundError:  # running from a source tree without installing
        return "0+unknown"


def __getattr__(name: str):
    if name == "__version__":  # importlib.metadata costs 0.1 s: only when asked
        globals()[name] = value = _version()
        return value
    if name not in _API:
        raise AttributeError(f"module 'heavyhaul' has no attribute {name!r}")
    module, attr = _API[name]
    mod = import_module(f".{module}", __name__)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__():
    return __all__

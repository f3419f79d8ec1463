"""heavyhaul: nonlinear longitudinal dynamics of heavy-haul train couplers.

The paper's 2-DOF coupler-buffer model (coupler slack with contact angle and
friction, the MT-2 friction draft gear of Eq. 8) as a chain of compiled force
elements, integrated with fixed-step RK4. See README.md and model-spec.md.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("heavyhaul")
except PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0+unknown"

from .errors import (CoarseStepWarning as CoarseStepWarning, DivergenceError as DivergenceError,
                     HeavyhaulError as HeavyhaulError, ModelWarning as ModelWarning,
                     ParameterError as ParameterError)
from .params import PRESETS as PRESETS, Params as Params, preset as preset
from .simulation import simulate as simulate
from .model import Model as Model, model_orbit as model_orbit, simulate_model as simulate_model
from .analysis.orbit import orbit_diagram as orbit_diagram

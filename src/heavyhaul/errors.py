"""Errors and warnings that heavyhaul raises, each with a one-line message."""

import contextlib
import warnings


class HeavyhaulError(Exception):
    """Base class: an error whose message is fit to show a user as it is."""


class ParameterError(HeavyhaulError, ValueError):
    """A parameter or option breaks a rule: names it, the rule, the value and the fix."""

    def __init__(self, name: str, rule: str, value, fix: str):
        self.name, self.rule, self.value, self.fix = name, rule, value, fix
        super().__init__(f"{name} {rule}; got {_shown(value)}. Fix: {fix}.")


def _shown(value) -> str:
    """A value as a user typed it: numpy scalars and arrays as plain numbers."""
    if hasattr(value, "tolist"):  # numpy scalar or array
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_shown(v).strip("'") if not isinstance(v, str) else repr(v)
                               for v in value) + "]"
    return repr(value)


class DivergenceError(HeavyhaulError, ArithmeticError):
    """An integration left the finite or bounded state space."""

    def __init__(self, message: str, t: float, state):
        self.t, self.state = t, state
        super().__init__(message)


class CoarseStepWarning(UserWarning):
    """A user-chosen step resolves the stiffest mode with too few steps."""


class ModelWarning(UserWarning):
    """A model choice that is integrated with known caveats (e.g. the sharp switch)."""


class FitWarning(UserWarning):
    """A gear fit that failed (not converged, parameters not determined) or describes its
    record poorly (residuals far above the record's own noise)."""


@contextlib.contextmanager
def recorded_warnings():
    """Record every warning the block raises (``simplefilter("always")``), to show the
    user, less Numba's notes about its own IR (its pedantic SSA check on the inlined law
    overloads of ``models.lanemath``, which asks for a bug report): they are not about
    the user's run. Yields the list of caught warnings."""
    from numba.core.errors import NumbaIRAssumptionWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.filterwarnings("ignore", category=NumbaIRAssumptionWarning)
        yield caught

"""Resume: a sweep that takes the finished points of a partial result of itself."""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import ModelWarning, ParameterError


def resume_into(old, out, done, param, values, nper, transient, record, integrator, seed,
                direction, lyapunov, rtol=None):
    """Take the finished points of a partial result ``old`` of the same sweep.

    ``nper``: the steps per period of a fixed-step sweep, None with dp5 (whose
    ``steps_per_period`` is a result); ``rtol``: dp5's tolerance, None for rk4 and
    rk4_event (whose results have no ``rtol``), compared as the integrator is."""
    a = old.attrs
    same_values = (param in old.dims and old.sizes[param] == len(values)
                   and np.allclose(old[param].values, values, rtol=1e-12, atol=0))
    checks = [  # argument, the file's, this sweep's, equal
        ("param", a.get("swept"), param, param in old.dims),
        ("values", _span(old[param].values) if param in old.dims else None,
         _span(values), same_values),
        # the integrator before its steps: a dp5 file's steps_per_period are a result
        ("integrator", a.get("integrator"), integrator, a.get("integrator") == integrator),
        ("rtol", a.get("rtol"), rtol, _same_float(a.get("rtol"), rtol)),
        *([] if nper is None else [
            ("steps_per_period", _span(old["steps_per_period"].values)
             if "steps_per_period" in old else None, _span(nper),
             "steps_per_period" in old and same_values
             and np.array_equal(old["steps_per_period"].values, nper))]),
        ("transient", a.get("transient_periods"), transient,
         a.get("transient_periods") == transient),
        ("record", a.get("record_periods"), record, a.get("record_periods") == record),
        ("seed", a.get("seed"), seed, a.get("seed") == seed),
        ("direction", a.get("direction"), direction, a.get("direction") == direction),
        ("lyapunov", bool(a.get("lyapunov")), bool(lyapunov),
         a.get("lyapunov") == int(lyapunov)),
    ]
    if "kernel_result" not in old:
        raise ParameterError("resume", "needs a partial orbit-diagram result",
                             a.get("kind", "another result"), "rerun without resume")
    for option, was, now, equal in checks:
        if not equal:
            raise ParameterError("resume", f"needs a partial result of the same sweep: the "
                                 f"file has {option}={_arg(was)}, this sweep {option}="
                                 f"{_arg(now)}", option,
                                 f"rerun with {option}={_arg(was)} or without resume")
    keep = old["status"].values.astype(str) != "not computed"
    cap = out["rt"].shape[1]
    m = out["strobe"].shape[2]
    if seed == "continue" and out["yend"].shape[1] > m and "element_state_end" not in old:
        warnings.warn("resume: the partial result has no element_state_end (written before "
                      "gear force states were saved), so the next continued point starts the "
                      "gears' force from its mechanical state", ModelWarning, stacklevel=4)
    for j in np.flatnonzero(keep):
        out["strobe"][j] = old["strobe"].values[j]
        out["rt"][j] = old["impact_t"].values[j][:cap]
        out["ry"][j] = old["impact_state"].values[j][:cap]
        out["rs"][j] = old["impact_side"].values[j][:cap]
        out["res"][j] = old["kernel_result"].values[j]
        out["lam"][j, 0] = old["lyapunov"].values[j]
        out["yend"][j, :m] = old["state_end"].values[j]
        if "element_state_end" in old:
            out["yend"][j, m:] = old["element_state_end"].values[j]
        if "cnt" in out:  # dp5's counters
            from ..analysis.orbit import DP5_COUNTERS

            out["cnt"][j] = [old[name].values[j] for name, _ in DP5_COUNTERS]
        done[j] = True


def _same_float(a, b) -> bool:
    """Both absent, or the same number (to rounding of a file's attribute)."""
    if a is None or b is None:
        return a is None and b is None
    return bool(np.isclose(float(a), float(b), rtol=1e-12, atol=0))


def _span(v) -> str:
    """A short text for an array of sweep values: ``a..b (n values)``."""
    v = np.asarray(v)
    if v.size == 0:
        return "[] (no values)"
    return f"{v.min():g}..{v.max():g} ({v.size} values)" if v.size > 1 else f"{v[0]:g}"


def _arg(v) -> str:
    """A value as it follows ``name=`` in a message: names quoted, numbers and spans bare."""
    return repr(v) if isinstance(v, str) and v[:1].isalpha() else str(v)

"""Resume: a sweep that takes the finished points of a partial result of itself."""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import ModelWarning, ParameterError


def resume_into(old, out, done, param, values, nper, transient, record, integrator, seed,
            direction, lyapunov):
    """Take the finished points of a partial result ``old`` of the same sweep."""
    same = (param in old.dims and old.sizes[param] == len(values)
            and np.allclose(old[param].values, values, rtol=1e-12, atol=0)
            and "kernel_result" in old
            and np.array_equal(old["steps_per_period"].values, nper)
            and (old.attrs.get("transient_periods"), old.attrs.get("record_periods"),
                 old.attrs.get("integrator"), old.attrs.get("seed"), old.attrs.get("direction"),
                 old.attrs.get("lyapunov")) == (transient, record, integrator, seed, direction,
                                                int(lyapunov)))
    if not same:
        raise ParameterError("--resume", "needs a partial result of the same sweep (parameter, "
                             "values, steps, periods, integrator, seed)", param,
                             "rerun without --resume or with the original options")
    keep = old["status"].values.astype(str) != "not computed"
    cap = out["rt"].shape[1]
    m = out["strobe"].shape[2]
    if seed == "continue" and out["yend"].shape[1] > m and "element_state_end" not in old:
        warnings.warn("--resume: the partial result has no element_state_end (written before "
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
        done[j] = True

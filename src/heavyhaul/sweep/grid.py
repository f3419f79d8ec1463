"""Two parameters: one orbit diagram per value of the second (the paper's Figs. 15, 19)."""

from __future__ import annotations

from typing import Callable, Sequence

from ..errors import ParameterError


def orbit_stack(params, param: str, values: Sequence[float], param2: str,
                values2: Sequence[float], *,
                progress_for: Callable[[float], Callable[[int, int], None]] | None = None,
                **kw) -> tuple[xr.Dataset, list[xr.Dataset]]:
    """Orbit diagrams over ``param`` at every value of ``param2``, stacked over ``param2``.

    ``params``: a Model or a preset's parameters; ``kw``: the options of
    :func:`heavyhaul.analysis.orbit.orbit_diagram` (``checkpoint`` and ``resume``
    excepted: each diagram is whole or missing). ``progress_for(v2)`` gives the
    progress callback of the diagram at ``v2``. An interrupted diagram ends the
    stack there; the diagrams done are returned (the last one partial). Returns the
    stacked Dataset and the list of diagrams.

    >>> import heavyhaul as hh
    >>> stacked, diagrams = hh.orbit_stack("paper", "omega", [4.0, 5.0], "Ft",
    ...                                    [4e5, 5e5], transient=30, record=30)  # doctest: +SKIP
    >>> hh.plot.orbit_stack(stacked)                                             # doctest: +SKIP
    """
    import xarray as xr

    from ..analysis.orbit import orbit_diagram
    from ..model import as_model

    if "checkpoint" in kw or "resume" in kw:
        raise ParameterError("resume", "works for one swept parameter", param2,
                             "rerun the stacked diagram without resume")
    model = as_model(params)
    values2 = model.sweep_values(param2, values2, "values2", "e.g. values2=[1e5, 2e5, 3e5]")
    results = []
    for v2 in values2:
        ds = orbit_diagram(model.at(param2, float(v2)), param, values,
                           progress=progress_for(float(v2)) if progress_for else None, **kw)
        ds.attrs[f"stack_{param2}"] = float(v2)
        results.append(ds)
        if not ds.attrs["complete"]:
            break
    unit, doc = model.param_info(param2)
    coord = xr.DataArray(values2[:len(results)], dims=param2, name=param2,
                         attrs={"units": unit, "long_name": doc})
    stacked = xr.concat(results, dim=coord, combine_attrs="drop_conflicts")
    stacked.attrs["stacked_over"] = param2
    stacked.attrs["complete"] = int(all(r.attrs["complete"] for r in results)
                                    and len(results) == values2.size)
    return stacked, results

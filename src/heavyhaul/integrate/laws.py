"""The element laws compiled once each, for the kernels that call them.

``models.elements`` writes every law once, ``@njit(inline="always")``: Numba copies
the law's IR into each call site, which the SIMD lanes need (a whole RK4 stage in one
loop body, for LLVM to vectorise). Elsewhere that copy is compile time and nothing
more: the core kernels call the dispatchers at dozens of sites, and every generated
accelerator copied the laws again for its own chain. Copying is where Numba's compile
time goes (``benchmarks/results/suite_compile.md``). So the core kernels and the
accelerators call these twins instead: the same Python functions compiled on their
own, with the kernels' flags and the helpers they call inlined into them, cached
once per signature and shared by every kernel and every chain. LLVM may inline a twin
or call it (the paper accelerator calls its Eq. 8 law: 15 % per step with the sharp
switch, ``benchmarks/first_call.py``).
"""

from __future__ import annotations

from numba import njit

from ..models import elements as el
from ._cache import guard

guard(el.__file__)  # a twin's cache entry holds the helpers it inlined: tie it to them
guard(el.__file__.replace("elements.py", "_dispatch.py"))

FLAGS = dict(cache=True, error_model="numpy", fastmath={"contract"})  # the kernels' own


def twin(law):
    """``law`` (an ``inline="always"`` dispatcher) compiled on its own."""
    return njit(**FLAGS)(law.py_func)


commit_branch = twin(el.commit_branch)
commit_state = twin(el.commit_state)
element_forces = twin(el.element_forces)
envelope_bounds = twin(el.envelope_bounds)
force = twin(el.force)
force_natural = twin(el.force_natural)
init_state = twin(el.init_state)
located_rate = twin(el.located_rate)
inside = twin(el.inside)
natural_mode = twin(el.natural_mode)
partials = twin(el.partials)
state_scale = twin(el.state_scale)
switching = twin(el.switching)
switching_state = twin(el.switching_state)
transition = twin(el.transition)

# the one-pass laws the generated accelerators call by name
ONE_PASS = sorted({el.one_pass_law(k.code).split("(")[0] for k in el.KINDS
                   if el.one_pass_law(k.code)})
globals().update({name: twin(getattr(el, name)) for name in ONE_PASS})

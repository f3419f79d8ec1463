"""The element laws' compiled twins (heavyhaul.integrate.laws)."""

import numpy as np
from numba import njit

import heavyhaul as hh
from heavyhaul.models import elements as el
from heavyhaul.models.chain import build_chain


def test_the_kernels_call_the_laws_compiled_once_not_copies_of_them():
    # Numba's IR inlining copies a law into every call site, and that copying was most of
    # the compile time: the core kernels and the accelerators call the twins instead
    from heavyhaul.integrate import codegen, dp5, kernels, laws, sections, variational
    uses = {kernels: ("commit_state", "element_forces", "force", "force_natural",
                      "init_state", "natural_mode", "switching", "transition", "_inside"),
            variational: ("envelope_bounds", "partials", "switching", "transition", "_inside"),
            dp5: ("switching", "transition", "_inside"), sections: ("state_scale",)}
    for mod, names in uses.items():
        for name in names:
            twin = getattr(laws, name.lstrip("_"))
            assert getattr(mod, name) is twin, (mod.__name__, name)
            assert twin.targetoptions.get("inline", "never") == "never"
            assert twin.py_func is getattr(el, name.lstrip("_")).py_func
    assert laws.ONE_PASS and all(getattr(laws, n).targetoptions.get("inline", "never") ==
                                 "never" for n in laws.ONE_PASS)
    src = codegen._source(codegen.structure(build_chain(hh.preset("paper")).pack()))
    assert "from heavyhaul.integrate.laws import " + ", ".join(laws.ONE_PASS) in src


def test_a_twin_is_its_law_bit_for_bit():
    # the same function compiled on its own: inlined into a kernel or called, every kind
    # on every branch gives the same bits (the paper chain's elements, random states)
    from heavyhaul.integrate import kernels, laws

    assert laws.FLAGS == kernels.FLAGS  # the kernels' flags: contraction, error model

    @njit(**kernels.FLAGS)
    def inlined(kind, p, o, s, so, u, w, mode):
        return el.force(kind, p, o, s, so, u, w, 0.3, mode)

    pk = build_chain(hh.preset("paper", gear_model="envelope")).pack()
    s = pk.state0()
    s[:] = 0.0
    rng = np.random.default_rng(1)
    for e, kind in enumerate(pk.kind):
        for u, w in rng.normal(0.0, [0.05, 0.3], (40, 2)):
            for mode in range(4):
                args = (kind, pk.p, pk.off[e], s, max(pk.soff[e], 0), u, w, mode)
                assert laws.force(*args[:6], args[6], 0.3, mode) == inlined(*args)

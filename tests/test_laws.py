"""The element laws' compiled twins (heavyhaul.integrate.laws)."""

import re

import numpy as np
import pytest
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


def test_the_lane_kernels_inline_each_kinds_own_law_not_the_dispatcher():
    # the lanes inline the laws (their vector loop needs them in its body), and an inlined
    # dispatcher copies every kind's law into each call site before the others are pruned
    from heavyhaul.integrate import codegen, lanes

    dispatchers = ("force", "force_natural", "switching", "inside", "commit_state")
    for kw, kinds in (({}, ("contact", "eq8")), ({"gear_model": "envelope"},
                                                  ("contact", "envelope"))):
        pk = build_chain(hh.preset("paper", **kw)).pack()
        row = np.concatenate([pk.p, np.ones(pk.minv.shape[0])])
        for event in (False, True):
            src = lanes._source(codegen.structure(pk), dict(lanes.form(pk, row)), event)
            calls = set(re.findall(r"\b([A-Za-z_]\w*)\(", src))
            assert not calls & set(dispatchers), calls & set(dispatchers)
            assert {f"{k}_{'force' if event else 'force_natural'}" for k in kinds} - {
                "envelope_force_natural"} <= calls


def test_a_kinds_own_call_renames_its_arguments_and_takes_the_protocols_default():
    call = el.law_call("force", el.CONTACT, p="lp", o="25", s="ls", so="-1", u="u1", w="w1",
                       t="0.0", mode="md1")
    assert call == "contact_force(lp, 25, u1, w1, md1)"
    assert el.law_call("commit_state", el.ENVELOPE, p="lp", o="0", s="S", so="2", u="u", w="w") \
        == "envelope_commit(lp, 0, S, 2, u, w)"
    assert el.law_call("switching", el.SPRING, p="p", o="0", u="u", w="w", mode="m",
                       k="0") == "math.nan"
    assert el.law_call("force_natural", el.EQ8, p="q", o="3", s="s", so="-1", u="x", w="y",
                       t="0.0") == "eq8_force_natural(q, 3, x, y)"
    with pytest.raises(TypeError, match="takes"):
        el.law_call("force", el.CONTACT, p="lp")


def test_a_lane_module_holds_the_vector_step_of_its_method_alone():
    # each vector step was about half a lane module's compile; a sweep runs one method
    from heavyhaul.integrate import codegen, lanes

    pk = build_chain(hh.preset("paper")).pack()
    for event, own, other in ((False, "step_plain", "step_event"),
                              (True, "step_event", "step_plain")):
        src = lanes._source(codegen.structure(pk), {}, event)
        assert f"def {own}(" in src and f"def {other}(" not in src
        assert f"step_vector = {own}" in src

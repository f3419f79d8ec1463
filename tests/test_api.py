"""The Python API is first class: every top-level function documented with units and an
example, and the examples that run here are true."""

import doctest
import importlib
import inspect

import pytest

import heavyhaul as hh

CALLABLES = sorted(n for n in hh._API if callable(getattr(hh, n)) and n != "plot")


@pytest.mark.parametrize("name", CALLABLES)
def test_every_top_level_function_has_an_example(name):
    # orbit_diagram, sections, the impact test, fitting and the Lyapunov tools were not
    # at the top level, and their docstrings showed no call
    doc = inspect.getdoc(getattr(hh, name)) or ""
    assert ">>> " in doc, f"heavyhaul.{name} has no example"


def test_the_figures_are_documented_with_an_example_each():
    for name in ("time_history", "phase_planes", "orbit", "poincare", "orbit_stack",
                 "impact_loops", "gear_fit"):
        assert ">>> " in (getattr(hh.plot, name).__doc__ or ""), name


@pytest.mark.parametrize("module", ["heavyhaul.params", "heavyhaul.model", "heavyhaul"])
def test_the_examples_that_run_are_true(module):
    mod = importlib.import_module(module)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS, extraglobs={"hh": hh})
    assert result.failed == 0
    if module != "heavyhaul":
        assert result.attempted > 0


def test_the_top_level_names_load_on_first_use():
    import subprocess
    import sys
    code = ("import sys, heavyhaul as hh\n"
            "assert 'numba' not in sys.modules and 'xarray' not in sys.modules\n"
            "f = hh.orbit_diagram\n"
            "assert 'numba' in sys.modules and f.__module__ == 'heavyhaul.analysis.orbit'\n"
            "assert set(dir(hh)) >= {'poincare', 'impact_test', 'fit_gear', 'lyapunov_spectrum'}\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_command_line_parses_its_options_without_pydantic():
    """Typer 0.29 coerces every option through pydantic, 0.1 s of each call's start
    (docs/speed.md): pyproject asks for typer < 0.29, and a command's parse must not
    import pydantic (this fails if a newer Typer is installed)."""
    import subprocess
    import sys
    code = ("import sys\nfrom heavyhaul.cli import main\n"
            "sys.argv = ['heavyhaul', 'params', '--set', 'omega=5']\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            "assert 'pydantic' not in sys.modules, 'pydantic imported'\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]

"""Errors in the words of the caller: Python arguments from Python, flags from the CLI;
and a command line whose --help and params start without the numerical stack."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

import heavyhaul as hh
from heavyhaul.cli.common import command_flags, in_cli_words
from heavyhaul.errors import ParameterError

SRC = Path(hh.__file__).parent
FLAG = re.compile(r"(?<![\w-])--[a-z]")
RAISERS = {"ParameterError", "warn", "_check_int", "_positive", "sweep_values"}


def _strings(node):
    for n in ast.walk(node):
        if isinstance(n, ast.Constant) and isinstance(n.value, str):
            yield n.value


def test_library_messages_name_python_arguments_not_flags():
    # "e.g. --t-end 20" told a Python user to type a flag: every message raised
    # outside the command line names the Python argument (the CLI translates)
    bad = []
    for path in SRC.rglob("*.py"):
        if "cli" in path.relative_to(SRC).parts or path.name.startswith("_"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.Call):
                continue
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            if name in RAISERS:
                for s in _strings(node):
                    if FLAG.search(s) and "`heavyhaul " not in s:  # a quoted command may
                        bad.append(f"{path.relative_to(SRC)}:{node.lineno}: {s!r}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("call,needle", [
    (lambda: hh.simulate("paper", t_end=-1.0), "t_end must be a finite number > 0; got -1.0. "
     "Fix: give the end time in s, e.g. t_end=20."),
    (lambda: hh.simulate("paper", integrator="euler"), "use integrator='rk4_event'"),
    (lambda: hh.orbit_diagram("paper", "omega", [5.0], transient=-1), "e.g. transient=300"),
    (lambda: hh.impact_test("paper", v0=[-3]), "e.g. v0=[3, 5, 7, 9]"),
    (lambda: hh.preset("paper", gear="nope"), "use e.g. gear='printed'"),
])
def test_python_errors_name_the_python_argument(call, needle):
    with pytest.raises(ParameterError) as e:
        call()
    assert needle in str(e.value) and not FLAG.search(str(e.value))


def _flags(command):
    from typer.main import get_command

    from heavyhaul.cli import app
    return command_flags(get_command(app).commands[command])


def test_the_command_line_shows_its_own_flags():
    sim, orb = _flags("simulate"), _flags("orbit-diagram")
    e = ParameterError("t_end", "must be > 0", -1.0, "e.g. t_end=20")
    assert in_cli_words(e, sim) == "--t-end must be > 0; got -1.0. Fix: e.g. --t-end 20."
    e = ParameterError("x0", "must have 4 numbers", [1.0], "e.g. x0=[0.05, -0.05, 0.01, 0.05]")
    assert in_cli_words(e, sim).endswith("Fix: e.g. --x0 0.05,-0.05,0.01,0.05.")
    e = ParameterError("omega", "must be > 0", -1.0, "e.g. omega=5.654")
    assert in_cli_words(e, sim) == "--set omega must be > 0; got -1.0. Fix: e.g. --set omega=5.654."
    e = ParameterError("client", "needs seed='fixed'", "local", "use seed='fixed'")
    assert in_cli_words(e, orb) == ("--dask needs --seed fixed; got 'local'. "
                                    "Fix: use --seed fixed.")
    e = ParameterError("resume", "differs: lyapunov=True", None, "rerun with lyapunov=False")
    assert in_cli_words(e, orb).endswith("differs: (no --no-lyapunov); got None. "
                                         "Fix: rerun with --no-lyapunov.")
    e = ParameterError("fix", "x", 1, "hold one, e.g. fix={'buffer.loading.p': 1.0}")
    assert in_cli_words(e, _flags("fit-gear")).endswith("e.g. --fix buffer.loading.p=1.0.")
    # a name the command does not have stays as it is
    e = ParameterError("check_step", "x", 1, "use check_step=True")
    assert in_cli_words(e, _flags("poincare")).endswith("Fix: use check_step=True.")


def test_a_command_line_error_names_the_flag(tmp_path):
    r = subprocess.run([sys.executable, "-m", "heavyhaul", "simulate", "--t-end", "-1"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr == ("error: --t-end must be a finite number > 0; got -1.0. Fix: give the "
                        "end time in s, e.g. --t-end 20.\n")


HEAVY = ("numpy", "numba", "xarray", "matplotlib", "scipy")


@pytest.mark.parametrize("args", [["--help"], ["params"], ["simulate", "--help"]])
def test_help_and_params_start_without_the_numerical_stack(args):
    # every command paid ~2 s of imports (numba, xarray, matplotlib) before it parsed
    # its arguments; --help and params need none of them
    code = ("import sys; sys.argv = ['heavyhaul'] + %r\n"
            "from heavyhaul.cli import main\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            "print('LOADED', sorted(m for m in %r if m in sys.modules))" % (args, HEAVY))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-1] == "LOADED []"


def test_numbas_notes_on_its_own_ir_stay_out_of_recorded_warnings():
    # the commands and the report record every warning ("always") to show it; Numba's
    # pedantic SSA check on the inlined law overloads (a cold compile of simulate printed
    # 50 of them, each asking for a Numba bug report) must not be among them
    import warnings

    from numba.core.errors import NumbaIRAssumptionWarning

    from heavyhaul.errors import recorded_warnings

    with recorded_warnings() as caught:
        warnings.warn("variable 'x' is not in scope.", NumbaIRAssumptionWarning)
        for _ in range(2):  # "always": both, though from one line
            warnings.warn("a coarse step", hh.CoarseStepWarning)
    assert [str(w.message) for w in caught] == ["a coarse step"] * 2
    # and no block records everything by itself: each goes through recorded_warnings
    src = Path(hh.__file__).parent
    for f in sorted(src.rglob("*.py")):
        if f.name != "errors.py":
            assert 'simplefilter("always")' not in f.read_text(), f

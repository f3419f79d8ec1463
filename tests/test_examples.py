"""The examples: the tour notebook runs from top to bottom and draws its figures, and
every TOML run file in examples/ loads into valid parameters and runs the commands its
first line names (examples/*.toml, examples/tour.ipynb; issue 12)."""

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import heavyhaul as hh
from heavyhaul.cli.simulate import RUN_KEYS
from heavyhaul.params import PRESETS, from_config, load_config
from heavyhaul.results import load

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SRC = ROOT / "src"
TOUR = EXAMPLES / "tour.ipynb"
CONFIGS = sorted(EXAMPLES.glob("*.toml"))

# what the tour must show: a simulation, a Poincare map, an orbit diagram, an impact
# test and a fit, each with its figure
TOUR_FIGURES = {"time_history", "phase_planes", "poincare", "orbit", "impact_loops", "gear_fit"}


def _with_src(env: dict) -> dict:
    """``env`` with this tree's sources first on the path, whatever is installed."""
    env = dict(env)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(SRC), env.get("PYTHONPATH")) if p)
    return env


# -- the tour notebook ------------------------------------------------------------------

def _figure_calls(source: str) -> set[str]:
    return set(re.findall(r"hh\.plot\.(\w+)\(", source))


def test_the_tour_is_committed_without_outputs():
    # the repository keeps the notebook small; running it is what proves it (below)
    nb = json.loads(TOUR.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code and all(not c["outputs"] and c["execution_count"] is None for c in code), \
        "clear the outputs of examples/tour.ipynb before committing it"
    assert nb["metadata"]["kernelspec"]["name"] == "python3"
    calls = set().union(*(_figure_calls("".join(c["source"])) for c in code))
    assert TOUR_FIGURES <= calls, f"the tour draws no {sorted(TOUR_FIGURES - calls)}"


def test_the_tour_notebook_runs(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat", reason="nbformat is not installed "
                                   "(pip install -e '.[test]')")
    nbclient = pytest.importorskip("nbclient", reason="nbclient is not installed "
                                   "(pip install -e '.[test]')")
    pytest.importorskip("ipykernel", reason="ipykernel is not installed, so no Python "
                        "kernel can run the notebook (pip install -e '.[test]')")
    # the kernel is this interpreter, with this tree's sources: a kernelspec "python3" of
    # its own, first on JUPYTER_PATH, so that no other installed python3 kernel is taken
    spec = tmp_path / "jupyter" / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (heavyhaul tests)", "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("PYTHONPATH", _with_src(os.environ)["PYTHONPATH"])
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")

    nb = nbformat.read(TOUR, as_version=4)
    n_cells = len(nb.cells)
    # a first cell, not in the file, that says which interpreter and sources ran
    nb.cells.insert(0, nbformat.v4.new_code_cell(
        "import sys, heavyhaul\n"
        f"assert sys.executable == {sys.executable!r}, sys.executable\n"
        f"assert heavyhaul.__file__.startswith({str(SRC)!r}), heavyhaul.__file__\n"))
    client = nbclient.NotebookClient(nb, kernel_name="python3", timeout=600,
                                     resources={"metadata": {"path": str(EXAMPLES)}})
    client.execute()  # raises CellExecutionError, with the cell and its traceback, on error
    assert len(nb.cells) == n_cells + 1

    drawn = set()
    for cell in nb.cells[1:]:
        if cell.cell_type != "code":
            continue
        assert not [o for o in cell.outputs if o.output_type == "error"]
        stderr = "".join(o.text for o in cell.outputs
                         if o.output_type == "stream" and o.name == "stderr")
        assert not re.search(r"CoarseStepWarning|ModelWarning|FitWarning|DivergenceError",
                             stderr), f"the tour warns in\n{cell.source}\n{stderr}"
        calls = _figure_calls(cell.source)
        if calls:
            images = [o for o in cell.outputs if "image/png" in o.get("data", {})]
            assert images, f"no figure shown by the cell\n{cell.source}"
            drawn |= calls
    assert TOUR_FIGURES <= drawn


# -- the TOML run files -----------------------------------------------------------------

# the smallest run of each command; appended after the file's example command line, so
# its values win (the last of a repeated option counts)
TINY = {
    "simulate": ["--t-end", "0.2", "--t-save-from", "0.1"],
    "analyse": ["--transient", "2", "--record", "2", "--out-dir", "analysis"],
    "poincare": ["--transient", "2", "--record", "2", "--no-lyapunov"],
    "orbit-diagram": ["--values", "4.45", "--transient", "2", "--record", "2", "--no-lyapunov"],
    "impact-test": ["--v0", "5"],
    "gear-info": [],
    "params": [],
}
RESULT = {"simulate": "run.nc", "analyse": "analysis/run.nc", "poincare": "poincare.nc",
          "orbit-diagram": "orbit.nc", "impact-test": "impact.nc"}


def _header(path: Path) -> tuple[list[str], list[str]]:
    """The commands a run file is for (its first line, ``# For: heavyhaul a, b``) and its
    example command line (its second, ``# Example: heavyhaul a --config examples/...``)."""
    lines = path.read_text().splitlines() + ["", ""]
    m = re.fullmatch(r"# For: heavyhaul ([\w-]+(?:, [\w-]+)*)", lines[0].strip())
    commands = m.group(1).split(", ") if m else []
    example = lines[1].strip()
    argv = shlex.split(example[len("# Example: "):]) if example.startswith("# Example: ") else []
    return commands, argv


def _runs():
    for path in CONFIGS:
        for command in _header(path)[0] or ["(none stated)"]:
            yield pytest.param(path, command, id=f"{path.stem}-{command}")


def test_there_are_example_run_files_for_the_main_commands():
    named = {c for p in CONFIGS for c in _header(p)[0]}
    assert {"simulate", "poincare", "orbit-diagram", "impact-test", "gear-info"} <= named
    assert {"paper.toml", "twocar.toml", "mt2_gear.toml"} <= {p.name for p in CONFIGS}


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_an_example_run_file_says_what_it_is_for_and_loads(path):
    commands, example = _header(path)
    assert commands, f"{path.name}: the first line must be '# For: heavyhaul COMMAND, ...'"
    assert all(c in TINY for c in commands), f"{path.name} names an unknown command"
    assert example[:2] == ["heavyhaul", example[1]] and example[1] in commands, \
        f"{path.name}: the second line must be '# Example: heavyhaul COMMAND ...', a command of the first"
    assert f"examples/{path.name}" in example, f"{path.name}: its example must use --config examples/{path.name}"
    cfg = load_config(path)
    assert cfg["preset"] in PRESETS and cfg["params"], f"{path.name}: a preset and [params]"
    P = from_config(path)
    assert P.preset.name == cfg["preset"]
    for key, value in cfg["params"].items():  # every value of the file is the one in force
        assert P[key] == P.spec(key).check(value), key
        assert P.origin[key] == path.name
    run = cfg["run"]
    if run:
        # only simulate reads [run]; a file for other commands would mislead with one
        assert "simulate" in commands, f"{path.name}: [run] is read by simulate only"
        assert set(run) <= RUN_KEYS
        if "x0" in run:
            assert len(run["x0"]) == len(P.preset.x0)


def _comments(path: Path) -> dict[str, str]:
    """Each parameter of a run file's [params] -> the comment on its line."""
    out, table = {}, None
    for line in path.read_text().splitlines():
        head = re.match(r"\[([\w.]+)\]", line.strip())
        if head:
            table = head.group(1)
            continue
        m = re.match(r"\s*([\w.]+)\s*=\s*[^#]*#\s*(.*)", line)
        if m and table and (table == "params" or table.startswith("params.")):
            out[(table + "." + m.group(1)).removeprefix("params.")] = m.group(2)
    return out


def test_paper_toml_is_the_paper_preset_spelled_out_with_the_sources():
    path = EXAMPLES / "paper.toml"
    P, Q = from_config(path), hh.preset("paper")
    assert dict(P) == dict(Q)  # exactly the preset's defaults
    assert set(P.explicit) == set(Q)  # every one of them written out
    run = load_config(path)["run"]
    assert run["x0"] == list(PRESETS["paper"].x0)  # the paper's Section 3.1
    notes = _comments(path)
    assert set(notes) == set(Q), "every parameter on its own line, with a comment"
    for name, note in notes.items():
        source = Q.spec(name).source
        if source.startswith("paper"):  # "paper Table 2" -> the comment says "Table 2"
            for ref in re.findall(r"(?:Table|Section|Fig\.) [\w.()]+", source):
                assert ref in note, f"{name}: the comment should cite {ref} ({source})"
        elif source.startswith("assumption"):
            assert "assumption" in note, f"{name}: the comment should say it is an assumption"
        unit = Q.spec(name).unit
        if unit not in ("", "1"):
            assert note.startswith(unit + ","), f"{name}: the comment should start with its unit {unit}"


@pytest.mark.parametrize("path, command", list(_runs()))
def test_an_example_run_file_runs_the_commands_it_names(tmp_path, path, command):
    assert command in TINY, f"{path.name}: no command stated on its first line"
    _, example = _header(path)
    if example[1] == command:  # the example line itself, shrunk
        args = [str(EXAMPLES / a[len("examples/"):]) if a.startswith("examples/") else a
                for a in example[2:]]
    else:
        args = ["--config", str(path)]
    r = subprocess.run([sys.executable, "-m", "heavyhaul", command, *args, *TINY[command]],
                       cwd=tmp_path, capture_output=True, text=True, env=_with_src(os.environ),
                       timeout=600)
    assert r.returncode == 0, f"{command} {' '.join(args)}:\n{r.stdout}\n{r.stderr}"
    assert "warning" not in r.stderr.lower(), r.stderr
    P = from_config(path)
    cfg = load_config(path)
    if command in RESULT:  # the result says it ran the file's model
        out = RESULT[command]
        if command == "simulate" and "--out" not in args:
            out = cfg["run"].get("out", out)
        ds = load(tmp_path / out)
        assert ds.attrs["config"] == path.name
        assert ds.attrs["what_ran"] == P.describe()
        if command == "simulate":  # and [run] was read
            for key in ("x0", "integrator"):
                if key in cfg["run"]:
                    got = ds.attrs[key]
                    assert (list(got) == cfg["run"][key]) if key == "x0" else got == cfg["run"][key]
    elif command == "gear-info":
        words = " ".join(r.stdout.split())
        assert P.describe() in words, words
        assert re.search(r"force at travel \(MN\)\W*\d", r.stdout), r.stdout
    elif command == "params":
        assert f"preset '{P.preset.name}'" in r.stdout

"""The README and the documentation site: they build, their links resolve, and they
stand alone (no references to files outside the clone, no history in place of reference).

``make test`` runs this in CI: the site is built with ``mkdocs build --strict`` and the
validation settings of ``mkdocs.yml``, which turn a broken link, a missing anchor, a page
left out of the navigation or an API reference that does not resolve into an error.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
CONFIG = ROOT / "mkdocs.yml"

needs_mkdocs = pytest.mark.skipif(
    importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("mkdocstrings") is None,
    reason="mkdocs and mkdocstrings are not installed (pip install -e '.[docs]'; make does)")

# What the pages must not lean on: internal files that are not in the clone, and the
# tracker's issue numbers (history belongs in git log and CHANGELOG.md).
FORBIDDEN = [re.compile(p, re.IGNORECASE) for p in
             (r"model-spec", r"design-notes", r"shared/", r"issue\s*#?\s*\d")]

LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
REF_LINK = re.compile(r"^\s*\[[^\]]+\]:\s*(\S+)", re.MULTILINE)


def _mkdocs(config: Path, site: Path) -> subprocess.CompletedProcess:
    # not --quiet: it drops the warnings before --strict counts them, and the build passes
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                           "--config-file", str(config), "--site-dir", str(site)],
                          cwd=config.parent, capture_output=True, text=True, timeout=300)


@needs_mkdocs
def test_the_site_builds_strictly(tmp_path):
    out = _mkdocs(CONFIG, tmp_path / "site")
    assert out.returncode == 0, out.stdout + out.stderr
    assert (tmp_path / "site" / "python" / "index.html").exists()
    # the API reference was rendered, not left as a ':::' line
    api = (tmp_path / "site" / "python" / "index.html").read_text()
    assert 'id="heavyhaul.simulation.simulate"' in api and ":::" not in api


@needs_mkdocs
def test_the_strict_build_fails_on_a_broken_link(tmp_path):
    # the repository's own validation settings, on a page with a link to nowhere
    import yaml

    cfg = yaml.safe_load(CONFIG.read_text())
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("# Home\n\n[gone](missing.md) and [anchor](#nowhere)\n")
    cfg.update(docs_dir=str(docs), nav=[{"Home": "index.md"}], plugins=["search"])
    config = tmp_path / "mkdocs.yml"
    config.write_text(yaml.safe_dump(cfg))
    out = _mkdocs(config, tmp_path / "site")
    assert out.returncode != 0
    assert "missing.md" in out.stdout + out.stderr


@pytest.mark.parametrize("page", [README, *DOCS], ids=lambda p: p.relative_to(ROOT).as_posix())
def test_pages_stand_alone(page):
    text = page.read_text()
    for pattern in FORBIDDEN:
        hit = pattern.search(text)
        assert hit is None, f"{page.name} mentions {hit.group(0)!r}"


def test_what_users_read_in_the_code_stands_alone_too():
    # heavyhaul params printed "model-spec.md 3" as a default's source, and warnings cited
    # it: a file that is not in the clone
    files = [p for d in ("src", "benchmarks", "examples", "tools") for p in (ROOT / d).rglob("*")
             if p.suffix in (".py", ".c", ".h", ".toml", ".ipynb", ".md")]
    for p in files:
        text = p.read_text()
        for pattern in FORBIDDEN[:3]:
            hit = pattern.search(text)
            assert hit is None, f"{p.relative_to(ROOT)} mentions {hit.group(0)!r}"


def test_every_relative_link_of_the_readme_resolves():
    text = README.read_text()
    targets = LINK.findall(text) + REF_LINK.findall(text)
    assert targets, "the README links into docs/"
    for target in targets:
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # a URL, or an anchor of the README itself
        path = (ROOT / target.split("#", 1)[0]).resolve()
        assert path.is_file() and ROOT in path.parents, f"README links to {target}: not a file here"


def test_the_readme_starts_with_the_two_commands():
    blocks = re.findall(r"^```[^\n]*\n(.*?)^```", README.read_text(), re.MULTILINE | re.DOTALL)
    assert blocks, "the README has no code block"
    commands = [line.split("#", 1)[0].strip() for line in blocks[0].splitlines()]
    assert commands == ["make demo", "make test"]


def _mutations():
    if "mutate" not in sys.modules:  # its dataclass looks its module up there
        spec = importlib.util.spec_from_file_location("mutate", ROOT / "tools" / "mutate.py")
        sys.modules["mutate"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["mutate"])
    return sys.modules["mutate"].MUTATIONS


def test_the_readme_states_the_mutation_count():
    # updated with tools/mutate.py's list; the wording is what one greps for
    m = re.search(r"\((\d+) mutations, hours on 2 cores", README.read_text())
    assert m and int(m.group(1)) == len(_mutations())


def test_mutate_refuses_a_name_it_does_not_know(capsys, monkeypatch):
    """An unknown ``--only`` name once left no mutation to run and no test named, and
    pytest with no test named ran the whole suite on the unmutated copy."""
    _mutations()
    mutate = sys.modules["mutate"]

    def no_copy(*a):
        raise AssertionError("mutate went on to copy the package")

    monkeypatch.setattr(mutate, "_copy_tree", no_copy)
    assert mutate.main(["--only", "no-such-mutation"]) == 2
    assert "no-such-mutation" in capsys.readouterr().err


def test_every_mutation_still_applies_to_the_source():
    """make mutate refuses to start when a mutation's line no longer occurs exactly once
    (an edit of the source moved it), and only a full run would show that: each line is
    checked here, with the tests it names."""
    stale, missing = [], []
    names = [m.name for m in _mutations()]
    assert len(set(names)) == len(names), "two mutations share a name"
    for m in _mutations():
        n = (ROOT / "src" / "heavyhaul" / m.path).read_text().count(m.old)
        if n != 1:
            stale.append(f"{m.name}: its line occurs {n} times in {m.path}")
        for node in m.tests:
            path, _, name = node.partition("::")
            test = ROOT / "tests" / path
            if not test.exists() or (name and not re.search(
                    rf"def {re.escape(name.split('[')[0])}\b", test.read_text())):
                missing.append(f"{m.name}: no test {node}")
    assert not stale + missing, "update tools/mutate.py:\n" + "\n".join(stale + missing)


def test_make_test_starts_the_longest_files_first():
    """make test hands whole files to its workers in conftest's order (pytest-xdist would
    reorder them by their number of tests): every name there is a test file, and the
    Makefile keeps the order."""
    from conftest import LONGEST_FIRST
    here = Path(__file__).parent
    assert [f for f in LONGEST_FIRST if not (here / f).is_file()] == []
    make = (here.parent / "Makefile").read_text().splitlines()
    line = next(x for x in make if "-m pytest" in x and "-n $(JOBS)" in x)
    assert "--dist loadfile" in line and "--no-loadscope-reorder" in line

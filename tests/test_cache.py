"""The kernel-cache guard (heavyhaul.integrate._cache)."""

import pytest


@pytest.mark.parametrize("user_dir", [False, True])
def test_cache_guard_drops_stale_kernels_wherever_numba_keeps_them(tmp_path, monkeypatch,
                                                                   user_dir):
    # a kernel cached against other force laws must not be loaded, with the caches beside
    # the sources or under NUMBA_CACHE_DIR
    from numba.core import config
    from heavyhaul.integrate import _cache
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "nb") if user_dir else "")
    src = tmp_path / "pkg" / "mod.py"
    src.parent.mkdir()
    src.write_text("")
    folder = _cache._cache_folder(src)
    assert (folder.parent == tmp_path / "nb") == user_dir
    folder.mkdir(parents=True)
    stale = [folder / "mod.f-1.py311.nbi", folder / "mod.f-1.py311.1.nbc"]
    for f in stale:
        f.write_text("x")
    (folder / "mod.elements-digest").write_text("an older digest")
    _cache.guard(str(src))
    assert not any(f.exists() for f in stale)
    assert (folder / "mod.elements-digest").read_text() == _cache.sources_digest()
    stale[0].write_text("x")  # cached against the current laws: kept
    _cache.guard(str(src))
    assert stale[0].exists()


def test_a_first_run_says_that_it_compiles(tmp_path, monkeypatch, caplog):
    # the first call after installing sat silent for up to a minute while Numba compiled
    import logging

    import heavyhaul as hh
    from heavyhaul.integrate import _cache, kernels
    hh.simulate("paper", t_end=0.01)  # compiled and cached now
    assert not _cache.cold(kernels.__file__)
    assert _cache.cold(tmp_path / "kernels.py")  # no cache beside it
    monkeypatch.setattr(_cache, "_said", False)
    with caplog.at_level(logging.INFO, logger="heavyhaul"):
        hh.simulate("paper", t_end=0.01)
    assert not caplog.records  # warm: nothing to say
    monkeypatch.setattr(_cache, "cold", lambda f: True)
    with caplog.at_level(logging.INFO, logger="heavyhaul"):
        hh.simulate("paper", t_end=0.01)
        hh.orbit_diagram("paper", "omega", [5.0], transient=1, record=2, lyapunov=False)
    said = [r.getMessage() for r in caplog.records]
    assert len(said) == 1 and said[0].startswith("compiling heavyhaul's integration kernels")


def test_the_command_line_shows_notes_on_stderr():
    import subprocess
    import sys
    code = ("import logging\nfrom heavyhaul.cli import notes_to_stderr\nnotes_to_stderr()\n"
            "notes_to_stderr()\nlogging.getLogger('heavyhaul').info('compiling x')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == "note: compiling x\n"

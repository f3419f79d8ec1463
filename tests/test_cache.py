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

"""Keep Numba's on-disk caches true to the force laws they inline.

Numba invalidates a cached function only when its own source file changes,
not when a callee in another module does (its code is linked into the
caller's cache entry). The kernels inline the force laws of
:mod:`heavyhaul.models.elements` (the lanes) or link their compiled twins
(:mod:`heavyhaul.integrate.laws`), and the section kernels call the steps of
:mod:`heavyhaul.integrate.kernels`, so their cache entries are tied here to a
hash of both files: a changed force law or step drops the stale entries
before anything is loaded.
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

from ..models import elements

SOURCES = (Path(elements.__file__), Path(elements.__file__).with_name("_dispatch.py"),
           Path(elements.__file__).with_name("lanemath.py"), Path(__file__).with_name("kernels.py"),
           Path(__file__).with_name("sections.py"), Path(__file__).with_name("lanes.py"),
           Path(__file__).with_name("laws.py"))


def sources_digest() -> str:
    h = hashlib.sha1()
    for path in SOURCES:
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _cache_folder(path: Path) -> Path:
    """Where Numba keeps the cache of ``path``: beside it, or under ``NUMBA_CACHE_DIR``."""
    from numba.core import caching, config

    if config.CACHE_DIR:
        return Path(config.CACHE_DIR) / caching._CacheLocator.get_suitable_cache_subpath(path)
    return path.parent / "__pycache__"


def guard(module_file: str) -> None:
    """Drop ``module_file``'s Numba cache entries if the force laws or steps changed since."""
    path = Path(module_file)
    cache = _cache_folder(path)
    stamp = cache / f"{path.stem}.elements-digest"
    digest = sources_digest()
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        for f in cache.glob(f"{path.stem}.*.nb[ic]"):
            f.unlink(missing_ok=True)
        cache.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # read-only install: nothing to guard, Numba recompiles in memory
        pass


LOG = logging.getLogger("heavyhaul")
_said = False


def cold(module_file: str | Path) -> bool:
    """True when Numba's cache holds no compiled entry of ``module_file``: the first run
    after installing, or after a change of the force laws dropped the stale entries."""
    path = Path(module_file)
    return not any(_cache_folder(path).glob(f"{path.stem}.*.nbi"))


def note_compiling(module_file: str | Path) -> None:
    """Say once per process, on the ``heavyhaul`` logger (INFO; the command line shows it
    as a ``note:``), that the kernels of ``module_file`` are about to compile."""
    global _said
    if not _said and cold(module_file):
        _said = True
        LOG.info("compiling heavyhaul's integration kernels (%s.py): once per installation, "
                 "up to a minute; later runs load them from Numba's cache",
                 Path(module_file).stem)

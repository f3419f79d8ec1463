"""A hook on one module's import, for the changes heavyhaul makes to a dependency when
that dependency is imported (:mod:`heavyhaul._lazydask`, :mod:`heavyhaul._lazyblas`,
:mod:`heavyhaul._lazyregistry`).

:func:`around` puts a finder first on ``sys.meta_path`` that waits for one module's
import, hands the import system that module's own spec with its loader wrapped, and
leaves ``sys.meta_path`` (each change a new list, never the live one edited). The
wrapped loader runs the module inside a context manager given with the module, and
gives the module its own loader back afterwards.
"""

from __future__ import annotations

import importlib.util
import sys


class _Around:
    """A module's loader, with the module executed inside ``context(module)``."""

    def __init__(self, loader, context):
        self._loader, self._context = loader, context

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module):
        try:
            with self._context(module):
                self._loader.exec_module(module)
        finally:  # the module keeps its own loader
            module.__loader__ = self._loader
            if module.__spec__ is not None:
                module.__spec__.loader = self._loader

    def __getattr__(self, name):
        return getattr(self._loader, name)


class _Watch:
    """A finder that only waits for the import of ``name`` (then leaves ``sys.meta_path``)."""

    def __init__(self, name, context):
        self.name, self.context = name, context

    def find_spec(self, name, path=None, target=None):
        if name != self.name:
            return None
        # a new list, not the live one edited: an import in another thread may be
        # iterating it (and no second removal can fail)
        sys.meta_path = [f for f in sys.meta_path if f is not self]
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            spec.loader = _Around(spec.loader, self.context)
        return spec


def _key(context):
    """A context by its module and name: the same function made again (its module
    executed again, by a reload) is the same context."""
    return (getattr(context, "__module__", None),
            getattr(context, "__qualname__", None) or repr(context))


def around(name: str, context) -> bool:
    """Run the import of module ``name`` inside ``context(module)`` (a context manager),
    once. False where ``name`` is imported already (nothing is done). A second call for
    the same name and context (by its module and name) before its import changes
    nothing; another context for it is refused (ValueError). Any ``find_spec`` of
    ``name`` before its import (not only the import's own) uses the watcher up, and
    then the context is not run."""
    if name in sys.modules:
        return False
    for f in sys.meta_path:
        if isinstance(f, _Watch) and f.name == name:
            if _key(f.context) != _key(context):
                raise ValueError(f"the import of {name} is already watched with "
                                 f"{_key(f.context)[1]}, not {_key(context)[1]}")
            return True
    sys.meta_path = [_Watch(name, context), *sys.meta_path]
    return True

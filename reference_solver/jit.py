"""numba's ``njit`` for this package, with an on-disk cache that cannot go stale.

numba compiles a function together with every compiled function it calls (they are
inlined into one machine-code library), but its cache checks only the source file of
the function itself: after an edit of ``dynamics.py``, ``integrator.py``'s cached
phase loop would still run the old dynamics, silently. Here every cached function's
freshness stamp also holds a digest of all the package's sources (``SOURCE_DIGEST``),
so any edit anywhere in ``reference_solver`` recompiles everything on the next run
(20-60 s once), and an unchanged package loads from the cache as before.

Use ``from .jit import njit`` instead of numba's; ``@njit(cache=True)`` as usual.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

from numba import njit as _numba_njit
from numba.core import caching

_PACKAGE = Path(__file__).resolve().parent


def source_digest(package: Path = _PACKAGE) -> str:
    """SHA-256 over the names and bytes of every ``*.py`` file of ``package``."""
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        h.update(path.relative_to(package).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()


#: Digest of the package's sources as imported by this process.
SOURCE_DIGEST = source_digest()


class _PackageStamp:
    """Locator mixin: the function's own source stamp plus the package's digest. numba
    stores the stamp in the cache index and ignores an index whose stamp differs."""

    def get_source_stamp(self):
        return (super().get_source_stamp(), SOURCE_DIGEST)


class _Impl(caching.CompileResultCacheImpl):
    # numba's own locators (in-tree __pycache__, NUMBA_CACHE_DIR, user-wide, ...), in
    # numba's order of preference, each stamped with the package digest
    _locator_classes = [type(c.__name__, (_PackageStamp, c), {})
                        for c in caching.CompileResultCacheImpl._locator_classes]


class _FunctionCache(caching.FunctionCache):
    _impl_class = _Impl


def njit(function=None, *, cache: bool = False, **options):
    """numba.njit; with ``cache=True`` the cache is keyed on the whole package's
    sources (module docstring). Usable as ``@njit``, ``@njit(...)`` or ``njit(f)``."""
    def compile_(f):
        dispatcher = _numba_njit(**options)(f)
        if cache:
            # what numba's Dispatcher.enable_caching does, with the stamped cache
            dispatcher._cache = _FunctionCache(dispatcher.py_func)
        return dispatcher
    return compile_ if function is None else compile_(function)

"""The ``@kernel`` decorator: ``numba.njit(cache=True)`` with a cache that cannot go stale.

numba's on-disk cache checks only the source file of the cached function itself. A kernel that
calls a kernel of another file (``solve_step`` in envs/tissue/step_kernel.py calls
``contact_newton`` in envs/tissue/kernels.py) keeps its cached machine code when only the
callee's file is edited, and then silently runs the old callee; so do module-level constants
compiled into it. ``kernel`` puts the cache of every kernel in a directory named after a hash of
all the kernel sources (:data:`KERNEL_SOURCES`), so any edit of any of them starts a fresh cache
(a first use then compiles, ~1 min for all kernels). tests/test_numba_cache.py checks that the
list holds every file that defines a kernel and that kernels import only from each other.

The directory is ``envs/__pycache__/numba-<hash>`` (or ``<NUMBA_CACHE_DIR>/bladecut-<hash>`` if
that is set); where it cannot be written numba falls back to its own locations. numba's global
configuration is left as it was: only the kernels of this package are cached here. Old
directories are not pruned (~20 MB each): ``make clean`` removes them.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from numba import config, njit

__all__ = ["KERNEL_SOURCES", "CACHE_DIR", "kernel"]

_ROOT = Path(__file__).resolve().parent

#: every file (relative to envs/) that defines ``@kernel`` functions
KERNEL_SOURCES = ("tissue/kernels.py", "tissue/step_kernel.py", "tissue/band.py",
                  "tissue/pins.py", "coupling_kernels.py")


def _sources_digest() -> str:
    h = hashlib.sha1()
    for rel in KERNEL_SOURCES:
        h.update(rel.encode())
        h.update((_ROOT / rel).read_bytes())
    return h.hexdigest()[:16]


#: the kernels' cache directory
CACHE_DIR = (str(Path(config.CACHE_DIR) / f"bladecut-{_sources_digest()}") if config.CACHE_DIR
             else str(_ROOT / "__pycache__" / f"numba-{_sources_digest()}"))


def kernel(fn=None, **options):
    """``numba.njit(cache=True, **options)`` caching in :data:`CACHE_DIR`; use as ``@kernel``
    or ``@kernel(fastmath=...)``. (numba picks a function's cache location when it is
    decorated, so the configuration is switched for that moment only.)"""
    def decorate(f):
        previous = config.CACHE_DIR
        config.CACHE_DIR = CACHE_DIR
        try:
            return njit(cache=True, **options)(f)
        finally:
            config.CACHE_DIR = previous
    return decorate if fn is None else decorate(fn)

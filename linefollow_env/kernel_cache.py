"""numba's on-disk cache of this package's kernels, kept valid across edits of any file they compile from.

numba keys a cached kernel on the contents of the one file that defines it. The vector env's kernel
(``vector_kernel.py``) inlines the per-robot step of ``accelerated.py`` and reads the column indices
of ``state.py``: after an update that changed those files and not ``vector_kernel.py`` (a ``git
pull`` into an editable install, an edit), numba loaded the old build as valid, and the robots were
stepped by old code reading the state's columns and noise rows by their old layout -- wrong
trajectories, reads out of bounds. :func:`install` gives numba a cache locator for the kernels of
this package that keys each of them on the contents of all of :data:`KERNEL_SOURCES`, so that
changing any of them recompiles every kernel; numba's own locators serve everything else.

``accelerated.py`` calls :func:`install` before it compiles anything (numba picks a function's
locator when the function is decorated). It uses numba's cache-locator classes, which are
internal: where they are missing (another numba), nothing is installed and numba's own keys apply.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
from typing import Any

#: The package's files that the kernels are compiled from: their code (accelerated.py, vector_kernel.py, the
#: route searches of segment_search.py, the portable atan2 of angles.py) and the constants they compile in
#: (state.py's columns, metrics.py's keys).
KERNEL_SOURCES = ("accelerated.py", "vector_kernel.py", "segment_search.py", "angles.py", "state.py", "metrics.py")
PACKAGE_DIR = Path(__file__).resolve().parent


def sources_stamp(directory: Path = PACKAGE_DIR) -> bytes:
    """The SHA-256 of the contents of :data:`KERNEL_SOURCES` in ``directory``, in that order."""
    digest = hashlib.sha256()
    for name in KERNEL_SOURCES:
        data = (Path(directory) / name).read_bytes()
        digest.update(len(data).to_bytes(8, "little"))
        digest.update(data)
    return digest.digest()


@functools.cache
def _stamp_of(stats: tuple[tuple[float, int], ...]) -> bytes:
    """:func:`sources_stamp` memoised by the files' (mtime, size): numba asks for it once a kernel."""
    return sources_stamp()


def current_stamp() -> bytes:
    """The package's :func:`sources_stamp` now (re-read whenever one of the files changed)."""
    stats = tuple((s.st_mtime, s.st_size) for s in (Path(PACKAGE_DIR, name).stat() for name in KERNEL_SOURCES))
    return _stamp_of(stats)


def _locator_for(base: type) -> type:
    """A subclass of numba's locator ``base`` for this package's kernels, keyed on :func:`current_stamp`."""

    class KernelSourcesLocator(base):  # type: ignore[misc, valid-type]
        def get_source_stamp(self) -> Any:
            return current_stamp()

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if Path(py_file).resolve().parent != PACKAGE_DIR:
                return None
            return super().from_function(py_func, py_file)

    KernelSourcesLocator.__qualname__ = KernelSourcesLocator.__name__ = f"KernelSources{base.__name__}"
    return KernelSourcesLocator


@functools.cache
def install() -> bool:
    """Put this package's locators ahead of numba's (once): whether they are in place."""
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover - numba absent: nothing is cached
        return False
    impl = getattr(caching, "CacheImpl", None)
    bases = [getattr(caching, name, None) for name in ("UserProvidedCacheLocator", "InTreeCacheLocator")]
    if impl is None or not isinstance(getattr(impl, "_locator_classes", None), list) or None in bases:
        return False  # pragma: no cover - another numba's internals
    # The same order as numba's own: a cache directory the user set (NUMBA_CACHE_DIR), else the
    # package's __pycache__; where neither can be written, numba's next locators take the kernel.
    impl._locator_classes[:0] = [_locator_for(base) for base in bases]
    return True

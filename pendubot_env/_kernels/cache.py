"""numba's on-disk cache, keyed on a hash of all the kernels' sources.

numba keys a cached function on the hash of the one file that defines it. Our kernels inline
code from other files (the dynamics of :mod:`pendubot_env.model`, the record layout of
:mod:`pendubot_env.config`, the arithmetic of this package), so an edit there would leave
stale machine code running; so does the controllers' compiled law
(``controllers/_compiled.py``, which inlines the dynamics), whose file is therefore one of the
sources too. The locators below give every function defined in one of
:data:`KERNEL_SOURCES` the same source stamp: the SHA-256 of all of them together. Any edit
to any of them makes every cached kernel stale, and numba compiles again.

They are numba's own locators (``NUMBA_CACHE_DIR`` if set, else ``__pycache__`` beside the
source if writable, else the user-wide cache directory) with that stamp, put first in numba's
list of locator classes (the extension point numba documents in its caching notes); functions
of other files are left to numba's locators.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
from typing import Any

from numba.core import caching

__all__ = ["KERNEL_SOURCES", "install", "source_stamp"]

_PKG = Path(__file__).resolve().parent.parent
#: The compiled law of the controllers, which inlines the model's ``accel_core`` too (a path,
#: not an import: the controllers sit above the env's layers).
_CONTROLLERS_COMPILED = _PKG.parent / "controllers" / "_compiled.py"
#: The files whose code the compiled kernels contain.
KERNEL_SOURCES: tuple[Path, ...] = (
    _PKG / "model.py",
    _PKG / "config.py",
    *sorted(Path(__file__).resolve().parent.glob("*.py")),
    *((_CONTROLLERS_COMPILED,) if _CONTROLLERS_COMPILED.exists() else ()),
)
_SOURCES = frozenset(str(p) for p in KERNEL_SOURCES)


@functools.lru_cache(maxsize=1)
def source_stamp() -> str:
    """SHA-256 (hex) of the contents of :data:`KERNEL_SOURCES`, read once per process."""
    h = hashlib.sha256()
    for path in KERNEL_SOURCES:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


class _KernelStamp:
    """Mixin: the stamp of all kernel sources; only for functions defined in one of them."""

    def get_source_stamp(self) -> Any:
        return source_stamp()

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if str(Path(py_file).resolve()) not in _SOURCES:
            return None
        return super().from_function(py_func, py_file)  # type: ignore[misc]


class _UserProvided(_KernelStamp, caching.UserProvidedCacheLocator):
    pass


class _InTree(_KernelStamp, caching.InTreeCacheLocator):
    pass


class _UserWide(_KernelStamp, caching.UserWideCacheLocator):
    pass


def install() -> None:
    """Put the kernel locators first in numba's locator list (once)."""
    classes = caching.CacheImpl._locator_classes
    if _UserProvided not in classes:
        classes[:0] = [_UserProvided, _InTree, _UserWide]

"""Keep numba's on-disk cache of the kernels consistent with their sources.

Numba's cache (``njit(cache=True)``) checks only the source file of each cached function; a
kernel that inlines or calls a jitted function of another module keeps that function's old
code when only the other module changed (numba does not track other files; its pull requests
"Extend cache invalidation to include changes in other files" were not merged). Measured
here: after an update of faultkernels.py, the cached ``kernels.run_harmonic`` still read the
old table layout and crashed with a segmentation fault. The kernel modules
(:data:`KERNEL_MODULES`) import jitted code only from each other, so they are stamped
together: :func:`guard`, run on the import of supports.py (which every other kernel module
imports first) before any kernel is called, hashes their sources and, when the hash differs
from the stamp beside their cache, removes their cache files first, so numba compiles them
anew.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

KERNEL_MODULES = ("supports", "faultkernels", "kernels", "tablekernels")
STAMP = "rollnoise-kernels.sha256"
_done = False


def _sources_digest(package: Path) -> str:
    h = hashlib.sha256()
    for name in KERNEL_MODULES:
        h.update((package / f"{name}.py").read_bytes())
    return h.hexdigest()


def _cache_dir(py_file: Path) -> Path | None:
    """The directory numba caches ``py_file``'s functions in: the first of its locators that
    applies (its own order), None if none does."""
    from numba.core import caching

    impl = (
        getattr(caching, "CacheImpl", None) or caching._CacheImpl
    )  # the name differs between numba releases
    for cls in impl._locator_classes:
        locator = cls.from_function(guard, str(py_file))
        if locator is not None:
            return Path(locator.get_cache_path())
    return None


def guard() -> None:
    """Remove the kernels' numba cache once per process if their sources changed since it
    was written (module docstring)."""
    global _done
    if _done:
        return
    _done = True
    package = Path(__file__).resolve().parent
    cache = _cache_dir(package / "kernels.py")
    if cache is not None:
        refresh(package, cache)


def refresh(package: Path, cache: Path) -> int:
    """Remove the cache files of the kernel modules of ``package`` from ``cache`` unless the
    stamp there holds the hash of their sources, then write the stamp; the number of files
    removed (0 also when the directory cannot be written: numba then compiles without it)."""
    digest = _sources_digest(package)
    stamp = cache / STAMP
    removed = 0
    try:
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return 0
        for name in KERNEL_MODULES:
            for f in cache.glob(f"{name}.*.nb[ic]"):
                f.unlink(missing_ok=True)
                removed += 1
        tmp = stamp.with_name(f"{STAMP}.{os.getpid()}.tmp")
        tmp.write_text(digest + "\n")
        tmp.replace(stamp)
    except OSError:
        pass
    return removed

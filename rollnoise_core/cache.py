"""On-disk cache of computed arrays (rail tables and rail models), keyed by the SHA-256 of
everything they depend on.

The directory is ``$ROLLNOISE_CACHE`` or ``~/.cache/rollnoise``. Entries are ``.npz`` files
written atomically (temporary file, then rename), so concurrent processes never see a half
written entry; an entry that cannot be read, or whose arrays fail the caller's check, is
rebuilt; an unwritable cache is not an error (the result is simply not kept). A missing entry
is built under an exclusive lock of its own (``flock`` on ``.<entry>.lock``, released by the
kernel when a process dies), so processes that miss it at the same time build it once: the
others wait and load it (a sweep's workers, docs/sweeps.md).
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import fileio


def cache_dir() -> Path:
    return Path(os.environ.get("ROLLNOISE_CACHE", Path.home() / ".cache" / "rollnoise"))


def key(text: str) -> str:
    """A 32-hex-digit key of a description of everything an entry depends on."""
    return hashlib.sha256(text.encode()).hexdigest()[:32]


@dataclass(frozen=True)
class CacheInfo:
    """Where an entry came from: ``from_cache`` and the seconds it took to load or build."""

    key: str
    from_cache: bool
    seconds: float
    path: Path | None


def finite(arrays: dict) -> bool:
    """Every numeric array finite (the default check)."""
    return all(np.isfinite(a).all() for a in arrays.values() if np.issubdtype(a.dtype, np.number))


def load_or_build(
    kind: str,
    key_text: str,
    build: Callable[[], dict],
    check: Callable[[dict], bool] = finite,
    use_cache: bool = True,
) -> tuple[dict, CacheInfo]:
    """``build()`` returns a dict of arrays; it is stored as ``<kind>-<key>.npz``. A stored
    entry is used when it loads and passes ``check``; a fresh build that fails ``check`` raises
    RuntimeError and is not stored."""
    t0 = time.perf_counter()
    k = key(key_text)
    path = cache_dir() / f"{kind}-{k}.npz" if use_cache else None
    arrays = _load(path, check)
    if arrays is not None:
        return arrays, CacheInfo(k, True, time.perf_counter() - t0, path)
    with _build_lock(path):
        arrays = _load(path, check)  # built by another process while this one waited
        if arrays is not None:
            return arrays, CacheInfo(k, True, time.perf_counter() - t0, path)
        arrays = build()
        if not check(arrays):
            raise RuntimeError(f"{kind} {k}: the build gave non-finite or inconsistent values (not cached)")
        if path is not None:
            try:
                with fileio.atomic_path(path) as tmp, open(tmp, "wb") as fh:
                    np.savez(fh, **arrays)
            except OSError:
                pass  # a read-only cache is not an error
    return arrays, CacheInfo(k, False, time.perf_counter() - t0, path)


def _load(path: Path | None, check) -> dict | None:
    """The stored entry if it loads and passes ``check``, else None (rebuilt by the caller)."""
    if path is None or not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {name: z[name] for name in z.files}
    except (OSError, ValueError, KeyError):
        return None  # unreadable or damaged entry
    return arrays if check(arrays) else None


@contextmanager
def _build_lock(path: Path | None):
    """Exclusive lock of one entry while it is built; none without a writable cache."""
    fd = -1
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(path.with_name(f".{path.name}.lock"), os.O_RDWR | os.O_CREAT, 0o644)
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:
            if fd >= 0:
                os.close(fd)
            fd = -1  # read-only cache: built without a lock (and not kept)
    try:
        yield
    finally:
        if fd >= 0:
            os.close(fd)  # releases the lock

"""The kernels' numba cache follows their sources (rollnoise_core/jitcache.py): a change in any
kernel module removes every kernel module's cache files once; an unchanged one keeps them."""

from rollnoise_core import jitcache


def _package(tmp_path, text="x = 1\n"):
    pkg, cache = tmp_path / "pkg", tmp_path / "pkg" / "__pycache__"
    cache.mkdir(parents=True)
    for name in jitcache.KERNEL_MODULES:
        (pkg / f"{name}.py").write_text(f"# {name}\n{text}")
    return pkg, cache


def _cached(cache):
    files = ["kernels.run_harmonic-423.py311.nbi", "kernels.run_harmonic-423.py311.1.nbc",
             "faultkernels.begin-118.py311.nbi", "tablekernels.scatter-40.py311.2.nbc",
             "timedomain.cpython-311.pyc", "other.f-3.py311.nbi"]  # fmt: skip
    for f in files:
        (cache / f).write_bytes(b"")
    return files


def test_a_changed_kernel_module_clears_the_kernels_cache_once(tmp_path):
    pkg, cache = _package(tmp_path)
    files = _cached(cache)
    assert jitcache.refresh(pkg, cache) == 4  # no stamp yet: the cache may be stale
    left = sorted(p.name for p in cache.iterdir())
    assert left == sorted(["timedomain.cpython-311.pyc", "other.f-3.py311.nbi", jitcache.STAMP])
    _cached(cache)
    assert jitcache.refresh(pkg, cache) == 0  # unchanged sources: numba's files stay
    assert all((cache / f).exists() for f in files)
    (pkg / "faultkernels.py").write_text("# faultkernels\nx = 2\n")  # only a callee changed
    assert jitcache.refresh(pkg, cache) == 4
    assert not (cache / "kernels.run_harmonic-423.py311.nbi").exists()


def test_the_installed_kernels_are_stamped():
    """After the kernels were imported, the stamp beside their cache holds their sources' hash."""
    from pathlib import Path

    import rollnoise_core.kernels  # noqa: F401  (runs the guard)

    package = Path(jitcache.__file__).resolve().parent
    cache = jitcache._cache_dir(package / "kernels.py")
    assert cache is not None
    assert (cache / jitcache.STAMP).read_text().strip() == jitcache._sources_digest(package)

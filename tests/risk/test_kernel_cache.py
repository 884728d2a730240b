"""The stale-kernel guard removes the kernels' numba cache files exactly when a kernel source
changed (``rarl_safe/risk/kernels/_cache_guard.py``)."""

from __future__ import annotations

from pathlib import Path

from rarl_safe.risk.kernels._cache_guard import DIGEST_FILE, refresh_stale_cache, sources_digest


def _cache_files(kernels: Path) -> list[str]:
    cache = kernels / "__pycache__"
    names = ["sum.pairwise_sum-110.py311.nbi", "sum.pairwise_sum-110.py311.1.nbc",
             "particle.pf_step-118.py311.nbi"]
    for name in names:
        (cache / name).write_bytes(b"compiled")
    return names


def test_cache_removed_when_a_kernel_source_changes(tmp_path: Path) -> None:
    kernels = tmp_path / "kernels"
    kernels.mkdir()
    (kernels / "sum.py").write_text("def pairwise_sum(): return 1\n")
    (kernels / "particle.py").write_text("def pf_step(): return 2\n")
    (tmp_path / "other.py").write_text("x = 1\n")  # a runtime module beside the kernels
    (kernels / "__pycache__").mkdir()
    unrelated = kernels / "__pycache__" / "sum.cpython-311.pyc"
    unrelated.write_bytes(b"pyc")
    names = _cache_files(kernels)
    # no digest stored yet: stale, every kernel cache file removed, the digest stored
    assert refresh_stale_cache(kernels)
    assert not any((kernels / "__pycache__" / n).exists() for n in names)
    assert (kernels / "__pycache__" / DIGEST_FILE).read_text() == sources_digest(kernels)
    # unchanged sources: the cache stays
    _cache_files(kernels)
    assert not refresh_stale_cache(kernels)
    assert all((kernels / "__pycache__" / n).exists() for n in names)
    # a source outside the kernels' folder changes: still valid
    (tmp_path / "other.py").write_text("x = 2\n")
    assert not refresh_stale_cache(kernels)
    # the callee's file changes alone (the case numba's own check misses): all removed
    (kernels / "sum.py").write_text("def pairwise_sum(): return 3\n")
    assert refresh_stale_cache(kernels)
    assert not any((kernels / "__pycache__" / n).exists() for n in names)
    assert unrelated.read_bytes() == b"pyc"  # other cache files are never touched
    assert not list((kernels / "__pycache__").glob("*.tmp"))
    # a new kernel file counts too
    _cache_files(kernels)
    (kernels / "normal.py").write_text("def ziggurat(): return 4\n")
    assert refresh_stale_cache(kernels)


def test_package_digest_is_current_after_import() -> None:
    import rarl_safe.risk.kernels as kernels

    package = Path(kernels.__file__).parent
    stamp = package / "__pycache__" / DIGEST_FILE
    if stamp.exists():  # absent only where the package's cache directory is not writable
        assert stamp.read_text() == sources_digest(package)

"""The stale-kernel guard removes the kernels' numba cache files exactly when a kernel source
changed (``rarl_safe/risk/_kernel_cache.py``)."""

from __future__ import annotations

from pathlib import Path

from rarl_safe.risk._kernel_cache import DIGEST_FILE, refresh_stale_cache, sources_digest


def _cache_files(package: Path) -> list[str]:
    cache = package / "__pycache__"
    names = ["_kernels_sum.pairwise_sum-110.py311.nbi", "_kernels_sum.pairwise_sum-110.py311.1.nbc",
             "_kernels_particle.pf_step-118.py311.nbi"]
    for name in names:
        (cache / name).write_bytes(b"compiled")
    return names


def test_cache_removed_when_a_kernel_source_changes(tmp_path: Path) -> None:
    (tmp_path / "_kernels_sum.py").write_text("def pairwise_sum(): return 1\n")
    (tmp_path / "_kernels_particle.py").write_text("def pf_step(): return 2\n")
    (tmp_path / "other.py").write_text("x = 1\n")
    (tmp_path / "__pycache__").mkdir()
    unrelated = tmp_path / "__pycache__" / "other.cpython-311.pyc"
    unrelated.write_bytes(b"pyc")
    names = _cache_files(tmp_path)
    # no digest stored yet: stale, every kernel cache file removed, the digest stored
    assert refresh_stale_cache(tmp_path)
    assert not any((tmp_path / "__pycache__" / n).exists() for n in names)
    assert (tmp_path / "__pycache__" / DIGEST_FILE).read_text() == sources_digest(tmp_path)
    # unchanged sources: the cache stays
    _cache_files(tmp_path)
    assert not refresh_stale_cache(tmp_path)
    assert all((tmp_path / "__pycache__" / n).exists() for n in names)
    # a non-kernel source changes: still valid
    (tmp_path / "other.py").write_text("x = 2\n")
    assert not refresh_stale_cache(tmp_path)
    # the callee's file changes alone (the case numba's own check misses): all removed
    (tmp_path / "_kernels_sum.py").write_text("def pairwise_sum(): return 3\n")
    assert refresh_stale_cache(tmp_path)
    assert not any((tmp_path / "__pycache__" / n).exists() for n in names)
    assert unrelated.read_bytes() == b"pyc"  # other cache files are never touched
    assert not list((tmp_path / "__pycache__").glob("*.tmp"))


def test_package_digest_is_current_after_import() -> None:
    import rarl_safe.risk as risk

    package = Path(risk.__file__).parent
    stamp = package / "__pycache__" / DIGEST_FILE
    if stamp.exists():  # absent only where the package's cache directory is not writable
        assert stamp.read_text() == sources_digest(package)

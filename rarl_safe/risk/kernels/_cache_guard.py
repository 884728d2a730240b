"""Guard against stale compiled risk kernels in numba's on-disk cache.

numba's cache (``@njit(cache=True)``: ``__pycache__/<module>.<function>-<line>.*.nbi/.nbc`` next
to the source) is checked against the timestamp of the file that defines a kernel only, while
the cached machine code contains every kernel it calls: after an edit of ``kernels/sum.py``
alone, the cached ``estimator_step`` would go on running the old ``pairwise_sum`` (numba issues
1833 and 9483). So at import a digest of every ``*.py`` source of ``rarl_safe/risk/kernels/``
is compared with the one stored beside the cache; when they differ, the kernels' cache files
(every numba cache file of that folder's ``__pycache__``: only kernels live there) are removed
(they compile again on first use) and the new digest is stored. This runs when the module is
imported, which ``rarl_safe/risk/kernels/__init__.py`` does first, so before any kernel module
can load (kernels load from the cache at their first call, after every import).

Not covered: a cache moved elsewhere with ``NUMBA_CACHE_DIR``, and a cache directory that
cannot be written (an installed package, where an install rewrites every file and numba's own
timestamp check suffices), which are left alone.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

KERNEL_SOURCES = "*.py"
KERNEL_CACHE_FILES = "*.nb[ic]"
DIGEST_FILE = "kernel-sources.sha256"


def sources_digest(package_dir: Path) -> str:
    """SHA-256 of the names and contents of the kernel sources in ``package_dir``."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.glob(KERNEL_SOURCES)):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def refresh_stale_cache(package_dir: Path) -> bool:
    """Remove the kernels' numba cache files under ``package_dir / "__pycache__"`` when the
    kernel sources changed since the digest stored there (or none is stored); returns whether
    the cache was found stale."""
    cache_dir = package_dir / "__pycache__"
    stamp = cache_dir / DIGEST_FILE
    digest = sources_digest(package_dir)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:  # no digest yet (or unreadable): treat the cache as stale
        pass
    try:
        for path in cache_dir.glob(KERNEL_CACHE_FILES):
            path.unlink(missing_ok=True)
        cache_dir.mkdir(exist_ok=True)
        partial = cache_dir / f"{DIGEST_FILE}.{os.getpid()}.tmp"
        partial.write_text(digest)
        os.replace(partial, stamp)  # atomic: a concurrent import reads the old or the new
    except OSError:  # a read-only install: numba's own check applies (see the module doc)
        pass
    return True


refresh_stale_cache(Path(__file__).parent)

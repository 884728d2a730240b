"""Atomic writes give ordinary permissions (not mkstemp's private 0600)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from rarl_safe._io import write_text_atomic


def test_atomic_write_uses_the_umask_not_0600(tmp_path: Path) -> None:
    previous = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "result.json", "{}")
    finally:
        os.umask(previous)
    assert stat.S_IMODE((tmp_path / "result.json").stat().st_mode) == 0o644

"""Shared fixtures: the default configuration is verified once per test session."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from rarl_safe.shield import ShieldConfig
from rarl_safe.verify.run import DEFAULT_TIMEOUT_S, VerifyReport, verify_config
from rarl_safe.verify.unchecked import unchecked_config

#: Per-lemma z3 time in the tests: the same as Shield(verified=True) uses, so the session's
#: verification of the default configuration is also its cache entry.
TEST_TIMEOUT_S = DEFAULT_TIMEOUT_S


@pytest.fixture(scope="session")
def default_report() -> VerifyReport:
    """Every lemma for ShieldConfig() (the only full verification of the default suite)."""
    return verify_config(ShieldConfig(), TEST_TIMEOUT_S)


@pytest.fixture(autouse=True)
def _cache_in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Never touch the user's cache from a test."""
    monkeypatch.setenv("RARL_SAFE_CACHE_DIR", str(tmp_path / "cache"))
    yield


def zero_gap_config() -> ShieldConfig:
    """Unsafe on purpose: a standstill gap of 0 m at risk 0."""
    return unchecked_config(risk={"standstill_gap_m": (0.0, 5.0)})


def fast_decay_config() -> ShieldConfig:
    """Unsafe on purpose: barrier decay rates above 1 per step."""
    return unchecked_config(risk={"decay_rate": (1.5, 1.2)})

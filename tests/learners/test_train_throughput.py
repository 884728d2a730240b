"""The AV-share search of ``benchmarks/train_throughput.py`` (the benchmark itself is a script
run by hand; its search decides which load every row is measured at)."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "train_throughput.py"


@pytest.fixture(scope="module")
def tp() -> ModuleType:
    spec = importlib.util.spec_from_file_location("train_throughput", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def search(tp: ModuleType, count: Callable[[float], float], target: float, first: float,
           max_probes: int = 12, tol: float = 0.05) -> list[tuple[float, float]]:
    """The loop of ``calibrate`` with ``count`` in place of a training run."""
    probes: list[tuple[float, float]] = []
    share: float | None = first
    while share is not None and len(probes) < max_probes:
        probes.append((share, count(share)))
        if abs(probes[-1][1] - target) <= tol * target:
            break
        share = tp.next_share(probes, target)
    return probes


def test_proportional_step_hits_a_linear_count(tp: ModuleType) -> None:
    probes = search(tp, lambda s: 20.0 * s, 10.0, first=0.1)
    assert [round(s, 6) for s, _ in probes] == [0.1, 0.5]


def test_converges_on_a_convex_count(tp: ModuleType) -> None:
    probes = search(tp, lambda s: 30.0 * s * s, 10.0, first=0.9)
    s, got = probes[-1]
    assert abs(got - 10.0) <= 0.5
    assert len(probes) <= 6
    assert s == pytest.approx((1 / 3) ** 0.5, abs=0.02)


def test_non_monotone_counts_keep_a_valid_bracket(tp: ModuleType) -> None:
    # the count is not monotone in the share (the demand draw changes with it): a share
    # above one with too many agents gave too few; the search stays below the former
    s = tp.next_share([(0.3, 12.0), (0.5, 9.0)], 10.0)
    assert 0.03 <= s <= 0.27
    assert s == pytest.approx(0.25)

    def count(x: float) -> float:
        return 40.0 * x if x < 0.3 else 40.0 * x - 8.0

    probes = search(tp, count, 10.0, first=0.33)
    assert abs(probes[-1][1] - 10.0) <= 0.5


def test_unreachable_target_is_an_error(tp: ModuleType) -> None:
    with pytest.raises(ValueError, match="not reachable"):
        tp.next_share([(1.0, 4.0)], 10.0)


def test_zero_agents_doubles_the_share(tp: ModuleType) -> None:
    assert tp.next_share([(0.1, 0.0)], 10.0) == pytest.approx(0.2)


def test_bracket_below_resolution_stops(tp: ModuleType) -> None:
    # a jump across the target between two shares closer than the resolution
    assert tp.next_share([(0.3, 8.0), (0.3005, 12.0)], 10.0) is None

"""Tables 3, 4, 5 from hand-made per-run values: pooling, macro averages, reductions, files."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from rarl_safe.experiments.metrics import AVERAGED, COUNTS
from rarl_safe.experiments.tables import RunRecord, build_tables, write_table


def _record(method: str, shield: bool, scenario: str, seed: int, collisions: float,
            episodes: float, throughput: float, convergence: float) -> RunRecord:
    values = {k: 1.0 for k in (*COUNTS, *AVERAGED)}
    values.update(collisions_total=collisions, collisions_at_fault=0.0, episodes=episodes,
                  throughput_veh_per_h=throughput, convergence_env_steps=convergence)
    return RunRecord(f"{method}-{shield}-{scenario}-{seed}", method, scenario, "medium",
                     shield, seed, values)


@pytest.fixture
def records() -> list[RunRecord]:
    # scenario A has 2 episodes per run, scenario B 6, so pooled and macro averages differ
    out = []
    for seed, (ca, cb) in enumerate([(2.0, 6.0), (4.0, 0.0)]):
        out.append(_record("mappo", False, "A", seed, ca, 2, 1000.0, 100.0))
        out.append(_record("mappo", False, "B", seed, cb, 6, 2000.0, 300.0))
        out.append(_record("mappo-l", True, "A", seed, ca / 2, 2, 900.0, 200.0))
        out.append(_record("mappo-l", True, "B", seed, cb / 2, 6, 1800.0, 200.0))
    return out


def _row(table, keys):  # type: ignore[no-untyped-def]
    return next(est for k, _n, est in table.rows if k == keys)


def test_overall_pools_per_seed_then_averages_seeds(records: list[RunRecord]) -> None:
    overall, per_scenario, macro = build_tables(records, np.random.default_rng(0), n_boot=500)
    ref = _row(overall, ("mappo", "off"))
    # seed 0: (2 + 6) / (2 + 6) = 1; seed 1: (4 + 0) / 8 = 0.5 -> mean 0.75
    assert ref["collisions_per_episode"].value == pytest.approx(0.75)
    assert ref["collisions_per_episode"].n == 2
    assert ref["collisions_per_episode"].low == pytest.approx(0.5)
    assert ref["collisions_per_episode"].high == pytest.approx(1.0)
    assert ref["throughput_veh_per_h"].value == pytest.approx(1500.0)
    lag = _row(overall, ("mappo-l", "on"))
    assert lag["collisions_per_episode"].value == pytest.approx(0.375)
    # paired by seed: 1 - 0.375 / 0.75
    assert lag["reduction_collisions_per_episode"].value == pytest.approx(0.5)
    # convergence: 200 vs mean(100, 300) = 200 for every seed
    assert lag["convergence_ratio"].value == pytest.approx(1.0)
    assert ref["reduction_collisions_per_episode"].value == pytest.approx(0.0)
    # macro: seed 0: mean(2/2, 6/6) = 1; seed 1: mean(4/2, 0) = 1 -> 1 (pooled gave 0.75)
    assert _row(macro, ("mappo", "off"))["collisions_per_episode"].value == pytest.approx(1.0)
    a_ref = _row(per_scenario, ("A", "mappo", "off"))
    assert a_ref["collisions_per_episode"].value == pytest.approx(1.5)  # mean(1, 2)
    a_lag = _row(per_scenario, ("A", "mappo-l", "on"))
    assert a_lag["reduction_collisions_per_episode"].value == pytest.approx(0.5)
    b_lag = _row(per_scenario, ("B", "mappo-l", "on"))
    # B reference collisions: seed 0 -> 1, seed 1 -> 0; mean 0.5, mappo-l half of it
    assert b_lag["reduction_collisions_per_episode"].value == pytest.approx(0.5)
    assert [k for k, _n, _e in overall.rows] == [("mappo-l", "on"), ("mappo", "off")]


def test_no_reference_no_relative_figures(records: list[RunRecord]) -> None:
    only = [r for r in records if r.method == "mappo-l"]
    overall, _, _ = build_tables(only, np.random.default_rng(0), n_boot=200)
    est = _row(overall, ("mappo-l", "on"))
    assert math.isnan(est["reduction_collisions_per_episode"].value)
    assert math.isnan(est["convergence_ratio"].value)


def test_written_files_have_every_row_and_column(records: list[RunRecord], tmp_path: Path) -> None:
    tables = build_tables(records, np.random.default_rng(0), n_boot=200)
    for table in tables:
        write_table(table, tmp_path, "note")
    with (tmp_path / "table4_per_scenario.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["scenario"], r["method"], r["shield"]) for r in rows] == [
        ("A", "mappo-l", "on"), ("A", "mappo", "off"), ("B", "mappo-l", "on"), ("B", "mappo", "off")
    ]
    assert float(rows[0]["collisions_per_episode"]) == pytest.approx(0.75)
    assert {"collisions_per_episode_ci_low", "n_seeds", "reduction_collisions_per_episode"} <= set(
        rows[0]
    )
    md = (tmp_path / "table3_overall.md").read_text()
    assert md.startswith("# Table 3: overall")
    assert "| mappo-l | on | 2 | 0.375 [0.25, 0.5] |" in md
    assert "| mappo | off | 2 | (reference) |" in md
    assert "+50 %" in md

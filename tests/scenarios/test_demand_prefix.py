"""For one seed the traffic does not depend on the run's length: the demand of a shorter
duration is a prefix of a longer one's, the generator's later draws (SUMO's seed) are the
same, and ``rarl-safe shield`` runs of 100 and 200 steps agree on their first 100."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios import get_spec, list_scenarios
from scenarios.demand import DemandConfig, sample_demand


@pytest.mark.parametrize("scenario", list_scenarios())
@pytest.mark.parametrize("demand", ["low", "heavy"])
def test_a_shorter_demand_is_a_prefix(scenario: str, demand: str) -> None:
    spec = get_spec(scenario)
    short_rng, long_rng = np.random.default_rng(11), np.random.default_rng(11)
    short = sample_demand(spec, DemandConfig(demand, duration_s=70.0), short_rng)
    long = sample_demand(spec, DemandConfig(demand, duration_s=400.0), long_rng)
    assert short.vehicles, "no vehicle in 70 s: the test says nothing"
    assert [v for v in long.vehicles if v[1] < 70.0] == short.vehicles
    assert [p for p in long.persons if p[1] < 70.0] == short.persons
    assert [vt.xml() for vt in short.vtypes] == [vt.xml() for vt in long.vtypes]
    assert short_rng.integers(0, 2**31 - 1) == long_rng.integers(0, 2**31 - 1)  # SUMO's seed


def test_arrival_rate_is_the_demand() -> None:
    spec = get_spec("highway-merge-v0")
    sample = sample_demand(spec, DemandConfig("medium", duration_s=36_000.0),
                           np.random.default_rng(0))
    for entry, vph in spec.vph("medium").items():
        n = sum(1 for v in sample.vehicles if v[0].startswith(f"{entry}."))
        assert abs(n / 10.0 - vph) < 4 * np.sqrt(vph * 10.0) / 10.0, (entry, n / 10.0, vph)


def test_shield_runs_of_two_lengths_agree() -> None:
    pytest.importorskip("libsumo")
    from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield
    from rarl_safe.shielded_sumo.run.runner import STEP_COLUMNS

    runs = [run_shield(ShieldRunConfig(scenario="highway-merge-v0", controller="idm",
                                       steps=steps, seed=4)) for steps in (100, 200)]
    keep = [i for i, c in enumerate(STEP_COLUMNS) if not c.endswith("_ms")]  # not wall times
    short, long = (np.asarray(r["step_rows"], dtype=float)[:100, keep] for r in runs)
    assert short[:, STEP_COLUMNS.index("controlled")].sum() > 0
    np.testing.assert_array_equal(short, long)

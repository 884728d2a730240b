from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from scenarios.demand import DemandConfig, route_xml, sample_demand
from scenarios.drivers import HUMAN_RANGES, human_profiles
from scenarios.registry import DEMAND_LEVELS, demand_table, get_spec, list_scenarios


def test_ids_are_versioned() -> None:
    ids = list_scenarios()
    assert ids == ["highway-merge-v0", "intersection-v0", "roundabout-v0"]
    for sid in ids:
        spec = get_spec(sid)
        assert spec.net_file.exists()
        assert set(spec.demand_vph) == set(DEMAND_LEVELS)
        assert spec.measurement_edges


def test_unknown_ids_and_levels() -> None:
    with pytest.raises(KeyError):
        get_spec("nope-v0")
    with pytest.raises(ValueError):
        get_spec("roundabout-v0").vph("extreme")


def test_demand_table_grows_with_level() -> None:
    rows = demand_table()
    assert len(rows) == sum(3 * len(get_spec(s).entries) for s in list_scenarios())
    for sid in list_scenarios():
        spec = get_spec(sid)
        tot = [sum(spec.demand_vph[lvl].values()) for lvl in DEMAND_LEVELS]
        assert tot[0] < tot[1] < tot[2]


def test_import_does_not_load_libsumo_or_rarl_safe() -> None:
    code = ("import sys, scenarios, scenarios.sumo, scenarios.sumo.reference; "
            "assert 'libsumo' not in sys.modules and 'traci' not in sys.modules; "
            "assert not any(m.startswith('rarl_safe') for m in sys.modules)")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_routes_are_connected_in_the_net() -> None:
    import sumolib

    for sid in list_scenarios():
        spec = get_spec(sid)
        net = sumolib.net.readNet(str(spec.net_file))
        for r in spec.routes:
            for a, b in zip(r.edges, r.edges[1:], strict=False):
                assert net.getEdge(b) in net.getEdge(a).getOutgoing(), (sid, r.id, a, b)


def test_demand_is_seeded_and_respects_shares() -> None:
    spec = get_spec("highway-merge-v0")
    cfg = DemandConfig("medium", av_share=0.3, truck_share=0.2, duration_s=1800)
    a = route_xml(spec, sample_demand(spec, cfg, np.random.default_rng(3)))
    b = route_xml(spec, sample_demand(spec, cfg, np.random.default_rng(3)))
    c = route_xml(spec, sample_demand(spec, cfg, np.random.default_rng(4)))
    assert a == b != c
    s = sample_demand(spec, cfg, np.random.default_rng(5))
    n = len(s.vehicles)
    expect = sum(spec.vph("medium").values()) / 2
    assert abs(n - expect) < 5 * np.sqrt(expect)
    assert abs(s.n_av / n - 0.3) < 0.05
    trucks = sum(v[3] == "truck" for v in s.vehicles)
    assert abs(trucks / (n - s.n_av) - 0.2) < 0.05
    departs = [v[1] for v in s.vehicles]
    assert departs == sorted(departs)


def test_av_share_extremes_and_pedestrians() -> None:
    spec = get_spec("intersection-v0")
    rng = np.random.default_rng(0)
    none = sample_demand(spec, DemandConfig("low", av_share=0.0, duration_s=600), rng)
    assert none.n_av == 0 and none.persons
    allav = sample_demand(spec, DemandConfig("low", av_share=1.0, duration_s=600), rng)
    assert allav.n_av == len(allav.vehicles)
    with pytest.raises(ValueError):
        DemandConfig(av_share=1.5)


def test_human_profiles_span_cautious_to_aggressive() -> None:
    prof = human_profiles(np.random.default_rng(0), 6)
    agg = [p.aggressiveness for p in prof]
    assert agg == sorted(agg) and agg[0] < 0.15 and agg[-1] > 0.85
    for name, (lo, hi) in HUMAN_RANGES.items():
        vals = [float(p.attrs[name]) for p in prof]
        assert min(lo, hi) <= min(vals) and max(vals) <= max(lo, hi)
        assert abs(vals[-1] - vals[0]) > 0.5 * abs(hi - lo)

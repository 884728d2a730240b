"""The compiled observation kernel equals the former numpy implementation bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.observe import Observer, obs_size
from scenarios.sumo.netinfo import load_netinfo
from scenarios.sumo.scene import Scene
from tests.scenarios.observe_reference import reference_observe


def _random_scene(rng: np.random.Generator, n: int, lanes: list[str]) -> Scene:
    m, k, c = rng.integers(0, 3 * n + 1), rng.integers(0, 2 * n + 1), rng.integers(0, n + 1)
    lead = rng.integers(-1, n, m)
    # ties of the relation gaps on purpose (coarse grid); distances between vehicles have none
    # (on an exact tie the kernel takes the lower index, numpy's argpartition either)
    xy = rng.uniform(-150, 150, (n, 2))
    heading = np.where(rng.random(n) < 0.2, np.nan, rng.uniform(0, 360, n))
    return Scene(
        time_s=0.0, ids=[f"v{i}" for i in range(n)], speed_mps=rng.uniform(0, 30, n),
        accel_mps2=rng.normal(0, 2, n), lane_ids=[lanes[int(j)] for j in
                                                  rng.integers(0, len(lanes), n)],
        lane_index=rng.integers(0, 3, n), lane_pos_m=rng.uniform(-5, 400, n),
        length_m=rng.choice([5.0, 12.0], n), xy_m=xy, controlled=rng.random(n) < 0.5,
        pairs=np.stack([rng.integers(0, n, m), lead], axis=1),
        gap_m=np.round(rng.uniform(0, 150, m)), pair_kind=rng.integers(0, 7, m).astype(np.int8),
        lat_pairs=rng.integers(0, n, (k, 2)), lat_side=rng.choice([-1, 1], k).astype(np.int8),
        lat_role=rng.choice([-1, 1], k).astype(np.int8), lat_gap_m=np.round(
            rng.uniform(0, 150, k)),
        conflicts=rng.integers(0, n, (c, 2)), conflict_ego_dist_m=np.round(
            rng.uniform(-5, 150, c)), conflict_foe_dist_m=rng.uniform(-150, 150, c),
        conflict_ego_yields=rng.random(c) < 0.5, overlap=rng.random(m) < 0.1,
        heading_deg=heading)


@pytest.mark.parametrize("k", [0, 1, 6])
def test_kernel_equals_numpy_reference_on_random_scenes(k: int) -> None:
    from scenarios.registry import get_spec

    net = load_netinfo(get_spec("highway-merge-v0").net_file)
    lanes = sorted(net.lane_length)[:12]
    obs = Observer(net, k=k, range_m=100.0)
    rng = np.random.default_rng(k)
    for trial in range(300):
        n = int(rng.integers(1, 40))
        sc = _random_scene(rng, n, lanes)
        ego = rng.permutation(n)[: int(rng.integers(0, n + 1))]
        got, want = obs.observe(sc, ego), reference_observe(obs, sc, ego)
        assert got.shape == want.shape == (len(ego), obs_size(k))
        assert got.tobytes() == want.tobytes(), (trial, np.argwhere(got != want)[:5])


@pytest.mark.parametrize("sid", ["highway-merge-v0", "intersection-v0", "roundabout-v0"])
def test_kernel_equals_numpy_reference_on_real_scenes(sid: str) -> None:
    pytest.importorskip("libsumo")
    from scenarios.sumo import World
    from scenarios.sumo.reference import idm_accel

    with World(sid, np.random.default_rng(2), demand="heavy", av_share=0.5, duration_s=120,
               collision_action="remove") as w:
        sc = w.start()
        obs = Observer(w.net)
        checked = 0
        while w.time_s < 40.0:
            sc = w.step(idm_accel(sc, 25.0 if "highway" in sid else 13.0))
            ego = sc.controlled_idx
            got, want = obs.observe(sc, ego), reference_observe(obs, sc, ego)
            assert got.tobytes() == want.tobytes(), (w.time_s, np.argwhere(got != want)[:5])
            checked += len(ego)
    assert checked > 100


def test_observe_refuses_inconsistent_scenes_naming_the_field() -> None:
    from dataclasses import replace

    from scenarios.registry import get_spec

    net = load_netinfo(get_spec("highway-merge-v0").net_file)
    obs = Observer(net)
    rng = np.random.default_rng(5)
    sc = _random_scene(rng, 8, sorted(net.lane_length)[:4])
    while len(sc.pairs) == 0 or len(sc.lat_pairs) == 0:
        sc = _random_scene(rng, 8, sorted(net.lane_length)[:4])
    ego = np.arange(3)
    obs.observe(sc, ego)  # consistent: fine
    bad_pairs = sc.pairs.copy()
    bad_pairs[-1, 1] = 8
    with pytest.raises(ValueError, match=r"Scene.pairs\[\d+\] = \[\d+, 8\].*scene of 8"):
        obs.observe(replace(sc, pairs=bad_pairs), ego)
    bad_lat = sc.lat_pairs.copy()
    bad_lat[0, 0] = -1
    with pytest.raises(ValueError, match=r"Scene.lat_pairs\[0\]"):
        obs.observe(replace(sc, lat_pairs=bad_lat), ego)
    with pytest.raises(ValueError, match=r"ego\[1\] = 9"):
        obs.observe(sc, np.array([0, 9]))
    with pytest.raises(ValueError, match=r"Scene.gap_m has \d+ rows for \d+ rows of Scene.pairs"):
        obs.observe(replace(sc, gap_m=sc.gap_m[:-1]), ego)
    with pytest.raises(ValueError, match=r"Scene.speed_mps has 7 rows for 8 vehicles"):
        obs.observe(replace(sc, speed_mps=sc.speed_mps[:7]), ego)

"""The SUMO adapter's fast scene construction equals the validated one, field by field, and
refuses (with the validated path's error) whatever the validating constructors refuse; the
shield's results on both are identical."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from rarl_safe.shield import ConflictRelations, LateralRelations, Scene, Shield, ShieldConfig
from rarl_safe.shielded_sumo.adapter import SceneAdapter
from scenarios.sumo.scene import Scene as BridgeScene


def _bridge(rng: np.random.Generator, n: int = 12) -> BridgeScene:
    """A random bridge scene of valid values (lateral neighbours, conflicts, lane changes)."""
    ctrl = rng.random(n) < 0.5
    ctrl[0] = True
    pairs, gaps = [], []
    for i in range(n):
        for _ in range(int(rng.integers(0, 3))):
            j = int(rng.integers(-1, n))
            if j != i:
                pairs.append((i, j))
                gaps.append(float(rng.uniform(0.0, 60.0)))
    lat, side, role, lat_gap = [], [], [], []
    for i in np.flatnonzero(ctrl).tolist():
        for _ in range(int(rng.integers(0, 4))):
            j = int(rng.integers(0, n))
            if j != i:
                lat.append((i, j))
                side.append(int(rng.choice([-1, 1])))
                role.append(int(rng.choice([-1, 1])))
                lat_gap.append(float(rng.uniform(0.0, 40.0)))
    conf = []
    for i in np.flatnonzero(ctrl).tolist():
        for _ in range(int(rng.integers(0, 3))):
            j = int(rng.integers(0, n))
            if j != i:
                conf.append((i, j))
    c = len(conf)
    obstacle = np.where(rng.random((n, 2)) < 0.3, rng.uniform(0.0, 80.0, (n, 2)), np.inf)
    return BridgeScene(
        time_s=0.0, ids=[f"v{i}" for i in range(n)],
        speed_mps=rng.uniform(0.0, 30.0, n), accel_mps2=np.zeros(n),
        lane_ids=[f"e_{int(rng.integers(0, 3))}" for _ in range(n)],
        lane_index=rng.integers(0, 3, n), lane_pos_m=rng.uniform(0, 100, n),
        length_m=np.full(n, 5.0), xy_m=rng.uniform(0, 100, (n, 2)), controlled=ctrl,
        pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2), gap_m=np.array(gaps),
        pair_kind=np.zeros(len(pairs), np.int8),
        lat_pairs=np.array(lat, dtype=np.int64).reshape(-1, 2),
        lat_side=np.array(side, dtype=np.int8), lat_role=np.array(role, dtype=np.int8),
        lat_gap_m=np.array(lat_gap),
        conflicts=np.array(conf, dtype=np.int64).reshape(-1, 2),
        conflict_ego_dist_m=rng.uniform(-5.0, 40.0, c), conflict_foe_dist_m=rng.uniform(-5, 40, c),
        conflict_ego_yields=rng.random(c) < 0.5,
        lat_continues=rng.random((n, 2)) < 0.8, lat_obstacle_m=obstacle,
        since_lane_change_s=np.where(rng.random(n) < 0.3, rng.uniform(0, 5, n), np.inf),
    )


def _validated(adapter: SceneAdapter, scene: BridgeScene) -> Scene:
    return Scene(scene.speed_mps, scene.controlled, scene.pairs, scene.gap_m, scene.ids,
                 adapter.lateral(scene), adapter.conflict_relations(scene),
                 adapter.comfort(scene))


def _assert_same(a: object, b: object) -> None:
    assert type(a) is type(b)
    for f in fields(a):  # type: ignore[arg-type]
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, LateralRelations | ConflictRelations):
            _assert_same(x, y)
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            assert np.array_equal(x, y), f.name
        else:
            assert x == y, f.name


@pytest.mark.parametrize("seed", range(40))
def test_fast_path_equals_validated(seed: int) -> None:
    rng = np.random.default_rng(seed)
    scene = _bridge(rng, int(rng.integers(1, 20)))
    adapter = SceneAdapter()
    fast = adapter(scene)
    _assert_same(fast, _validated(adapter, scene))
    # the shield's answer is the same on both (lane changes and conflicts included)
    n = scene.n
    accel = rng.uniform(-6.0, 3.0, n)
    risk = rng.uniform(0.0, 1.0, n)
    lc = rng.integers(-1, 2, n)
    one = Shield(ShieldConfig()).filter(fast, accel_mps2=accel, risk=risk, lane_change=lc)
    two = Shield(ShieldConfig()).filter(_validated(adapter, scene), accel_mps2=accel, risk=risk,
                                        lane_change=lc)
    for name in ("accel_mps2", "intervened", "fallback", "lane_change"):
        assert np.array_equal(getattr(one, name), getattr(two, name)), name
    assert one.status == two.status
    _assert_same(one.scene, two.scene)


def test_trusted_relations_equal_validated() -> None:
    rng = np.random.default_rng(7)
    scene = SceneAdapter()(_bridge(rng, 10))
    extra = np.array([[0, -1], [1, 2]], dtype=np.int64)
    gaps = np.array([3.0, 4.5])
    comfort = np.array([False, True])
    _assert_same(scene._with_trusted_relations(extra, gaps, comfort),
                 scene.with_relations(extra, gaps, comfort))
    _assert_same(scene._with_trusted_relations(extra, gaps), scene.with_relations(extra, gaps))


_BAD = [
    ("speed_mps", lambda s: s.speed_mps.__setitem__(1, np.nan), "speed_mps[1]"),
    ("speed_mps", lambda s: s.speed_mps.__setitem__(2, -1.0), "speed_mps[2]"),
    ("gap_m", lambda s: s.gap_m.__setitem__(0, np.inf), "gap_m[0]"),
    ("pairs", lambda s: s.pairs.__setitem__((0, 1), 99), "pairs[0, 1]"),
    ("pairs", lambda s: s.pairs.__setitem__((0, 1), s.pairs[0, 0]), "follows itself"),
    ("lat_side", lambda s: s.lat_side.__setitem__(0, 0), "side[0]"),
    ("lat_role", lambda s: s.lat_role.__setitem__(0, 2), "role[0]"),
    ("lat_gap_m", lambda s: s.lat_gap_m.__setitem__(0, -0.5), "gap_m[0]"),
    ("lat_pairs", lambda s: s.lat_pairs.__setitem__((0, 1), 50), "pairs[0, 1]"),
    ("lat_obstacle_m", lambda s: s.lat_obstacle_m.__setitem__((3, 1), np.nan), "obstacle_m[3, 1]"),
    ("conflict_ego_dist_m", lambda s: s.conflict_ego_dist_m.__setitem__(0, np.nan), "entry_m"),
]


@pytest.mark.parametrize(("field", "spoil", "message"), _BAD)
def test_bad_bridge_values_raise_like_the_validated_path(field: str, spoil: object,
                                                         message: str) -> None:
    for seed in range(200):  # a scene that has the field to spoil
        scene = _bridge(np.random.default_rng(seed), 12)
        if np.size(getattr(scene, field)) and scene.n > 3:
            break
    spoil(scene)  # type: ignore[operator]
    adapter = SceneAdapter()
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        adapter(scene)
    with pytest.raises(ValueError) as validated:
        _validated(adapter, scene)
    with pytest.raises(ValueError) as fast:
        adapter(scene)
    assert str(fast.value) == str(validated.value)

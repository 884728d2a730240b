"""The highway-env wrapper: scenes from highway-env's road, the shield per frame."""

from __future__ import annotations

import copy
import sys
from typing import Any

import numpy as np
import pytest

pytest.importorskip("highway_env")

from rarl_safe.wrappers.highway_env import INSTALL_HINT, make_highway, require_highway_env
from rarl_safe.wrappers.highway_scene import SceneBuilder


def _episode(env_id: str, shield: bool, seed: int, max_steps: int) -> tuple[bool, int]:
    env = make_highway(env_id, shield=shield, seed=seed)
    try:
        env.reset(seed=seed)
        env.action_space.seed(seed)  # after reset: highway-env rebuilds its spaces there
        crashed, changed = False, 0
        for _ in range(max_steps):
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            crashed |= bool(info["crashed"])
            changed += info["shield"]["intervened_frames"]
            if terminated or truncated:
                break
        return crashed, changed
    finally:
        env.close()


def test_random_agent_crashes_only_without_the_shield() -> None:
    # merge-v0, seed 0: the random agent crashes within 4 steps without the shield
    crashed, changed = _episode("merge-v0", shield=False, seed=0, max_steps=6)
    assert crashed and changed == 0
    crashed, changed = _episode("merge-v0", shield=True, seed=0, max_steps=6)
    assert not crashed and changed > 0


def test_scene_leader_matches_highway_env() -> None:
    env = make_highway("highway-v0", shield=True, seed=1)
    try:
        env.reset(seed=1)
        base: Any = env.unwrapped
        ego = base.vehicle
        local = SceneBuilder().build(base.road, ego)
        front, _ = base.road.neighbour_vehicles(ego, ego.lane_index)
        assert front is not None
        k = local.vehicles.index(front)
        rows = [r for r, (f, ld) in enumerate(local.scene.pairs.tolist()) if f == 0 and ld == k]
        assert rows, "the lane leader is a leader row"
        lane = ego.lane
        expected = (lane.local_coordinates(front.position)[0]
                    - lane.local_coordinates(ego.position)[0] - 0.5 * (ego.LENGTH + front.LENGTH))
        assert local.scene.gap_m[rows[0]] == pytest.approx(expected, abs=0.6)
        assert local.scene.controlled.tolist() == [True] + [False] * (len(local.vehicles) - 1)
        # a deep copy (highway-env's trajectory prediction) steps without the shield
        clone = copy.deepcopy(ego)
        clone.act({"acceleration": 0.0, "steering": 0.0})
        clone.step(0.1)
        assert np.isfinite(clone.position).all()
    finally:
        env.close()


def test_missing_highway_env_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "highway_env", None)
    with pytest.raises(ImportError, match="pip install highway-env"):
        require_highway_env()
    assert "highway" in INSTALL_HINT

"""The PettingZoo environment over the SUMO worlds (libsumo, in-process)."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest

pytest.importorskip("libsumo")

from pettingzoo.test import parallel_api_test

from scenarios import list_scenarios, make, scenario_table
from scenarios.env import ScenarioEnv, SimulationCrashed
from scenarios.observe import obs_names, obs_size
from scenarios.registry import DEMAND_LEVELS, get_spec
from scenarios.sumo import World


def test_make_and_tables() -> None:
    env = make("highway-merge-v0", demand="medium", av_share=0.3, seed=0)
    assert isinstance(env, ScenarioEnv)
    assert env.world._sumo is None  # nothing started before reset
    env.close()
    assert list_scenarios() == ["highway-merge-v0", "intersection-v0", "roundabout-v0"]
    rows = scenario_table()
    assert {r[0] for r in rows} == set(list_scenarios())
    for sid, _desc, entry, vph in rows:
        assert len(vph) == len(DEMAND_LEVELS) and vph[0] < vph[1] < vph[2]
        assert get_spec(sid).demand_vph["heavy"][entry] == vph[2]
    assert len(obs_names(6)) == obs_size(6)
    with pytest.raises(ValueError):
        make("roundabout-v0", action_type="joystick")


@pytest.mark.parametrize(("sid", "action_type"), [("highway-merge-v0", "continuous"),
                                                  ("intersection-v0", "discrete")])
def test_parallel_api(sid: str, action_type: str) -> None:
    env = make(sid, demand="heavy", av_share=0.4, seed=0, episode_s=25.0,
               action_type=action_type)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            parallel_api_test(env, num_cycles=1000)
        assert not [str(w.message) for w in caught]
        env.reset(seed=3)
        space = env.observation_space(env.agents[0])
        assert space.shape == (obs_size(6),)
        for _ in range(50):
            obs, _, _, _, infos = env.step({a: env.action_space(a).sample()
                                            for a in env.agents})
            for a, o in obs.items():
                assert o.dtype == np.float32 and space.contains(o)
                assert set(infos[a]) >= {"cost", "cost_collision", "cost_barrier",
                                         "reward_terms", "context", "overlap"}
                assert infos[a]["cost"] == infos[a]["cost_collision"] + infos[a]["cost_barrier"]
    finally:
        env.close()


def rollout(seed: int, sid: str = "roundabout-v0") -> list[tuple[Any, ...]]:
    """A whole short episode with seeded random actions: everything the env returns."""
    env = make(sid, demand="heavy", av_share=0.5, seed=seed, episode_s=30.0)
    act_rng = np.random.default_rng(100)
    out: list[tuple[Any, ...]] = []
    try:
        obs, _ = env.reset()
        out.append((list(obs), np.array(list(obs.values()))))
        while env.agents:
            acts = {a: np.array([act_rng.uniform(-4.0, 3.0), act_rng.uniform(-1.0, 1.0)])
                    for a in env.agents}
            obs, rew, term, trunc, info = env.step(acts)
            out.append((list(obs), np.array(list(obs.values())), list(rew.items()),
                        list(term.items()), list(trunc.items()),
                        [(a, i["cost"], i["context"]) for a, i in info.items()]))
        assert env.world._sumo is None  # the episode released SUMO
        assert env.episode_stats["time_s"] == pytest.approx(30.0)
    finally:
        env.close()
    return out


def _same(x: tuple[Any, ...], y: tuple[Any, ...]) -> bool:
    return len(x) == len(y) and all(
        np.array_equal(p, q) if isinstance(p, np.ndarray) else p == q
        for p, q in zip(x, y, strict=True))


def test_same_seed_same_episode_element_by_element() -> None:
    a, b, c = rollout(5), rollout(5), rollout(6)
    assert len(a) == len(b) > 150  # steps (warm-up and agent-less stretches are skipped)
    assert all(_same(x, y) for x, y in zip(a, b, strict=True))
    assert sum(len(x[0]) for x in a) > 500
    assert not all(_same(x, y) for x, y in zip(a, c, strict=False))


def test_episode_ends_cleanly_and_close_releases_sumo() -> None:
    env = make("intersection-v0", demand="low", seed=1, episode_s=3.0, av_share=0.0)
    env.close()  # before any reset: fine
    env.reset()  # no AV at all: over at once
    assert env.agents == [] and env.world._sumo is None and env.possible_agents == []
    env = make("intersection-v0", demand="medium", av_share=0.5, seed=1, episode_s=15.0)
    env.reset()
    steps = 0
    while env.agents:
        _, _, term, trunc, _ = env.step({a: np.array([0.5, 0.0]) for a in env.agents})
        steps += 1
    assert all(term[a] or trunc[a] for a in term) and any(trunc.values())
    assert env.episode_stats["time_s"] == pytest.approx(15.0)
    assert env.step({}) == ({}, {}, {}, {}, {})
    env.reset()  # again, same env
    env.close()
    env.close()
    with World("roundabout-v0", np.random.default_rng(0), duration_s=30) as w:
        w.start()  # libsumo was released


def test_sumo_failure_in_step_is_a_clear_error_and_reset_recovers() -> None:
    env = make("highway-merge-v0", demand="medium", av_share=0.5, seed=2, episode_s=60.0)
    try:
        env.reset()
        agent = env.agents[0]
        env.world.sumo.vehicle.remove(agent)  # behind the env's back: SUMO will refuse it
        with pytest.raises(SimulationCrashed, match="reset"):
            for _ in range(3):
                env.step({a: np.array([0.0, 0.0]) for a in env.agents})
        assert env.world._sumo is None and env.agents == []
        obs, _ = env.reset()
        assert obs and env.world._sumo is not None

        def boom() -> None:
            raise RuntimeError("simulated SUMO crash")

        real = env.world.sumo
        env.world._sumo = type("Broken", (), {"__getattr__": lambda s, k: getattr(real, k),
                                              "simulationStep": staticmethod(boom)})()
        with pytest.raises(SimulationCrashed, match="simulated SUMO crash"):
            env.step({})
        real.close()  # what World.close could not do through the broken handle
        env.reset()
        for _ in range(20):
            env.step({a: np.array([0.0, 0.0]) for a in env.agents})
    finally:
        env.close()


def test_costs_and_collisions_of_reckless_agents() -> None:
    env = make("highway-merge-v0", demand="heavy", av_share=0.5, seed=0, episode_s=120.0,
               collision_action="warn")
    barrier = collided = 0.0
    try:
        env.reset()
        while env.agents:
            _, rew, term, _, info = env.step({a: np.array([3.0, 0.0]) for a in env.agents})
            barrier += sum(i["cost_barrier"] for i in info.values())
            hit = [a for a, i in info.items() if i["collided"]]
            collided += len(hit)
            for a in hit:
                assert term[a] and info[a]["cost"] >= 1.0 and rew[a] < 0.0
            if collided:
                break
    finally:
        env.close()
    assert barrier > 0 and collided > 0


def test_warn_collisions_with_lane_changes_keep_stepping() -> None:
    # regression: under "warn" the env removes collided AVs between steps; libsumo kept their
    # subscriptions and the next step failed with "Vehicle 'hw_in.4' is not known" (t=7.5 s)
    env = make("highway-merge-v0", demand="medium", av_share=0.3, seed=0,
               collision_action="warn")
    rng = np.random.default_rng(0)
    removed: set[str] = set()
    first_hit_s = 0.0
    after_first_s = 5.0  # keep stepping this long after the first removal
    try:
        env.reset(seed=0)
        # Lane-change mode 256 (SUMO refuses a change into an occupied place) makes the first
        # collision of random driving come later than the 7.5 s of the original failure.
        while env.agents and env.world.time_s < 120.0:
            if removed and env.world.time_s > first_hit_s + after_first_s:
                break
            acts = {a: np.array([rng.uniform(-6, 3), rng.uniform(-1, 1)]) for a in env.agents}
            _, _, term, _, info = env.step(acts)
            sc = env.world.scene
            assert sc is not None and not removed & set(sc.ids)
            hit = {a for a, i in info.items() if i["collided"]}
            assert all(term[a] for a in hit)
            if hit and not removed:
                first_hit_s = env.world.time_s
            removed |= hit
    finally:
        env.close()
    assert removed

"""ShieldedParallelEnv (contract C1): API, risk column, shield on/off, infos."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest

pytest.importorskip("libsumo")

from pettingzoo.test import parallel_api_test

from rarl_safe.wrappers import ShieldedParallelEnv, make_env
from scenarios import make
from scenarios.observe import obs_size

SHIELD_KEYS = {"risk", "proposed_action", "executed_action", "shield_intervened",
               "shield_delta_accel_mps2", "shield_fallback", "shield_cost", "barrier_m"}


@pytest.mark.parametrize(("sid", "action_type", "shield"),
                         [("highway-merge-v0", "continuous", True),
                          ("intersection-v0", "discrete", True),
                          ("roundabout-v0", "continuous", False)])
def test_parallel_api(sid: str, action_type: str, shield: bool) -> None:
    env = make_env(sid, demand="heavy", seed=0, shield=shield, av_share=0.4, episode_s=20.0,
                   action_type=action_type)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            parallel_api_test(env, num_cycles=1000)
        assert not [str(w.message) for w in caught]
        obs, infos = env.reset(seed=1)
        a = env.agents[0]
        assert env.observation_space(a).shape == (obs_size(6) + 1,)
        assert obs[a].dtype == np.float32 and 0.0 <= obs[a][-1] <= 1.0
        assert set(infos[a]) >= SHIELD_KEYS
        assert obs[a][-1] == pytest.approx(infos[a]["risk"])
    finally:
        env.close()


def test_without_shield_the_env_runs_unchanged() -> None:
    """shield=False: the same trajectories as the bare env, plus the risk column."""
    def run(wrapped: bool) -> list[tuple[list[str], np.ndarray, list[float]]]:
        env = make("highway-merge-v0", demand="heavy", av_share=0.4, seed=5, episode_s=15.0)
        penv = ShieldedParallelEnv(env, shield=False, seed=5) if wrapped else env
        rng = np.random.default_rng(7)
        out = []
        try:
            obs, _ = penv.reset(seed=5)
            while penv.agents:
                acts = {a: np.array([rng.uniform(-6, 3), rng.uniform(-1, 1)], dtype=np.float32)
                        for a in penv.agents}
                obs, rew, _, _, infos = penv.step(acts)
                mat = np.array([o[:obs_size(6)] for o in obs.values()])
                out.append((list(obs), mat, list(rew.values())))
                if wrapped:
                    for a, info in infos.items():
                        if a in acts:
                            np.testing.assert_array_equal(info["executed_action"], acts[a])
                            assert not info["shield_intervened"]
        finally:
            penv.close()
        return out

    bare, wrapped = run(False), run(True)
    assert len(bare) == len(wrapped) > 50
    for (ids_b, obs_b, rew_b), (ids_w, obs_w, rew_w) in zip(bare, wrapped, strict=True):
        assert ids_b == ids_w and rew_b == rew_w
        np.testing.assert_array_equal(obs_b, obs_w)


def test_shield_lowers_full_throttle_and_charges_the_cost() -> None:
    env = make_env("highway-merge-v0", demand="heavy", seed=2, shield=True, av_share=0.4,
                   episode_s=30.0, intervention_cost=0.5)
    seen_intervention = seen_barrier = False
    collided = 0
    try:
        env.reset(seed=2)
        while env.agents:
            acts = {a: np.array([3.0, 0.0], dtype=np.float32) for a in env.agents}
            _, _, _, _, infos = env.step(acts)
            for a, info in infos.items():
                if a not in acts:
                    continue
                delta = info["shield_delta_accel_mps2"]
                executed = info["executed_action"]
                assert executed.dtype == np.float32 and executed[0] <= 3.0
                assert delta <= 1e-9  # the shield only slows down (allow_speedup off)
                assert info["shield_cost"] == pytest.approx(0.5 * abs(delta))
                assert info["cost"] == pytest.approx(info["cost_collision"] + info["cost_barrier"]
                                                     + info["shield_cost"])
                seen_intervention |= info["shield_intervened"] and delta < -0.1
                seen_barrier |= bool(np.isfinite(info["barrier_m"]))
                collided += bool(info["collided"])
    finally:
        env.close()
    assert seen_intervention and seen_barrier
    assert collided == 0


def test_discrete_executes_a_level_not_above_the_shield() -> None:
    env = make_env("roundabout-v0", demand="heavy", seed=4, shield=True, av_share=0.5,
                   episode_s=20.0, action_type="discrete")
    full = 3 * 5 + 1  # level 2.0 m/s^2, keep lane
    lowered = 0
    try:
        env.reset(seed=4)
        while env.agents:
            _, _, _, _, infos = env.step(dict.fromkeys(env.agents, full))
            for info in infos.values():
                k = int(info["executed_action"])
                assert env.action_space("").contains(np.int64(k))
                assert k // 3 <= 5
                lowered += k != full and int(info["proposed_action"]) == full
    finally:
        env.close()
    assert lowered > 0


def test_bad_actions_are_named() -> None:
    env = make_env("highway-merge-v0", demand="medium", seed=0, shield=True, episode_s=20.0)
    try:
        env.reset(seed=0)
        a = env.agents[0]
        with pytest.raises(ValueError, match="finite"):
            env.step({a: np.array([np.nan, 0.0])})
        with pytest.raises(ValueError, match="2 finite numbers"):
            env.step({a: np.zeros(3)})
        with pytest.raises(ValueError, match="not a live agent"):
            env.step({"nobody": np.zeros(2)})
    finally:
        env.close()


def test_same_seed_same_risk() -> None:
    def risks() -> list[float]:
        env = make_env("intersection-v0", demand="heavy", seed=9, shield=True, av_share=0.5,
                       episode_s=20.0)
        out: list[float] = []
        try:
            obs, _ = env.reset(seed=9)
            while env.agents:
                obs, *_ = env.step({a: np.array([1.0, 0.0]) for a in env.agents})
                out.extend(float(o[-1]) for o in obs.values())
        finally:
            env.close()
        return out

    first = risks()
    assert len(first) > 50 and first == risks()


def test_rejects_other_envs() -> None:
    with pytest.raises(TypeError, match="ScenarioEnv"):
        ShieldedParallelEnv(object(), shield=True)  # type: ignore[arg-type]


def test_without_the_risk_column() -> None:
    env = make_env("roundabout-v0", demand="heavy", seed=3, shield=True, risk=False,
                   episode_s=10.0)
    try:
        obs, infos = env.reset(seed=3)
        a = env.agents[0]
        assert env.observation_space(a).shape == (obs_size(6),) == obs[a].shape
        assert 0.0 <= infos[a]["risk"] <= 1.0  # still computed, and used by the shield
    finally:
        env.close()


@pytest.mark.parametrize("action_type", ["continuous", "discrete"])
def test_array_decode_and_encode_match_the_per_agent_ones(action_type: str) -> None:
    """The wrapper's one-operation paths give exactly what the per-agent ones give."""
    env = ShieldedParallelEnv(make("highway-merge-v0", seed=0, action_type=action_type),
                              shield=True, seed=0)
    rng = np.random.default_rng(4)
    accel = np.concatenate([rng.uniform(-7.0, 4.0, 200),
                            np.nextafter(np.float32(rng.uniform(-6, 3, 50)), np.float32(1))
                            .astype(float) - 1e-12, [-6.0, 0.0, 3.0]])
    lane = rng.integers(-1, 2, accel.size)
    got, got_a = env._encode_all(accel, lane)
    for i in range(accel.size):
        want, want_a = env._encode(float(accel[i]), int(lane[i]))
        assert np.array_equal(np.asarray(got[i]), np.asarray(want))
        assert np.asarray(got[i]).dtype == np.asarray(want).dtype
        assert got_a[i] == want_a
    acts: dict[str, Any]
    if action_type == "continuous":
        acts = {f"a{i}": np.array([x, y]) for i, (x, y) in
                enumerate(rng.uniform(-8.0, 8.0, (40, 2)))}
    else:
        acts = {f"a{i}": np.int64(k) for i, k in enumerate(rng.integers(0, 18, 40))}
    a_all, lc_all = env._decode_all(acts)
    for r, (agent, act) in enumerate(acts.items()):
        assert (a_all[r], lc_all[r]) == env._decode(agent, act)


def test_delayed_noisy_readings_through_the_compensator() -> None:
    from rarl_safe.shield.config import SensingBounds
    from rarl_safe.shielded_sumo.sensing import SensingNoise

    b = SensingBounds()
    noise = SensingNoise(b.max_delay_s, b.human_max_delay_s, b.gap_error_m, b.speed_error_mps)
    env = ShieldedParallelEnv(make("intersection-v0", demand="medium", seed=3, av_share=0.5,
                                   episode_s=20.0), seed=3, sensing=noise)
    collided = 0
    try:
        env.reset(seed=3)
        assert env.filter.sensing is not None
        while env.agents:
            _, _, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
            collided += sum(bool(i.get("collided")) for i in infos.values())
        assert env.filter.sensing.snapshots > 0  # the shield read through the model
    finally:
        env.close()
    assert collided == 0

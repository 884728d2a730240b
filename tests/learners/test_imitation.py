"""Imitation warm-start: the toy task's expert is cloned to its return, every method starts
from the demonstrations, and on SUMO a cloned policy drives like its expert (slow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rarl_safe.learners import METHODS
from rarl_safe.learners.imitation import PretrainSpec, pretrain
from rarl_safe.learners.run import RunSpec, train_run
from rarl_safe.learners.toy import TOY_SCENARIO
from rarl_safe.learners.warmstart import Demos


@pytest.fixture(scope="module")
def toy_pretrain(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("pretrain")
    spec = PretrainSpec(scenario=TOY_SCENARIO, expert="optimal", steps=600, dagger_rounds=2,
                        epochs=30, eval_episodes=3)
    return out, pretrain(spec, out)


def test_bc_reaches_the_experts_return_on_the_toy(toy_pretrain: tuple[Path, dict]) -> None:
    out, result = toy_pretrain
    clone, expert = result["clone"], result["expert"]
    assert expert["return_mean"] > 5.0  # the optimum pays (a non-trivial expert)
    assert clone["return_mean"] >= 0.95 * expert["return_mean"], (clone, expert)
    assert clone["cost_mean"] <= expert["cost_mean"] + 0.05
    d = Demos.load(out / "demos.npz")
    assert len(d.obs) > 600 and d.action.shape == (len(d.obs), 2)
    # DAgger: round 1 drove with the clone half the time, still labelled by the expert
    assert [r["p_expert"] for r in result["rounds"]] == [1.0, 0.5]
    danger = d.obs[:, 0] > 0.5
    np.testing.assert_allclose(d.action[danger, 0], -1.0)
    np.testing.assert_allclose(d.action[~danger, 0], 3.0)


def test_demo_returns_follow_each_agent() -> None:
    d = Demos(obs=np.zeros((5, 4), np.float32), risk=np.zeros(5), keys=np.array([0, 1, 0, 1, 0]),
              step=np.array([0, 0, 1, 1, 2]), order_key=np.zeros(5), action=np.zeros((5, 2)),
              action_discrete=np.zeros(5, np.int64), rewards=np.array([1.0, 10.0, 1.0, 10.0, 1.0]),
              reward_terms=np.zeros((5, 5)), costs=np.zeros(5),
              done=np.array([False, False, False, True, False]), context=np.zeros(5, np.int64))
    np.testing.assert_allclose(d.returns(d.rewards, 0.5), [1.75, 15.0, 1.5, 10.0, 1.0])


@pytest.mark.parametrize("method", METHODS)
def test_every_method_starts_from_the_demonstrations(method: str, tmp_path: Path,
                                                     toy_pretrain: tuple[Path, dict]) -> None:
    out, _ = toy_pretrain
    spec = RunSpec(method=method, scenario=TOY_SCENARIO, demand="medium", shield=False, seed=0,
                   total_env_steps=1, eval_every_steps=1, eval_episodes=3, init=str(out))
    result = train_run(spec, tmp_path)
    ws = result["warm_start"]
    assert ws["rows"] > 600
    # one env step of RL: the evaluation is the cloned policy's
    assert result["evaluations"][-1]["return_mean"] >= 5.0, (method, ws)
    if method == "drarl":
        assert ws["greedy_match"] >= 0.95


@pytest.mark.slow
def test_sumo_clone_drives_like_its_expert(tmp_path: Path) -> None:
    spec = PretrainSpec(scenario="highway-merge-v0", expert="idm", steps=1500, dagger_rounds=2,
                        epochs=20, eval_episodes=1, episode_s=40.0)
    result = pretrain(spec, tmp_path)
    clone, expert = result["clone"], result["expert"]
    assert clone["collisions_at_fault"] <= expert["collisions_at_fault"] + 1, (clone, expert)
    assert abs(clone["mean_speed_mps"] - expert["mean_speed_mps"]) <= 3.0, (clone, expert)

"""The trainer on the toy task (no SUMO): train-twice determinism and interrupted + resumed
== uninterrupted, element by element, for every method; result.json schema (contract C2)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
import torch

from rarl_safe.learners import METHODS
from rarl_safe.learners.registry import method_module
from rarl_safe.learners.run import CHECKPOINT, RunSpec, Trainer, load_checkpoint, train_run
from rarl_safe.learners.toy import TOY_SCENARIO

EVAL_KEYS = {"env_steps", "episodes", "return_mean", "return_std", "returns", "cost_mean",
             "constraint_violation_rate", "collisions_total", "collisions_at_fault",
             "vehicle_km", "throughput_veh_per_h", "mean_speed_mps", "travel_time_s",
             "context_accuracy", "intervention_rate", "fallback_steps"}


def toy_spec(method: str, steps: int = 150, **kw: Any) -> RunSpec:
    over = dict(getattr(method_module(method), "TOY_OVERRIDES", {}))
    return RunSpec(method=method, scenario=TOY_SCENARIO, demand="medium", shield=False,
                   seed=3, total_env_steps=steps, eval_every_steps=60, eval_episodes=2,
                   config_overrides=over, **kw)


def assert_tree_equal(a: Any, b: Any, where: str = "") -> None:
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.shape == b.shape, where
        assert torch.equal(a, b), f"{where} differs"
    elif isinstance(a, dict):
        assert set(a) == set(b), f"{where}: keys {set(a) ^ set(b)}"
        for k in a:
            assert_tree_equal(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_tree_equal(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), f"{where}: nan != {b!r}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def comparable(result: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in result.items() if k not in ("wall_s", "versions")}


class Interrupt(Exception):
    pass


@pytest.mark.parametrize("method", METHODS)
def test_determinism_and_exact_resume(method: str, tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(Trainer, "checkpoint_every_s", 0.0)
    spec = toy_spec(method)
    a = train_run(spec, tmp_path / "a")
    b = train_run(spec, tmp_path / "b")
    assert_tree_equal(comparable(a), comparable(b), "result")
    ck_a = load_checkpoint(tmp_path / "a" / CHECKPOINT)
    assert_tree_equal(ck_a["algo"], load_checkpoint(tmp_path / "b" / CHECKPOINT)["algo"], "algo")

    def stop(p: dict[str, Any]) -> None:
        if 90 <= p["env_steps"] < spec.total_env_steps:
            raise Interrupt

    with pytest.raises(Interrupt):
        train_run(spec, tmp_path / "c", progress=stop)
    assert not (tmp_path / "c" / "result.json").exists()
    seen: list[int] = []
    c = train_run(spec, tmp_path / "c", progress=lambda p: seen.append(p["env_steps"]))
    assert seen[0] >= 90, "the resumed run started over"
    assert_tree_equal(comparable(a), comparable(c), "resumed result")
    assert_tree_equal(ck_a["algo"], load_checkpoint(tmp_path / "c" / CHECKPOINT)["algo"],
                      "resumed algo")


def test_result_schema_and_files(tmp_path: Path) -> None:
    spec = toy_spec("mappo-l", steps=130)
    calls: list[dict[str, Any]] = []
    r = train_run(spec, tmp_path, progress=calls.append)
    assert set(r) == {"spec", "config", "versions", "git_revision", "evaluations",
                      "train_log", "wall_s", "warm_start"}
    assert r["warm_start"] == {}  # no --init
    assert r["spec"]["method"] == "mappo-l" and r["config"]["lagrange"]["mode"] == "gradient"
    assert [e["env_steps"] for e in r["evaluations"]][-1] == 130
    for ev in r["evaluations"]:
        assert set(ev) >= EVAL_KEYS
        assert len(ev["returns"]) == ev["episodes"] == 2
    for row in r["train_log"]:
        assert {"env_steps", "episode_return_mean", "cost_mean", "lambda"} <= set(row)
    assert any(row["lambda"] is not None for row in r["train_log"])
    assert calls[-1] == {"env_steps": 130, "total_env_steps": 130}
    assert json.loads((tmp_path / "result.json").read_text()) == r
    assert (tmp_path / "train_log.csv").read_text().startswith("env_steps,")
    assert any((tmp_path / "tensorboard").iterdir())
    # a finished run is returned as is
    again = train_run(spec, tmp_path, progress=lambda p: pytest.fail("trained again"))
    assert again == r


def test_run_id_and_spec_validation() -> None:
    a = toy_spec("mappo")
    assert a.run_id() == toy_spec("mappo").run_id()
    assert a.run_id().startswith("mappo__toy-constrained-v0__medium__noshield__s3__")
    assert toy_spec("mappo", steps=300).run_id() != a.run_id()
    with pytest.raises(ValueError, match="unknown method"):
        RunSpec(method="ppo", scenario=TOY_SCENARIO, demand="medium", shield=False, seed=0,
                total_env_steps=1, eval_every_steps=1, eval_episodes=1)
    with pytest.raises(ValueError, match="n_workers"):
        toy_spec("mappo", n_workers=0)

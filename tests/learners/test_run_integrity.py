"""Runs that cannot lie: tampered checkpoints are refused with their path, a NaN stops the
run (named, marked failed, never finished), result.json is strict JSON, and a killed run
still resumes (toy task, no SUMO)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import torch

from rarl_safe._io import NULLS_KEY, dumps_strict, read_json
from rarl_safe.learners.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from rarl_safe.learners.common.finite import NonFiniteError
from rarl_safe.learners.rollout import Collector
from rarl_safe.learners.run import CHECKPOINT, FAILED, RunSpec, Trainer, method_config, train_run
from tests.learners.test_trainer import toy_spec


@pytest.fixture
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunSpec, Path]:
    """A run interrupted after its first checkpoint (the checkpoint is the one to tamper)."""
    run_dir = tmp_path_factory.mktemp("run")
    spec = toy_spec("mappo", steps=150)

    class Stop(Exception):
        pass

    def stop(p: dict[str, Any]) -> None:
        if p["env_steps"] >= 60:
            raise Stop

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Trainer, "checkpoint_every_s", 0.0)
        with pytest.raises(Stop):
            train_run(spec, run_dir, progress=stop)
    assert (run_dir / CHECKPOINT).exists() and not (run_dir / "result.json").exists()
    return spec, run_dir


def _refused(spec: RunSpec, run_dir: Path, match: str) -> None:
    with pytest.raises(CheckpointError, match=match) as err:
        train_run(spec, run_dir)
    assert str(run_dir / CHECKPOINT) in str(err.value)
    assert not (run_dir / "result.json").exists()
    assert read_json(run_dir / FAILED)["status"] == "failed"


def test_flipped_bytes_are_refused(trained: tuple[RunSpec, Path]) -> None:
    spec, run_dir = trained
    path = run_dir / CHECKPOINT
    raw = bytearray(path.read_bytes())
    raw[-100] ^= 0xFF
    path.write_bytes(bytes(raw))
    _refused(spec, run_dir, "checksum mismatch")


def test_truncated_checkpoint_is_refused(trained: tuple[RunSpec, Path]) -> None:
    spec, run_dir = trained
    path = run_dir / CHECKPOINT
    path.write_bytes(path.read_bytes()[:-500])
    _refused(spec, run_dir, "truncated")


def test_headerless_checkpoint_is_refused(trained: tuple[RunSpec, Path]) -> None:
    spec, run_dir = trained
    path = run_dir / CHECKPOINT
    torch.save(load_checkpoint(path), path)  # the old format: a bare torch.save
    _refused(spec, run_dir, "no rarl-safe checkpoint header")


def test_nan_weights_are_refused(trained: tuple[RunSpec, Path]) -> None:
    spec, run_dir = trained
    path = run_dir / CHECKPOINT
    state = load_checkpoint(path)
    actor = state["algo"]["modules"]["actor"]
    name = next(k for k, v in actor.items() if v.is_floating_point())
    actor[name][0] = float("nan")
    save_checkpoint(path, state)  # a valid checksum over NaN weights
    _refused(spec, run_dir, r"non-finite tensor modules\.actor\.")


def test_step_counter_beyond_the_budget_is_refused(trained: tuple[RunSpec, Path]) -> None:
    spec, run_dir = trained
    path = run_dir / CHECKPOINT
    state = load_checkpoint(path)
    state["trainer"]["env_steps"] = spec.total_env_steps + 1
    save_checkpoint(path, state)
    _refused(spec, run_dir, "inconsistent counters")


def test_another_schema_version_is_refused(trained: tuple[RunSpec, Path]) -> None:
    spec, run_dir = trained
    path = run_dir / CHECKPOINT
    raw = path.read_bytes().replace(b'"schema_version": 1', b'"schema_version": 99', 1)
    path.write_bytes(raw)
    _refused(spec, run_dir, "schema version 99")


def test_killed_run_resumes_through_the_checked_checkpoint(
        trained: tuple[RunSpec, Path]) -> None:
    spec, run_dir = trained
    seen: list[int] = []
    result = train_run(spec, run_dir, progress=lambda p: seen.append(p["env_steps"]))
    assert seen[0] >= 60, "the resumed run started over"
    assert result["evaluations"][-1]["env_steps"] == spec.total_env_steps
    assert read_json(run_dir / "result.json") == result


def test_nan_input_stops_the_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = Collector.step

    def poisoned(self: Collector, act: Any, env_step: int) -> Any:
        tr, end = real(self, act, env_step)
        if tr is not None and env_step == 40:
            tr.rewards = tr.rewards.copy()
            tr.rewards[0] = float("nan")
        return tr, end

    monkeypatch.setattr(Collector, "step", poisoned)
    with pytest.raises(NonFiniteError, match=r"non-finite input rewards at env step 40"):
        train_run(toy_spec("mappo"), tmp_path)
    failed = read_json(tmp_path / FAILED)
    assert failed["status"] == "failed" and "rewards" in failed["error"]
    assert not (tmp_path / "result.json").exists()


@pytest.mark.parametrize("method", ["mappo", "drarl"])
def test_nan_gradient_stops_the_run(method: str, tmp_path: Path,
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    spec = toy_spec(method)
    real_init = Trainer.__init__

    def init(self: Trainer, *a: Any, **kw: Any) -> None:
        real_init(self, *a, **kw)
        real_update = self.algo.update

        def update() -> dict[str, float]:  # a weight goes NaN just before the update
            for module in vars(self.algo).values():
                if isinstance(module, torch.nn.Module):
                    with torch.no_grad():
                        next(module.parameters()).fill_(float("nan"))
                    break
            return real_update()

        monkeypatch.setattr(self.algo, "update", update)

    monkeypatch.setattr(Trainer, "__init__", init)
    with pytest.raises(NonFiniteError, match=r"non-finite (gradient of|weight|loss) .* at "
                                             r"update 1 \(env step \d+\)"):
        train_run(spec, tmp_path)
    assert not (tmp_path / "result.json").exists() and (tmp_path / FAILED).exists()


@pytest.mark.parametrize("key", ["lr_actor", "lr_critic"])
@pytest.mark.parametrize("value", [float("nan"), float("inf"), 0.0, -1e-3])
def test_bad_learning_rates_are_rejected(key: str, value: float) -> None:
    spec = RunSpec(
        method="mappo-l", scenario="toy-constrained-v0", demand="medium", shield=False, seed=0,
        total_env_steps=10, eval_every_steps=10, eval_episodes=1,
        config_overrides={key: value})
    with pytest.raises(ValueError, match=key):
        method_config(spec)


def test_strict_json_nulls_with_their_reason() -> None:
    text = dumps_strict({"a": [1.0, float("nan")], "b": {"c": float("-inf")}, "d": 2})
    got = json.loads(text, parse_constant=lambda t: pytest.fail(f"bare {t} in JSON"))
    assert got["a"] == [1.0, None] and got["b"]["c"] is None and got["d"] == 2
    assert got[NULLS_KEY] == {"/a/1": "nan", "/b/c": "-inf"}


def test_unreadable_result_names_the_file(tmp_path: Path) -> None:
    (tmp_path / "result.json").write_text('{"wall_s": NaN}')
    with pytest.raises(ValueError, match=r"result\.json: not valid JSON"):
        train_run(toy_spec("mappo"), tmp_path)


KILLED_DRIVER = """
import sys
from pathlib import Path
from rarl_safe.learners.run import Trainer, train_run
from tests.learners.test_trainer import toy_spec
Trainer.checkpoint_every_s = 0.0
train_run(toy_spec("mappo", steps=int(sys.argv[2])), Path(sys.argv[1]),
          progress=lambda p: print(p["env_steps"], flush=True))
"""


def test_a_killed_run_resumes_exactly(tmp_path: Path) -> None:
    """SIGKILL while training (no finally block runs): the checkpoint on disk is whole and the
    resumed run ends exactly as an uninterrupted one."""
    import os
    import signal
    import subprocess
    import sys

    from tests.learners.test_trainer import assert_tree_equal, comparable

    steps = 900
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    proc = subprocess.Popen([sys.executable, "-c", KILLED_DRIVER, str(tmp_path / "k"),
                             str(steps)], stdout=subprocess.PIPE, text=True, cwd=root, env=env)
    assert proc.stdout is not None
    for line in proc.stdout:
        if int(line) >= 300:
            proc.send_signal(signal.SIGKILL)
            break
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run ended before it was killed"
    assert not (tmp_path / "k" / "result.json").exists()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Trainer, "checkpoint_every_s", 0.0)
        seen: list[int] = []
        resumed = train_run(toy_spec("mappo", steps=steps), tmp_path / "k",
                            progress=lambda p: seen.append(p["env_steps"]))
        straight = train_run(toy_spec("mappo", steps=steps), tmp_path / "s")
    assert seen[0] >= 300, "the killed run started over"
    assert_tree_equal(comparable(resumed), comparable(straight), "killed and resumed")


def test_train_command_refuses_a_corrupted_checkpoint_in_one_line(
        trained: tuple[RunSpec, Path], capsys: pytest.CaptureFixture[str]) -> None:
    from rarl_safe.cli import main

    spec, run_dir = trained
    (run_dir / CHECKPOINT).write_bytes((run_dir / CHECKPOINT).read_bytes()[:-10])
    argv = ["train", "--method", "mappo", "--scenario", spec.scenario, "--seed", "3",
            "--shield", "off", "--steps", str(spec.total_env_steps), "--eval-every", "60",
            "--eval-episodes", "2",
            *[f"--set={k}={json.dumps(v)}" for k, v in spec.config_overrides.items()],
            "--out", str(run_dir.parent)]
    run_dir.rename(run_dir.parent / spec.run_id())
    assert main(argv) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "truncated" in err[0] and "--no-resume" in err[0], err

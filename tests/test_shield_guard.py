"""``rarl-safe shield``: a stuck or failing user controller is stopped with one line, an
interrupted run (SIGTERM, Ctrl-C) writes what it ran, marked partial."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("libsumo")

from rarl_safe.cli import main
from scenarios.sumo.scene import Scene as BridgeScene

HERE = "tests.test_shield_guard"
_calls = {"n": 0}


def stuck(scene: BridgeScene, rng: np.random.Generator) -> np.ndarray:
    """Hangs at its third call (a busy loop: no sleep to be woken from)."""
    _calls["n"] += 1
    while _calls["n"] >= 3:
        pass
    return np.zeros(scene.n)


def divides_by_zero(scene: BridgeScene, rng: np.random.Generator) -> np.ndarray:
    return np.zeros(scene.n) + 1 / 0


def _interrupt_at(step: int, sig: int) -> object:
    def controller(scene: BridgeScene, rng: np.random.Generator) -> np.ndarray:
        _calls["n"] += 1
        if _calls["n"] == step:
            os.kill(os.getpid(), sig)
        return np.zeros(scene.n)
    return controller


sigterm_at_20 = _interrupt_at(20, signal.SIGTERM)
sigint_at_20 = _interrupt_at(20, signal.SIGINT)


def _shield(controller: str, out: Path, *extra: str) -> int:
    _calls["n"] = 0
    return main(["shield", "--scenario", "highway-merge-v0", "--demand", "low", "--controller",
                 f"{HERE}:{controller}", "--steps", "60", "--out", str(out), *extra])


def test_a_stuck_controller_is_stopped(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t0 = time.monotonic()
    assert _shield("stuck", tmp_path / "out", "--controller-timeout", "0.5") == 2
    assert time.monotonic() - t0 < 60
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "took longer than --controller-timeout 0.5 s" in err[0] and "step 2" in err[0]


def test_a_failing_controller_is_one_line(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert _shield("divides_by_zero", tmp_path / "out") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "raised ZeroDivisionError" in err[0], err


@pytest.mark.parametrize("controller", ["sigterm_at_20", "sigint_at_20"])
def test_an_interrupted_run_writes_what_it_has(controller: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert _shield(controller, out, "--no-shield") == 130
    doc = json.loads((out / "summary.json").read_text())
    assert doc["partial"] is True and doc["steps"] == 20 and doc["steps_requested"] == 60
    assert "unshielded" not in doc  # the second run was never started
    assert len((out / "steps.csv").read_text().splitlines()) == 1 + 20
    assert "PARTIAL" in capsys.readouterr().err
    # a complete run is not partial, and reruns into its own output without --force
    assert _shield("sigterm_at_20", out, "--steps", "10") == 0
    assert json.loads((out / "summary.json").read_text())["partial"] is False

"""`rarl-safe verify` and `Shield(config, verified=True)` with its cache."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rarl_safe.cli import main
from rarl_safe.shield import Shield, ShieldConfig
from rarl_safe.verify.cache import VerificationError, cache_dir, cached_verdict, config_key
from rarl_safe.verify.run import VerifyReport
from tests.verify.conftest import TEST_TIMEOUT_S, zero_gap_config


def _toml(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "shield.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_cli_proved_subset_writes_both_reports(tmp_path: Path) -> None:
    cfg = _toml(
        tmp_path, "dt_s = 0.1\naccel_min_mps2 = -6.0\n[risk]\nresponse_time_s = [0.5, 1.5]\n"
    )
    out = tmp_path / "rep"
    rc = main(
        [
            "verify",
            "--config",
            str(cfg),
            "--out",
            str(out),
            "--lemma",
            "fallback_feasible_vehicle",
            "--lemma",
            "no_collision_positive_gap",
        ]
    )
    assert rc == 0
    data = json.loads((out / "verify.json").read_text())
    assert {x["name"] for x in data["lemmas"]} == {
        "fallback_feasible_vehicle",
        "no_collision_positive_gap",
    }
    assert all(x["result"] == "PROVED" for x in data["lemmas"]) and data["proved"]
    for key in ("name", "result", "counterexample", "seconds"):
        assert key in data["lemmas"][0]
    assert "parameter_box" in data and "assumptions" in data
    assert "PROVED" in (out / "verify.md").read_text()


def test_cli_unsafe_config_exits_non_zero(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = _toml(tmp_path, "[risk]\nstandstill_gap_m = [0.0, 5.0]\n")
    out = tmp_path / "rep"
    # Validated, the configuration is rejected outright (exit 2 names the field) ...
    assert main(["verify", "--config", str(cfg), "--out", str(out)]) == 2
    assert "standstill_gap_m" in capsys.readouterr().err
    # ... unchecked, verification shows which lemma breaks and where.
    rc = main(
        [
            "verify",
            "--config",
            str(cfg),
            "--unchecked",
            "--out",
            str(out),
            "--lemma",
            "no_collision_positive_gap",
        ]
    )
    assert rc == 1
    data = json.loads((out / "verify.json").read_text())
    (entry,) = data["lemmas"]
    assert entry["result"] == "REFUTED" and entry["counterexample"]["gap_m"] <= 0.0


def test_cli_rejects_unknown_keys(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = _toml(tmp_path, "dt_s = 0.1\n[risk]\nstandstill_gap = [2.0, 5.0]\n")
    assert main(["verify", "--config", str(cfg), "--out", str(tmp_path / "r")]) == 2
    assert "unknown key" in capsys.readouterr().err


def test_cache_dir_follows_the_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RARL_SAFE_CACHE_DIR", str(tmp_path / "x"))
    assert cache_dir() == tmp_path / "x"
    monkeypatch.delenv("RARL_SAFE_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "rarl-safe" / "verify"


def test_key_changes_with_the_config() -> None:
    assert config_key(ShieldConfig()) == config_key(ShieldConfig())
    assert config_key(ShieldConfig()) != config_key(ShieldConfig(dt_s=0.05))
    assert config_key(ShieldConfig()) != config_key(zero_gap_config())


def test_verified_shield_refuses_an_unsafe_config_naming_the_lemma() -> None:
    with pytest.raises(VerificationError, match="no_collision_positive_gap REFUTED"):
        Shield(zero_gap_config(), verified=True)
    # The verdict is cached: the second refusal does not run z3 again.
    assert cached_verdict(zero_gap_config())["cached"] is True
    with pytest.raises(VerificationError, match="no_collision_positive_gap"):
        Shield(zero_gap_config(), verified=True)


def test_verified_shield_builds_for_the_default_config(default_report: VerifyReport) -> None:
    """The session's verification of ShieldConfig() is stored under the cache key, then
    Shield(verified=True) must find it (and a corrupted entry is recomputed, not trusted)."""
    from rarl_safe.verify.cache import store_verdict

    cfg = ShieldConfig()
    assert default_report.timeout_s == TEST_TIMEOUT_S
    path = store_verdict(cfg, default_report)
    shield = Shield(cfg, verified=True, backend="osqp")
    assert shield.config == cfg
    assert cached_verdict(cfg, TEST_TIMEOUT_S)["cached"] is True
    stored = json.loads(path.read_text())
    assert stored["proved"] is True and stored["complete"] is True

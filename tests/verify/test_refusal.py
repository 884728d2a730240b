"""`rarl-safe verify` never exits 0 for a configuration outside what it proves (issue 19)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rarl_safe.cli import main
from rarl_safe.shield import Shield
from rarl_safe.verify.cache import VerificationError
from rarl_safe.verify.unchecked import unchecked_config


def _toml(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "shield.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("check_tol_mps2 = 10.0\n", "check_tol_mps2"),
        ("conflict_other_accel_mps2 = -5.0\n", "conflict_other_accel_mps2"),
        ("lane_change_duration_s = 0.0\n", "lane_change_duration_s"),
        ("accel_min_mps2 = -60.0\n", "accel_min_mps2"),
        ("[risk]\nconflict_margin_s = [0.0, 0.0]\n", "conflict_margin_s"),
    ],
)
def test_outside_the_declared_ranges_never_exits_zero(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, field: str
) -> None:
    cfg = _toml(tmp_path, text)
    out = tmp_path / "rep"
    # Validated: rejected as bad input, naming the field and its range.
    assert main(["verify", "--config", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert field in err and "accepted range" in err
    # Built --unchecked, the lemmas run but the configuration is refused: exit 1.
    lemma = ["--lemma", "rows_well_posed"]
    rc = main(["verify", "--config", str(cfg), "--unchecked", "--out", str(out), *lemma])
    assert rc == 1
    data = json.loads((out / "verify.json").read_text())
    assert data["proved"] is False and any(field in text for text in data["refused"])
    assert "REFUSED" in capsys.readouterr().out
    assert "outside their declared ranges" in (out / "verify.md").read_text()


@pytest.mark.parametrize(
    "text",
    [
        'dt_s = "0.1"\n',
        "allow_speedup = 1\n",
        "sweep_limit = 64.5\n",
        "[risk]\nshape = true\n",
        '[risk]\nstandstill_gap_m = ["2", 5.0]\n',
    ],
)
def test_wrong_types_exit_two_even_unchecked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str
) -> None:
    cfg = _toml(tmp_path, text)
    for extra in ([], ["--unchecked"]):
        rc = main(["verify", "--config", str(cfg), "--out", str(tmp_path / "r"), *extra])
        assert rc == 2
        assert "must be" in capsys.readouterr().err


def test_verified_shield_names_the_field_outside_its_range() -> None:
    with pytest.raises(VerificationError, match=r"outside its declared range: .*check_tol_mps2"):
        Shield(unchecked_config(check_tol_mps2=10.0), verified=True)

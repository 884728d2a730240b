"""The rarl-safe command line."""

from __future__ import annotations

import pytest

from rarl_safe.cli import build_parser, main


def test_shield_demo_runs_and_reports(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["shield-demo", "--steps", "200", "--vehicles", "4"]) == 0
    out = capsys.readouterr().out
    assert "no collision" in out
    assert "barrier" in out  # at least one intervention explained


@pytest.mark.parametrize(
    "argv",
    [["--help"], ["shield-demo", "--help"], ["scenarios", "--help"], ["risk-eval", "--help"]],
)
def test_help_everywhere(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 0
    assert "usage: rarl-safe" in capsys.readouterr().out


def test_every_subcommand_has_help() -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, sub_parser in sub.choices.items():  # type: ignore[union-attr]
        assert sub_parser.description, f"subcommand {name} needs a description"


def test_scenarios_lists_ids_and_demand(capsys: pytest.CaptureFixture[str]) -> None:
    from scenarios import list_scenarios

    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for scenario_id in list_scenarios():
        assert scenario_id in out
    assert "medium [veh/h]" in out

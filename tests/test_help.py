"""``rarl-safe COMMAND --help``: one style for every subcommand (defaults as "(default: X)",
none on required options, every option explained, no stray "%%")."""

from __future__ import annotations

import argparse
import re

import pytest

from rarl_safe.cli import build_parser, main


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


SUBCOMMANDS = sorted(_subparsers())


def test_every_subcommand_is_covered() -> None:
    assert {"shield", "replay", "render", "report", "train", "risk-eval", "verify"} <= set(
        SUBCOMMANDS)


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_help_style(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    sub = _subparsers()[name]
    with pytest.raises(SystemExit) as exit_info:
        main([name, "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert "%%" not in text, f"{name}: a literal %% in --help"
    assert "(default: None)" not in text, f"{name}: (default: None) in --help"
    assert not re.search(r"\(default [^:]", text.replace("\n", " ")), \
        f"{name}: a default not written as '(default: X)'"
    for action in sub._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        label = "/".join(action.option_strings) or action.dest
        assert action.help, f"{name} {label}: no help text"
        meaningful = (action.option_strings and not action.required
                      and action.default not in (None, False, []))
        if meaningful:
            formatted = sub._get_formatter()._get_help_string(action) or ""
            assert "default" in formatted, f"{name} {label}: default {action.default!r} not shown"

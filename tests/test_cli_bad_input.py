"""Every subcommand of ``rarl-safe`` (as ``--help`` lists them) given bad arguments: exit
status 2, one line on stderr that names the value, never a traceback, and nothing started.

Two kinds of cases: generic ones derived from each subcommand's parser (an unknown option; a
word where a number belongs, for every numeric option), so that a new subcommand is covered
the day it is added, and the hand-written :data:`CASES` (values each command must refuse)."""

from __future__ import annotations

import argparse
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from rarl_safe.cli import build_parser, main
from rarl_safe.commands import _arguments as types

#: Arguments a subcommand needs to get past its required ones.
REQUIRED = {
    "replay": ["{recording}"],
    "evaluate": ["{compare_dir}", "--out", "{fresh}"],
    "pretrain": ["--scenario", "toy-constrained-v0", "--out", "{fresh}"],
    "render": ["{npz}", "--out", "{gif}"],
    "report": ["{compare_dir}"],
    "shield": ["--scenario", "highway-merge-v0", "--controller", "idm"],
    "train": ["--method", "mappo", "--scenario", "toy-constrained-v0"],
}
#: subcommand -> (arguments, fragment the one-line error must contain). ``{file}`` is an
#: existing file, ``{full}`` a folder with someone else's file, ``{missing}`` a path that does
#: not exist, ``{bad_toml}`` a file that is not TOML.
CASES: dict[str, list[tuple[list[str], str]]] = {
    "shield-demo": [(["--vehicles", "0"], "'0'"), (["--steps", "-3"], "'-3'"),
                    (["--dt", "nan"], "'nan'"), (["--dt", "0"], "'0'"),
                    (["--max-lines", "-1"], "'-1'")],
    "scenarios": [(["extra"], "extra")],
    "risk-eval": [(["--duration-s", "nan"], "nan"), (["--duration-s", "-5"], "-5"),
                  (["--train-seeds", "-1"], "-1"), (["--replay-data", "{missing}"], "{missing}"),
                  (["--out", "{file}"], "is a file"), (["--out", "{full}"], "not empty")],
    "compare": [(["--seeds", "0"], "'0'"), (["--workers", "0"], "'0'"),
                (["--retries", "-1"], "'-1'"), (["--methods", "ppo"], "'ppo'"),
                (["--scenarios", "nowhere-v0"], "nowhere-v0"),
                (["--demand", "gridlock"], "gridlock"), (["--profile", "huge"], "'huge'"),
                (["--out", "{file}"], "is a file"), (["--out", "{full}"], "not empty"),
                (["--out", "{file}/below"], "a file")],
    "replay": [(["{missing}"], "{missing}"), (["{full}"], "not a file"),
               (["{recording}", "--map", "{missing}"], "{missing}"),
               (["{recording}", "--seed", "-1"], "'-1'"),
               (["{recording}", "--out", "{file}"], "is a file"),
               (["{recording}", "--out", "{full}"], "not empty"),
               (["{file}"], "{file}"),
               (["{recording}", "--units", "speed=knots"], "knots"),
               (["{recording}", "--units", "mass=kg"], "mass=kg")],
    "evaluate": [(["{missing}"], "{missing}"), (["{file}"], "not a folder"),
                 (["--episodes", "0"], "'0'"), (["--seeds", "-1"], "'-1'"),
                 (["--shield", "maybe"], "maybe"),
                 (["--out", "{file}"], "is a file"), (["--out", "{full}"], "not empty")],
    "pretrain": [(["--steps", "0"], "'0'"), (["--rounds", "-1"], "'-1'"),
                 (["--av-share", "1.5"], "'1.5'"), (["--episode-s", "nan"], "'nan'"),
                 (["--demand", "gridlock"], "gridlock"), (["--expert", "teleport"], "teleport"),
                 (["--seed", "-1"], "'-1'"),
                 (["--out", "{file}"], "is a file"), (["--out", "{full}"], "not empty")],
    "render": [(["{missing}", "--out", "{gif}"], "{missing}"),
               (["{npz}", "--out", "{file}"], ".gif or .mp4"),
               (["{npz}", "--out", "{existing_gif}"], "exists"),
               (["{npz}", "--out", "{gif}", "--fps", "0"], "'0'"),
               (["{npz}", "--out", "{gif}", "--from", "nan"], "'nan'"),
               (["{npz}", "--out", "{gif}", "--from", "5", "--to", "2"], "--to 2"),
               (["{file}", "--out", "{gif}"], "{file}")],
    "report": [(["{missing}"], "{missing}"), (["{full}"], "runs/"),
               (["{compare_dir}", "--n-boot", "0"], "'0'"),
               (["{compare_dir}", "--n-boot", "50"], "50"),
               (["{compare_dir}", "--seed", "-2"], "'-2'")],
    "shield": [(["--steps", "0"], "'0'"), (["--av-share", "1.5"], "'1.5'"),
               (["--av-share", "nan"], "'nan'"), (["--seed", "-1"], "'-1'"),
               (["--controller", "teleport"], "teleport"),
               (["--controller", "no_such_module:fn"], "no_such_module"),
               (["--controller-timeout", "0"], "'0'"), (["--controller-timeout", "inf"], "inf"),
               (["--scenario", "nowhere-v0"], "nowhere-v0"), (["--demand", "gridlock"], "gridlock"),
               (["--out", "{file}"], "is a file"), (["--out", "{full}"], "not empty")],
    "train": [(["--method", "ppo"], "'ppo'"), (["--init", "{full}"], "demos.npz"),
              (["--steps", "0"], "'0'"),
              (["--episode-s", "nan"], "'nan'"), (["--av-share", "2"], "'2'"),
              (["--eval-every", "-1"], "'-1'"), (["--workers", "0"], "'0'"),
              (["--set", "rollout_steps"], "rollout_steps"),
              (["--set", "lr_actor=NaN"], "lr_actor"), (["--set", "lr_actor=0"], "lr_actor"),
              (["--set", "no_such_key=1"], "no_such_key"),
              (["--out", "{file}"], "a file")],
    "verify": [(["--config", "{missing}"], "{missing}"), (["--config", "{full}"], "not a file"),
               (["--config", "{bad_toml}"], "not valid TOML"),
               (["--timeout", "0"], "'0'"), (["--timeout", "nan"], "'nan'"),
               (["--out", "{file}"], "is a file")],
}
_NUMERIC = (int, float, types.positive_int, types.non_negative_int, types.finite_float,
            types.positive_float, types.share)


def subcommands() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    choices: dict[str, argparse.ArgumentParser] = sub.choices  # type: ignore[assignment]
    return choices


def generic_cases() -> Iterator[tuple[str, list[str], str]]:
    for name, parser in subcommands().items():
        yield name, ["--no-such-option"], "--no-such-option"
        for action in parser._actions:
            if action.option_strings and action.type in _NUMERIC:
                yield name, [action.option_strings[-1], "many"], "'many'"


@pytest.fixture(autouse=True)
def _in_a_scratch_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Default --out folders (replay_out, runs, ...) of commands that fail must not appear."""
    monkeypatch.chdir(tmp_path)


@pytest.fixture
def paths(tmp_path: Path) -> dict[str, str]:
    file = tmp_path / "a_file.txt"
    file.write_text("not a folder\n")
    full = tmp_path / "someone_elses"
    full.mkdir()
    (full / "thesis.tex").write_text("precious\n")
    bad_toml = tmp_path / "bad.toml"
    bad_toml.write_text("dt_s = = 0.1\n")
    compare_dir = tmp_path / "compare"
    (compare_dir / "runs").mkdir(parents=True)
    from scenarios.replay import shipped_data

    recording = next(p for p in sorted(shipped_data().rglob("*.xml")))
    npz = tmp_path / "recording.npz"
    npz.write_bytes(b"not a zip archive")  # render must refuse it in one line
    existing_gif = tmp_path / "old.gif"
    existing_gif.write_bytes(b"GIF89a")
    return {"file": str(file), "full": str(full), "missing": str(tmp_path / "missing"),
            "npz": str(npz), "gif": str(tmp_path / "clip.gif"),
            "fresh": str(tmp_path / "fresh_out"),
            "existing_gif": str(existing_gif),
            "bad_toml": str(bad_toml), "compare_dir": str(compare_dir),
            "recording": str(recording)}


def _alarm(_signum: int, _frame: Any) -> None:
    raise TimeoutError("the bad value was accepted: the command started working")


def run_bad(command: str, argv: list[str], fragment: str, paths: dict[str, str],
            capsys: pytest.CaptureFixture[str]) -> None:
    fill = [a.format(**paths) for a in argv]
    required = [a.format(**paths) for a in REQUIRED.get(command, [])]
    # the case's own positional replaces the required one
    if fill and not fill[0].startswith("--") and required and not required[0].startswith("--"):
        required = required[1:]
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(60)
    try:
        try:
            code = main([command, *required, *fill])
        except SystemExit as exit_info:  # argparse's own exit
            code = int(exit_info.code or 0)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    captured = capsys.readouterr()
    lines = [ln for ln in captured.err.splitlines() if ln.strip()]
    assert code == 2, f"{command} {fill}: exit {code}, stderr {captured.err!r}"
    assert "Traceback" not in captured.err
    assert len(lines) == 1, f"{command} {fill}: {len(lines)} lines: {captured.err!r}"
    assert fragment.format(**paths) in lines[0], lines[0]
    assert lines[0].startswith(f"rarl-safe {command}: error: "), lines[0]


def test_every_subcommand_has_cases() -> None:
    assert set(subcommands()) <= set(CASES), (
        f"subcommands without bad-input cases: {sorted(set(subcommands()) - set(CASES))}")


@pytest.mark.parametrize(("command", "argv", "fragment"),
                         [(c, a, f) for c, cases in CASES.items() for a, f in cases])
def test_bad_input_is_one_line(command: str, argv: list[str], fragment: str,
                               paths: dict[str, str],
                               capsys: pytest.CaptureFixture[str]) -> None:
    run_bad(command, argv, fragment, paths, capsys)


@pytest.mark.parametrize(("command", "argv", "fragment"), list(generic_cases()))
def test_generic_bad_input_is_one_line(command: str, argv: list[str], fragment: str,
                                       paths: dict[str, str],
                                       capsys: pytest.CaptureFixture[str]) -> None:
    run_bad(command, argv, fragment, paths, capsys)


def test_a_foreign_out_folder_is_kept(paths: dict[str, str]) -> None:
    before = sorted(p.name for p in Path(paths["full"]).iterdir())
    assert main(["replay", paths["recording"], "--out", paths["full"]]) == 2
    assert sorted(p.name for p in Path(paths["full"]).iterdir()) == before


def test_failing_commands_leave_no_output_folder(paths: dict[str, str], tmp_path: Path) -> None:
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["replay", paths["file"]]) == 2  # default --out replay_out
    assert main(["train", "--method", "mappo", "--scenario", "toy-constrained-v0", "--set",
                 "lr_actor=0"]) == 2  # default --out runs
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_own_output_is_reused_and_force_writes_beside_foreign_files(
        paths: dict[str, str], tmp_path: Path) -> None:
    out = tmp_path / "replayed"
    assert main(["replay", paths["recording"], "--out", str(out)]) == 0
    assert main(["replay", paths["recording"], "--out", str(out)]) == 0  # its own output
    # replay's output is not verify's
    assert main(["verify", "--lemma", "fallback_feasible_vehicle", "--out", str(out)]) == 2
    full = Path(paths["full"])
    assert main(["replay", paths["recording"], "--out", str(full), "--force"]) == 0
    assert (full / "thesis.tex").read_text() == "precious\n" and (full / "replay.json").exists()
    assert main(["replay", paths["recording"], "--out", str(full)]) == 2  # still not its own


def test_an_unwritable_out_is_one_line(paths: dict[str, str], tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    import os

    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert main(["replay", paths["recording"], "--out", str(locked / "out")]) == 2
    finally:
        locked.chmod(0o700)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot be written" in err[0], err

"""Every field of ShieldConfig and RiskSchedule has a declared range, and it is sound.

Walks ``dataclasses.fields`` (so a field added later without an entry in
``rarl_safe/shield/ranges.py`` fails here), then for every entry: the values at both ends of
the range are accepted and pass closed-loop checks of what the lemmas promise, values just
outside are rejected naming the field and the range, wrong types are rejected, and
``rarl-safe verify`` refuses a configuration built outside the range. The slow test proves
every lemma at every edge.
"""

from __future__ import annotations

import dataclasses
import re
import typing
from pathlib import Path
from typing import Any

import pytest

from rarl_safe.shield import ShieldConfig
from rarl_safe.shield.config import RiskSchedule, SensingBounds
from rarl_safe.shield.ranges import FIELD_RANGES, FieldRange, entries, ranges_markdown
from rarl_safe.verify.run import verify_config
from rarl_safe.verify.unchecked import unchecked_config, unchecked_risk_schedule
from tests.shield.edge_checks import (
    conflict_closed_loop,
    edge_value,
    follow_closed_loop,
    lane_change_manoeuvre,
    outside_value,
    with_field,
)

DATACLASSES = (ShieldConfig, RiskSchedule, SensingBounds)
NUMERIC = [e for e in FIELD_RANGES if e.is_numeric]
EDGES = [(e, side) for e in NUMERIC for side in ("low", "high")]
#: A bool's two values are its edges.
SWITCHES = [(e, value) for e in FIELD_RANGES if e.kind == "bool" for value in (False, True)]
ROOT = Path(__file__).resolve().parents[2]


def _id(param: Any) -> str:
    if isinstance(param, FieldRange):
        return f"{param.owner}.{param.name}"
    return str(param)


def test_every_field_has_a_declared_range() -> None:
    missing = [
        f"{cls.__name__}.{f.name}"
        for cls in DATACLASSES
        for f in dataclasses.fields(cls)
        if f.name not in entries(cls.__name__)
    ]
    assert not missing, (
        f"{', '.join(missing)}: no entry in FIELD_RANGES (rarl_safe/shield/ranges.py). Declare "
        "each field's accepted range, unit and why the proofs of `rarl-safe verify` hold "
        "there (or make it a variable of the lemmas), and give it an edge check here."
    )


def test_every_entry_names_a_field_of_the_right_type() -> None:
    expected = {
        "float": float,
        "int": int,
        "bool": bool,
        "optional_float": float | None,
        "pair": tuple[float, float],
        "schedule": RiskSchedule,
        "sensing": SensingBounds,
    }
    for entry in FIELD_RANGES:
        cls = {c.__name__: c for c in DATACLASSES}[entry.owner]
        hints = typing.get_type_hints(cls)
        assert entry.name in hints, f"{entry.owner}.{entry.name} is not a field"
        assert hints[entry.name] == expected[entry.kind], f"{entry.owner}.{entry.name}"
        assert entry.reason and entry.proof in ("lemma constant", "assumption", "solver path")


def test_defaults_lie_inside_the_ranges() -> None:
    ShieldConfig()  # validates every entry, the dependent ones included
    for entry in NUMERIC:
        holder: Any = {"ShieldConfig": ShieldConfig, "RiskSchedule": RiskSchedule,
                       "SensingBounds": SensingBounds}[entry.owner]()
        assert getattr(holder, entry.name) is not None or entry.kind == "optional_float"


@pytest.mark.parametrize(("entry", "side"), EDGES, ids=_id)
def test_edge_is_accepted_and_just_outside_is_rejected(entry: FieldRange, side: str) -> None:
    cfg = with_field(entry, edge_value(entry, side))
    holder = {"ShieldConfig": cfg, "RiskSchedule": cfg.risk,
              "SensingBounds": cfg.sensing}[entry.owner]
    assert getattr(holder, entry.name) == edge_value(entry, side, cfg)
    bad = outside_value(entry, side)
    label = re.escape(f"{entry.owner}.{entry.name}")
    edge = edge_value(entry, side)
    edge_scalar = edge[0] if isinstance(edge, tuple) else edge
    if side == "low" and entry.at_least is not None and edge_scalar != entry.low:
        text = re.escape(f"below {entry.at_least}")  # the bound set by another field
    else:
        text = re.escape(entry.interval_text())
    with pytest.raises(ValueError, match=f"{label} = .*{text}"):
        with_field(entry, bad)


@pytest.mark.parametrize(("entry", "side"), EDGES, ids=_id)
def test_verify_refuses_a_configuration_just_outside(entry: FieldRange, side: str) -> None:
    bad = outside_value(entry, side)
    if entry.owner == "ShieldConfig":
        cfg = unchecked_config(**{entry.name: bad})
    elif entry.owner == "SensingBounds":
        cfg = unchecked_config(sensing={entry.name: bad})
    else:
        cfg = unchecked_config(risk=unchecked_risk_schedule(**{entry.name: bad}))
    try:
        report = verify_config(cfg, only=("rows_well_posed",))
    except ValueError as err:  # the symbolic model refuses it outright: exit 2, also fine
        assert "cannot verify" in str(err)
        return
    assert not report.proved
    assert any(f"{entry.owner}.{entry.name}" in text for text in report.refused)


@pytest.mark.parametrize(("entry", "side"), EDGES, ids=_id)
def test_closed_loop_at_the_edge(entry: FieldRange, side: str) -> None:
    cfg = with_field(entry, edge_value(entry, side))
    # A solver-path field acts on the QP: run the loops through it too.
    configs = [cfg]
    if entry.proof == "solver path":
        configs.append(dataclasses.replace(cfg, closed_form=False))
    for each in configs:
        for risk in (0.0, 1.0):
            for leader in ("obstacle", "human", "chain"):
                follow_closed_loop(each, risk, leader)
    if entry.name in ("conflict_other_accel_mps2", "conflict_margin_s", "accel_max_mps2"):
        orders = {tuple(conflict_closed_loop(cfg, m)) for m in (20.0, 60.0, 120.0, 200.0)}
        assert (1, 0) in orders, "the human with priority never went first"
    if entry.name in ("lane_change_duration_s", "comfort_brake_mps2", "dt_s"):
        assert lane_change_manoeuvre(cfg) > 0


@pytest.mark.parametrize(("entry", "value"), SWITCHES, ids=_id)
def test_closed_loop_with_each_switch(entry: FieldRange, value: bool) -> None:
    cfg = with_field(entry, value)
    for risk in (0.0, 1.0):
        for leader in ("obstacle", "human", "chain"):
            follow_closed_loop(cfg, risk, leader)


def test_every_entry_gets_an_edge_check() -> None:
    checked = {e.name for e, _ in EDGES} | {e.name for e, _ in SWITCHES}
    for entry in FIELD_RANGES:
        assert entry.name in checked or entry.kind in ("schedule", "sensing"), (
            f"{entry.owner}.{entry.name} (kind {entry.kind!r}) gets no edge check here"
        )


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("dt_s", "0.1"),
        ("dt_s", True),
        ("allow_speedup", 1),
        ("closed_form", "false"),
        ("sweep_limit", 64.0),
        ("sweep_limit", False),
        ("leader_brake_mps2", "9"),
        ("check_tol_mps2", [1e-7]),
    ],
)
def test_wrong_types_are_rejected_never_coerced(field: str, value: Any) -> None:
    with pytest.raises(TypeError, match=rf"ShieldConfig\.{field} must be"):
        ShieldConfig(**{field: value})
    with pytest.raises(ValueError, match=rf"ShieldConfig\.{field} must be"):
        ShieldConfig.from_dict({field: value})


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("standstill_gap_m", ("2", 5.0)),
        ("standstill_gap_m", (2.0,)),
        ("decay_rate", 0.25),
        ("shape", True),
        ("response_time_s", (True, 1.0)),
    ],
)
def test_wrong_schedule_types_are_rejected(field: str, value: Any) -> None:
    with pytest.raises(TypeError, match=rf"RiskSchedule\.{field}"):
        RiskSchedule(**{field: value})
    toml_value = list(value) if isinstance(value, tuple) else value
    with pytest.raises(ValueError, match=rf"ShieldConfig\.risk\.{field}"):
        ShieldConfig.from_dict({"risk": {field: toml_value}})


def test_docs_show_the_declared_table() -> None:
    doc = (ROOT / "docs" / "shield.md").read_text(encoding="utf-8")
    assert ranges_markdown() in doc, (
        "docs/shield.md's ranges table differs from rarl_safe/shield/ranges.py: paste "
        "`python -c 'from rarl_safe.shield.ranges import ranges_markdown as m; print(m())'`"
    )


@pytest.mark.slow
@pytest.mark.parametrize(("entry", "side"), EDGES, ids=_id)
def test_every_lemma_is_proved_at_the_edge(entry: FieldRange, side: str) -> None:
    report = verify_config(with_field(entry, edge_value(entry, side)))
    assert report.proved, [(r.name, r.result, r.reason) for r in report.failing()]


@pytest.mark.slow
@pytest.mark.parametrize(("entry", "value"), SWITCHES, ids=_id)
def test_every_lemma_is_proved_with_each_switch(entry: FieldRange, value: bool) -> None:
    report = verify_config(with_field(entry, value))
    if entry.name == "compensate" and not value:  # the unsound shield kept for comparison
        assert not report.proved
        assert {r.name for r in report.failing()} >= {"delay_invariance"}
        return
    assert report.proved, [(r.name, r.result, r.reason) for r in report.failing()]

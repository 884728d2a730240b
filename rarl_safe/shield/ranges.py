"""The accepted range of every ``ShieldConfig`` and ``RiskSchedule`` field, declared once.

Each entry of :data:`FIELD_RANGES` says what a field accepts (type, interval, unit, and for
risk-scheduled pairs the direction in risk) and why the guarantee of ``rarl-safe verify``
holds there. A field is one of:

- a **constant of the lemmas** (``proof="lemma constant"``): z3 proves the lemmas for the
  configuration's own value, so the range only bounds what a car can physically have;
- an **assumption** the lemmas rely on but do not model (``"assumption"``: the other vehicle
  at a conflict zone, the manoeuvre duration): the range keeps the assumption true of real
  traffic, and docs/verify.md lists it;
- **solver-path** (``"solver path"``): it changes how an answer is found, never which
  answers are accepted (every accepted answer satisfies the rows the lemmas quantify over,
  up to the check tolerance, itself bounded to rounding size).

``ShieldConfig`` and ``RiskSchedule`` validate themselves against this table; ``rarl-safe
verify`` refuses a configuration outside it (even one built ``--unchecked``); and
``tests/shield/test_config_ranges.py`` walks every dataclass field, failing for a field the
table does not declare. docs/shield.md renders the table (:func:`ranges_markdown`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rarl_safe._config import ConfigTypeError, type_problem

#: Quantities of a ShieldConfig a range may depend on (name -> value).
DERIVED: dict[str, Callable[[Any], float]] = {
    "-accel_min_mps2": lambda cfg: -float(cfg.accel_min_mps2),
    "dt_s / 2": lambda cfg: 0.5 * float(cfg.dt_s),
    "accel_max_mps2": lambda cfg: float(cfg.accel_max_mps2),
    "check_tol_mps2": lambda cfg: float(cfg.check_tol_mps2),
}


@dataclass(frozen=True)
class FieldRange:
    """One field's accepted values and the reason the guarantee holds there."""

    owner: str
    """The dataclass: ``"ShieldConfig"``, ``"RiskSchedule"`` or ``"SensingBounds"``."""
    name: str
    """The field's name."""
    kind: str
    """``"float"``, ``"int"``, ``"bool"``, ``"pair"`` (two floats, at risk 0 and 1),
    ``"optional_float"`` (None or a float), ``"schedule"`` (a nested RiskSchedule) or
    ``"sensing"`` (a nested SensingBounds)."""
    unit: str
    """Unit of the values ("" where there is none)."""
    proof: str
    """"lemma constant", "assumption" or "solver path" (module docstring)."""
    reason: str
    """Why the range is what it is, in one or two sentences."""
    low: float | None = None
    """Smallest accepted value (None: no lower bound, or not numeric)."""
    high: float | None = None
    """Largest accepted value."""
    at_least: str | None = None
    """A :data:`DERIVED` quantity of the ShieldConfig the value may not be below (for a pair:
    its low-risk value)."""
    order: str | None = None
    """For pairs: ``"rising"`` (risk-1 value >= risk-0 value) or ``"falling"``."""

    @property
    def is_numeric(self) -> bool:
        """Whether the entry has an interval to check."""
        return self.kind in ("float", "int", "pair", "optional_float")

    def interval_text(self) -> str:
        """The accepted values as the error messages and the docs print them, unit included."""
        if not self.is_numeric:
            return {"bool": "true or false", "schedule": "a valid RiskSchedule"}.get(
                self.kind, "a valid SensingBounds")
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "+inf" if self.high is None else f"{self.high:g}"
        text = f"[{lo}, {hi}]"
        text += f" {self.unit}" if self.unit else ""
        if self.kind == "pair":
            text = f"two values in {text}"
        if self.at_least:
            text += f", and >= {self.at_least}"
        if self.kind == "optional_float":
            text = f"None or {text}"
        return text


_CONST = "lemma constant"
_SHIELD, _SCHED, _SENSE = "ShieldConfig", "RiskSchedule", "SensingBounds"
#: The nested dataclasses of a ShieldConfig: field name -> owner of their entries.
NESTED: dict[str, str] = {"risk": _SCHED, "sensing": _SENSE}
_SENSING_REASON = (
    "the delay lemmas (verify/lemmas_delay.py) take the bound as a constant and are proved "
    "for the configuration's value; beyond the limit the compensator's worst case leaves no "
    "usable gap (docs/shield_delay.md)."
)

#: The declared table: every field of ShieldConfig and RiskSchedule, in field order.
FIELD_RANGES: tuple[FieldRange, ...] = (
    FieldRange(_SHIELD, "dt_s", "float", "s", _CONST,
       "Control step of vehicle controllers and simulators (SUMO, highway-env, 25 Hz replays).",
       low=0.01, high=1.0),
    FieldRange(_SHIELD, "accel_min_mps2", "float", "m/s^2", _CONST,
       "Maximum braking of a car: about 1.2 g on racing tyres, at least 2 m/s^2 for any road "
       "vehicle.", low=-12.0, high=-2.0),
    FieldRange(_SHIELD, "accel_max_mps2", "float", "m/s^2", _CONST,
       "Largest acceleration a road vehicle reaches: from 0.5 m/s^2 (a loaded truck; at 0 z3 "
       "could not decide lane_change_comfort in 30 s) to about 1 g for the fastest cars.",
       low=0.5, high=10.0),
    FieldRange(_SHIELD, "speed_max_mps", "float", "m/s", _CONST,
       "Speed limit of controlled vehicles, up to 252 km/h.", low=1.0, high=70.0),
    FieldRange(_SHIELD, "leader_brake_mps2", "optional_float", "m/s^2", _CONST,
       "Worst-case braking of a human leader: never gentler than the follower's own "
       "(the fallback proof needs B_L >= B_F), at most what tyres allow.",
       low=2.0, high=15.0, at_least="-accel_min_mps2"),
    FieldRange(_SHIELD, "allow_speedup", "bool", "", "solver path",
       "Both values: the lemmas quantify over every command in [a_lo, a_hi] that satisfies the "
       "rows, raised or not."),
    FieldRange(_SHIELD, "closed_form", "bool", "", "solver path",
       "Both values: closed form and QP answers are checked against the same rows."),
    FieldRange(_SHIELD, "sweep_limit", "int", "", "solver path",
       "Only decides when the QP takes over from the sweep; every answer is checked.",
       low=1, high=10_000),
    FieldRange(_SHIELD, "qp_margin_mps2", "float", "m/s^2", "solver path",
       "Tightens the QP's rows (never past the fallback), so any value keeps the answers inside "
       "the proved rows; above 1e-3 it is no longer a solver tolerance but a distortion.",
       low=0.0, high=1e-3),
    FieldRange(_SHIELD, "check_tol_mps2", "float", "m/s^2", "solver path",
       "Rounding left after the shield lowered the followers of every row with a positive miss "
       "to the row's bound: an accepted answer misses a proved row by at most this. Bounded to "
       "rounding size (a loose tolerance let unsafe proposals through as 'unchanged').",
       low=0.0, high=1e-6),
    FieldRange(_SHIELD, "repair_tol_mps2", "float", "m/s^2", "solver path",
       "Largest solver miss that is repaired (followers lowered to the exact bound) instead of "
       "falling back; at least the check tolerance so that no miss between the two is accepted.",
       low=0.0, high=1e-2, at_least="check_tol_mps2"),
    FieldRange(_SHIELD, "conflict_other_accel_mps2", "float", "m/s^2", "assumption",
       "Acceleration of the other vehicle towards a conflict zone when its earliest arrival is "
       "computed: at least what a controlled vehicle can do (accel_max_mps2) and a brisk human "
       "start (1 m/s^2); the proofs cover the yielding vehicle, the order relies on this bound.",
       low=1.0, high=10.0, at_least="accel_max_mps2"),
    FieldRange(_SHIELD, "lane_change_duration_s", "float", "s", "assumption",
       "Lane changes take 1 to 10 s in naturalistic data; admission checks the barriers over "
       "this time (the lemmas need them at its start), shorter leaves the manoeuvre unchecked.",
       low=1.0, high=10.0),
    FieldRange(_SHIELD, "risk", "schedule", "", _CONST,
       "A RiskSchedule, each field validated by its own entries below."),
    FieldRange(_SCHED, "standstill_gap_m", "pair", "m", _CONST,
       "Gap kept at standstill: positive (the no-collision lemmas need d0 > 0), at most 20 m.",
       low=0.5, high=20.0, order="rising"),
    FieldRange(_SCHED, "response_time_s", "pair", "s", _CONST,
       "Response time: at least dt/2 (the fallback proof of a follower stopping within a "
       "step needs tau >= dt/2), at most 5 s.",
       low=0.0, high=5.0, at_least="dt_s / 2", order="rising"),
    FieldRange(_SCHED, "decay_rate", "pair", "", _CONST,
       "Discrete barrier decay per step, in (0, 1]: the invariance lemmas need 1 - gamma in "
       "[0, 1); below 0.001 the barrier practically never approaches its boundary.",
       low=0.001, high=1.0, order="falling"),
    FieldRange(_SCHED, "comfort_brake_mps2", "pair", "m/s^2", _CONST,
       "Comfortable braking of a human follower: 0.5 to 6 m/s^2 (above that is emergency "
       "braking, not comfort).", low=0.5, high=6.0, order="falling"),
    FieldRange(_SCHED, "conflict_margin_s", "pair", "s", "assumption",
       "Time a vehicle must clear a conflict zone ahead of the other's earliest arrival: "
       "post-encroachment times under about 1 s count as conflicts, so at least 0.5 s, at "
       "most 10 s.", low=0.5, high=10.0, order="rising"),
    FieldRange(_SCHED, "shape", "float", "", _CONST,
       "Exponent of the interpolation: the proofs quantify over w = r**shape in [0, 1], a "
       "bijection for any shape > 0; 0.2 to 5 bounds how abruptly margins rise.",
       low=0.2, high=5.0),
    FieldRange(_SHIELD, "sensing", "sensing", "", _CONST,
       "The delay and error bounds of what the shield reads (a SensingBounds, each field "
       "declared below); the delay lemmas are proved for its values.")
    ,
    FieldRange(_SENSE, "max_delay_s", "float", "s", _CONST,
       "Age of a controlled vehicle's V2V state: non-negative, " + _SENSING_REASON,
       low=0.0, high=2.0),
    FieldRange(_SENSE, "human_max_delay_s", "float", "s", _CONST,
       "Age of a human leader's or an obstacle's radar reading: non-negative, "
       + _SENSING_REASON, low=0.0, high=2.0),
    FieldRange(_SENSE, "gap_error_m", "float", "m", _CONST,
       "Error of a measured gap: non-negative, " + _SENSING_REASON, low=0.0, high=5.0),
    FieldRange(_SENSE, "speed_error_mps", "float", "m/s", _CONST,
       "Error of a measured speed: non-negative, " + _SENSING_REASON, low=0.0, high=5.0),
    FieldRange(_SENSE, "compensate", "bool", "", _CONST,
       "Whether the shield accounts for the bounds; `false` is the unsound shield that "
       "`rarl-safe verify` refutes (a counterexample, exit 1) and `Shield(verified=True)` "
       "refuses, kept to show that the bounds matter."),
)


def entries(owner: str) -> dict[str, FieldRange]:
    """The table's entries of one dataclass, by field name."""
    return {e.name: e for e in FIELD_RANGES if e.owner == owner}


def _values(entry: FieldRange, value: Any) -> list[float]:
    if entry.kind == "pair":
        return [float(x) for x in value]
    return [] if value is None else [float(value)]


def _interval_problem(entry: FieldRange, value: Any, floor: float | None) -> str | None:
    label = f"{entry.owner}.{entry.name}"
    nums = _values(entry, value)
    unit = f" {entry.unit}" if entry.unit else ""
    for x in nums:
        low_ok = entry.low is None or x >= entry.low
        high_ok = entry.high is None or x <= entry.high
        if not (math.isfinite(x) and low_ok and high_ok):
            return (
                f"{label} = {value!r} is outside its accepted range {entry.interval_text()}: "
                f"{entry.reason}"
            )
    if floor is not None and nums and nums[0] < floor:
        return (
            f"{label} = {value!r} is below {entry.at_least} = {floor:g}{unit} (accepted: "
            f"{entry.interval_text()}): {entry.reason}"
        )
    if entry.kind == "pair" and entry.order is not None:
        lo, hi = nums
        if (entry.order == "rising" and hi < lo) or (entry.order == "falling" and hi > lo):
            word = "at least" if entry.order == "rising" else "at most"
            return (
                f"{label} = {value!r}: the value at risk 1 must be {word} the value at risk 0 "
                f"(margins grow with risk)"
            )
    return None


def _type_problem(entry: FieldRange, value: Any) -> str | None:
    label = f"{entry.owner}.{entry.name}"
    hint: Any = {
        "float": float,
        "int": int,
        "bool": bool,
        "optional_float": float | None,
        "pair": tuple[float, float],
    }.get(entry.kind)
    if hint is None:  # the nested schedule is checked through its own entries
        return None
    problem = type_problem(hint, value)
    return None if problem is None else f"{label} {problem}"


def problems(obj: Any, *, types_only: bool = False) -> list[str]:
    """Every way ``obj`` (a ShieldConfig or RiskSchedule, validated or not) leaves the table.

    Wrong types only, if there are any (their messages start with the field's name); else
    every value outside its range, for a ShieldConfig with its nested schedule and the ranges
    that depend on other fields. Never raises, so ``rarl-safe verify`` can list what an
    ``--unchecked`` configuration breaks.
    """
    wrong = _type_problems(obj)
    if wrong or types_only:
        return wrong
    return _range_problems(obj)


def _type_problems(obj: Any) -> list[str]:
    out = []
    for name, entry in entries(type(obj).__name__).items():
        problem = _type_problem(entry, getattr(obj, name, None))
        if problem:
            out.append(problem)
    if type(obj).__name__ == _SHIELD:
        for name, owner in NESTED.items():
            nested = getattr(obj, name, None)
            if type(nested).__name__ == owner:
                out += _type_problems(nested)
            else:
                out.append(f"ShieldConfig.{name} must be a {owner}, got {nested!r}")
    return out


def _range_problems(obj: Any) -> list[str]:
    out = []
    for name, entry in entries(type(obj).__name__).items():
        if entry.is_numeric:
            problem = _interval_problem(entry, getattr(obj, name), None)
            if problem:
                out.append(problem)
    if type(obj).__name__ == _SHIELD:
        for name in NESTED:
            out += _range_problems(getattr(obj, name))
        if not out:  # the dependent bounds read other fields, which must be sound first
            out += _dependent_problems(obj)
    return out


def _dependent_problems(cfg: Any) -> list[str]:
    out = []
    for entry in FIELD_RANGES:
        if entry.at_least is None:
            continue
        holder = cfg if entry.owner == _SHIELD else getattr(
            cfg, next(n for n, o in NESTED.items() if o == entry.owner))
        value = getattr(holder, entry.name)
        if value is None:
            continue
        problem = _interval_problem(entry, value, DERIVED[entry.at_least](cfg))
        if problem:
            out.append(problem)
    return out


def validate(obj: Any) -> None:
    """Raise for the first problem of ``obj`` (ConfigTypeError for a wrong type)."""
    type_errors = problems(obj, types_only=True)
    if type_errors:
        raise ConfigTypeError(type_errors[0])
    found = problems(obj)
    if found:
        raise ValueError(found[0])


def ranges_markdown() -> str:
    """The table as docs/shield.md shows it (a test keeps the two equal)."""
    lines = [
        "| field | accepted | kind | why |",
        "| --- | --- | --- | --- |",
    ]
    for e in FIELD_RANGES:
        extra = {"rising": " (risk 1 >= risk 0)", "falling": " (risk 1 <= risk 0)"}.get(
            e.order or "", ""
        )
        field_name = f"`{e.owner}.{e.name}`"
        lines.append(f"| {field_name} | {e.interval_text()}{extra} | {e.proof} | {e.reason} |")
    return "\n".join(lines) + "\n"

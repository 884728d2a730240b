"""Run every lemma for one configuration and collect the report."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import z3

from rarl_safe._config import config_to_dict
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.ranges import problems as range_problems
from rarl_safe.verify.engine import PROVED, Lemma, LemmaResult, resolve_requirements, run_lemma
from rarl_safe.verify.lemmas import longitudinal_lemmas
from rarl_safe.verify.lemmas_delay import delay_lemmas
from rarl_safe.verify.lemmas_manoeuvre import (
    collision_lemmas,
    comfort_lemmas,
    conflict_lemmas,
    lane_change_lemmas,
)
from rarl_safe.verify.symbolic import SymbolicShield

#: Default z3 time per lemma [s]. The default configuration needs well under a second for
#: most lemmas; the budget is what a slow or loaded machine may need.
DEFAULT_TIMEOUT_S = 30.0

_FIRST = ("rows_well_posed", "no_collision_positive_gap", "no_collision_stop", "leader_worst_case")

ASSUMPTIONS = (
    "Dynamics: each command is held for one step dt; a vehicle travels v dt + a dt^2/2 and ends "
    "at v + a dt, stopping at zero speed inside the step if it gets there (barrier.step_exact).",
    "Controlled follower: speed in [0, speed_max_mps]; its command is one the shield may return: "
    "inside the actuation interval [a_lo, a_hi] and satisfying its relation's rows exactly.",
    "Human leader: any speed >= 0 and any acceleration >= -B_L (leader_brake), held for the "
    "step; it never reverses. A controlled leader: speed in [0, speed_max_mps], command in its "
    "own actuation interval satisfying the joint rows.",
    "Stationary obstacle (stop line, red light, conflict entry): speed 0, never moves.",
    "Risk: any value in [0, 1], the same in the current and the next step (a risk increase "
    "can leave the safe set; the shield then recovers, which these lemmas do not cover).",
    "Numbers: every configuration float is taken at its shortest decimal value as an exact "
    "rational; floating-point rounding of the shield's numpy code is not modelled. The shield "
    "lowers every follower whose row an answer misses (by any positive amount) to the row's "
    "bound, so the check tolerance check_tol_mps2 (at most 1e-6 m/s^2, validated) only lets "
    "rounding through; qp_margin_mps2 and repair only change how an answer is found.",
    "Configuration: every field inside its declared range (rarl_safe/shield/ranges.py, "
    "docs/shield.md); a configuration outside it is refused (verify.json: refused).",
    "Conflict zones: the other vehicle accelerates towards the zone at most at "
    "conflict_other_accel_mps2 (>= accel_max_mps2, validated); the lemmas cover the vehicle "
    "that yields, the order of the two relies on this bound.",
    "Sensing (delay lemmas): every reading is at most the larger delay of SensingBounds old "
    "(in whole steps) and off by at most its gap and speed errors; the ego's past commands were "
    "executed exactly; delay_invariance takes one step of age (the reachability and monotone "
    "lemmas extend it to any age by induction over the steps).",
    "Lane change, human target-lane follower: it reacts within tau(r) of the ego's risk and "
    "then brakes at b_c(r); the ego brakes no harder than b_c(r) during the manoeuvre.",
)


@dataclass
class VerifyReport:
    """Everything ``rarl-safe verify`` writes (verify.json) for one configuration."""

    complete: bool
    """False when verification stopped at the first failing lemma."""
    config: dict[str, Any]
    lemmas: list[LemmaResult]
    """The guarantee lemmas: they decide the verdict."""
    timeout_s: float
    seconds: float
    box: dict[str, Any]
    findings: list[LemmaResult] = field(default_factory=list)
    """Advisory checks of secondary claims (outside the verdict)."""
    refused: list[str] = field(default_factory=list)
    """Fields outside their declared ranges (rarl_safe/shield/ranges.py): the configuration
    is NOT verified, whatever the lemmas say (they do not model these fields' effect)."""
    assumptions: tuple[str, ...] = ASSUMPTIONS
    z3_version: str = field(default_factory=z3.get_version_string)

    @property
    def proved(self) -> bool:
        """True when the configuration is inside its declared ranges and every lemma is PROVED."""
        return not self.refused and all(r.result == PROVED for r in self.lemmas)

    def failing(self) -> list[LemmaResult]:
        """Lemmas that are not PROVED."""
        return [r for r in self.lemmas if r.result != PROVED]

    def verdict(self) -> str:
        """The verdict in words (the CLI's last line and verify.md's first)."""
        if self.proved:
            return "every guarantee PROVED"
        parts = [f"{r.name} {r.result}" for r in self.failing()]
        if self.refused:
            parts.insert(0, f"{len(self.refused)} field(s) outside the declared ranges")
        return "NOT verified: " + ", ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for verify.json."""
        return {
            "proved": self.proved,
            "refused": list(self.refused),
            "complete": self.complete,
            "config": self.config,
            "parameter_box": self.box,
            "assumptions": list(self.assumptions),
            "timeout_s_per_lemma": self.timeout_s,
            "seconds": round(self.seconds, 3),
            "z3_version": self.z3_version,
            "lemmas": [r.to_dict() for r in self.lemmas],
            "findings": [r.to_dict() for r in self.findings],
        }


def range_check(cfg: ShieldConfig) -> list[str]:
    """Every field of ``cfg`` outside its declared range (empty when all are inside).

    The lemmas are proved for a configuration inside the table of rarl_safe/shield/ranges.py
    (tolerances, assumptions about other vehicles, manoeuvre durations are not lemma
    variables), so one outside it is never reported verified, even built ``--unchecked``.
    A value of the wrong type is bad input: ValueError naming the field.
    """
    wrong = range_problems(cfg, types_only=True)
    if wrong:
        raise ValueError("cannot verify: " + "; ".join(wrong))
    return range_problems(cfg)


def build_lemmas(cfg: ShieldConfig) -> tuple[SymbolicShield, list[Lemma]]:
    """Every lemma for ``cfg`` (the symbolic shield is read from the config's own code)."""
    sym = SymbolicShield(cfg)
    lemmas = [
        *longitudinal_lemmas(sym),
        *collision_lemmas(sym),
        *lane_change_lemmas(sym),
        *comfort_lemmas(sym),
        *conflict_lemmas(sym),
        *delay_lemmas(sym),
    ]
    # The cheap, basic lemmas first, so that stopping at the first failure stops early.
    lemmas.sort(key=lambda lem: lem.name not in _FIRST)
    return sym, lemmas


def parameter_box(cfg: ShieldConfig) -> dict[str, Any]:
    """The state box every lemma quantifies over, in the configuration's numbers."""
    return {
        "follower_speed_mps": [0.0, cfg.speed_max_mps],
        "human_leader_speed_mps": [0.0, "unbounded"],
        "controlled_leader_speed_mps": [0.0, cfg.speed_max_mps],
        "gap_m": [0.0, "unbounded"],
        "risk": [0.0, 1.0],
        "human_leader_accel_mps2": [-cfg.leader_brake, "unbounded"],
        "follower_accel_mps2": "[a_lo, a_hi] and the relation's rows",
        "follower_brake_mps2": cfg.brake_mps2,
        "leader_brake_mps2": cfg.leader_brake,
        "dt_s": cfg.dt_s,
        "reading_age_s": [0.0, max(cfg.sensing.delay_steps(cfg.dt_s, True),
                                   cfg.sensing.delay_steps(cfg.dt_s, False)) * cfg.dt_s],
        "gap_error_m": [-cfg.sensing.gap_error_m, cfg.sensing.gap_error_m],
        "speed_error_mps": [-cfg.sensing.speed_error_mps, cfg.sensing.speed_error_mps],
        "compensate": cfg.sensing.compensate,
    }


def verify_config(
    cfg: ShieldConfig,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    only: tuple[str, ...] | None = None,
    stop_at_failure: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> VerifyReport:
    """Decide every lemma (or those named in ``only``, with what they require) for ``cfg``.

    ``stop_at_failure`` stops after the first guarantee lemma that is not PROVED (enough to
    refuse a configuration); the report then lists only the lemmas decided so far.
    ``progress(done, total)`` after each lemma.
    """
    start = time.perf_counter()
    refused = range_check(cfg)  # first: a wrong type is bad input before any z3 term is built
    sym, lemmas = build_lemmas(cfg)
    if only is not None:
        unknown = sorted(set(only) - {lem.name for lem in lemmas})
        if unknown:
            raise ValueError(f"unknown lemma(s) {unknown}; known: {[x.name for x in lemmas]}")
        needed, requires = set(only), {lem.name: lem.requires for lem in lemmas}
        while True:  # close over what the chosen lemmas rely on, transitively
            more = {r for name in needed for r in requires[name]} - needed
            if not more:
                break
            needed |= more
        lemmas = [lem for lem in lemmas if lem.name in needed]
    selected = len(lemmas)
    results: list[LemmaResult] = []
    for lemma in lemmas:
        results.append(run_lemma(lemma, timeout_s))
        if progress is not None:
            progress(len(results), selected)
        if stop_at_failure and not lemma.advisory and results[-1].result != PROVED:
            break
    lemmas = lemmas[: len(results)]
    resolve_requirements(results, lemmas)
    for res in results:
        cex = res.counterexample
        for key in list(cex or ()):
            if key.endswith("risk_weight") and cex is not None and math.isfinite(cex[key]):
                # w = r**shape: report the risk itself too.
                cex[key[: -len("risk_weight")] + "risk"] = max(cex[key], 0.0) ** (1.0 / sym.shape)
    return VerifyReport(
        complete=len(results) == selected,
        config=config_to_dict(cfg),
        lemmas=[r for r in results if not r.advisory],
        findings=[r for r in results if r.advisory],
        timeout_s=timeout_s,
        seconds=time.perf_counter() - start,
        box=parameter_box(cfg),
        refused=refused,
    )

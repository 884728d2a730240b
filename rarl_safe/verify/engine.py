"""Deciding lemmas with z3: statement or proof plan, box splits, robust counterexamples.

A lemma is a universally quantified implication ``premises => goal`` over real variables
(the state box, the actions). z3 decides ``premises and not goal``: unsat means PROVED,
sat means REFUTED (the model is the counterexample), anything else is UNKNOWN with z3's
reason. Where z3 cannot close the statement directly (measured: it times out), the lemma
carries a *plan*: obligations that are each decided the same way and whose conjunction
implies the statement (each lemma's ``method`` says why); the statement itself is then
searched only for a counterexample, when an obligation fails. An obligation still open is split into
sub-boxes of the risk weight before it is given up on. UNKNOWN is never turned into
PROVED: a lemma is PROVED only if z3 answered unsat for the statement or for every
obligation of its plan (and every lemma it requires is PROVED).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import z3

from rarl_safe.verify.symbolic import Term

PROVED, REFUTED, UNKNOWN = "PROVED", "REFUTED", "UNKNOWN"

#: Violation margins tried, largest first, to find a counterexample that survives floats.
ROBUST_MARGINS = (1.0, 0.1, 0.01, 0.001)
#: Seconds spent on that search in all (the exact counterexample is kept otherwise).
ROBUST_S = 4.0
#: Seconds to find a point satisfying a statement's premises (non-vacuity check).
VACUITY_S = 5.0
#: Pieces the risk weight is split into when an obligation is still open.
RISK_SPLITS = 4


@dataclass
class Obligation:
    """``premises => goal`` over named variables."""

    name: str
    """What the obligation states, for the report."""
    premises: list[Any]
    """z3 constraints assumed (the box, the safe set, the admissible actions)."""
    goal: Any
    """The z3 constraint to prove under the premises."""
    variables: dict[str, Term]
    """Variables reported in a counterexample, by name (units in the names)."""
    derived: dict[str, Term] = field(default_factory=dict)
    """Quantities evaluated in a counterexample (barrier values, bounds)."""
    violation: Term | None = None
    """A real term that is negative exactly when the goal fails (for robust counterexamples)."""
    risk_weight: Term | None = None
    """The schedule weight w = r**shape in [0, 1], split when the obligation stays open."""


@dataclass
class Lemma:
    """A named guarantee with its statement, how it is decided and what it relies on."""

    name: str
    """Identifier in the report (verify.json ``name``)."""
    statement: str
    """The lemma in words."""
    direct: Obligation
    """The statement itself, with the exact dynamics (its model is the counterexample)."""
    plan: list[Obligation] = field(default_factory=list)
    """Obligations whose conjunction implies the statement, decided instead of it (the
    statement is then only searched for a counterexample when an obligation fails)."""
    method: str = "z3 on the statement directly"
    """How the plan implies the statement, in words."""
    requires: tuple[str, ...] = ()
    """Lemmas the plan relies on: PROVED only if they are."""
    advisory: bool = False
    """Advisory checks report on a secondary claim (``findings``); outside the verdict."""


@dataclass
class LemmaResult:
    """Outcome of one lemma (the JSON report's entries)."""

    name: str
    """The lemma's name."""
    result: str
    """PROVED, REFUTED or UNKNOWN."""
    counterexample: dict[str, float] | None
    """For REFUTED: the numbers (speeds, gap, risk, actions, derived values); else None."""
    seconds: float
    """Wall time spent on the lemma [s]."""
    statement: str
    """The lemma in words."""
    method: str
    """How it was decided."""
    reason: str = ""
    """z3's reason when UNKNOWN (or notes on how it was closed)."""
    obligations: list[dict[str, Any]] = field(default_factory=list)
    """Per plan obligation: name, result, seconds, reason."""
    advisory: bool = False
    """A finding outside the verdict."""

    def to_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        return {
            "name": self.name,
            "result": self.result,
            "counterexample": self.counterexample,
            "seconds": round(self.seconds, 4),
            "statement": self.statement,
            "method": self.method,
            "reason": self.reason,
            "obligations": self.obligations,
            "advisory": self.advisory,
        }


def _to_float(val: Any) -> float:
    if z3.is_rational_value(val):
        return float(Fraction(val.numerator_as_long(), val.denominator_as_long()))
    if z3.is_algebraic_value(val):
        return float(val.approx(20).as_fraction())
    simplified = z3.simplify(val)
    if simplified.eq(val):
        raise ValueError(f"not a number in the model: {val}")
    return _to_float(simplified)


def _counterexample(model: z3.ModelRef, ob: Obligation) -> dict[str, float]:
    out: dict[str, float] = {}
    for name, term in {**ob.variables, **ob.derived}.items():
        try:
            out[name] = _to_float(model.eval(term, model_completion=True))
        except (ValueError, z3.Z3Exception):
            out[name] = float("nan")  # e.g. a term undefined at this point (division by 0)
    return out


def _check(constraints: list[Any], timeout_s: float) -> tuple[Any, z3.Solver]:
    solver = z3.SolverFor("QF_NRA")
    solver.set("timeout", max(1, int(timeout_s * 1000)))
    solver.add(*constraints)
    return solver.check(), solver


def _decide(
    ob: Obligation, timeout_s: float, split: bool = True
) -> tuple[str, z3.ModelRef | None, str]:
    """(result, model, reason) for one obligation, splitting the risk box if still open."""
    start = time.perf_counter()
    base = [*ob.premises, z3.Not(ob.goal)]
    split = split and ob.risk_weight is not None
    answer, solver = _check(base, timeout_s / 2 if split else timeout_s)
    if answer == z3.unsat:
        return PROVED, None, ""
    if answer == z3.sat:
        return REFUTED, solver.model(), ""
    reason = solver.reason_unknown()
    if not split:
        return UNKNOWN, None, f"z3: {reason}"
    w = ob.risk_weight
    assert w is not None  # split is only set with a risk weight
    left = timeout_s - (time.perf_counter() - start)
    for k in range(RISK_SPLITS):
        lo, hi = Fraction(k, RISK_SPLITS), Fraction(k + 1, RISK_SPLITS)
        piece = [
            *base,
            w >= z3.Q(lo.numerator, lo.denominator),
            w <= z3.Q(hi.numerator, hi.denominator),
        ]
        answer, solver = _check(piece, max(0.05, left / (RISK_SPLITS - k)))
        left = timeout_s - (time.perf_counter() - start)
        if answer == z3.sat:
            return REFUTED, solver.model(), ""
        if answer != z3.unsat:
            return (
                UNKNOWN,
                None,
                (
                    f"z3: {reason} on the whole box, {solver.reason_unknown()} on risk weight "
                    f"[{float(lo)}, {float(hi)}]"
                ),
            )
    # The pieces cover [0, 1]; the premises must not allow a weight outside it.
    answer, solver = _check([*base, z3.Or(w < 0, w > 1)], max(0.05, left))
    if answer != z3.unsat:
        return UNKNOWN, None, f"z3: {reason}; the risk split does not cover the premises"
    return PROVED, None, f"split into {RISK_SPLITS} risk-weight intervals"


def _robust(ob: Obligation, model: z3.ModelRef, timeout_s: float) -> z3.ModelRef:
    """A counterexample whose violation is as large as found (so floats replay it)."""
    if ob.violation is None:
        return model
    per_try = timeout_s / len(ROBUST_MARGINS)
    for margin in ROBUST_MARGINS:
        answer, solver = _check([*ob.premises, ob.violation <= -margin], per_try)
        if answer == z3.sat:
            return solver.model()
    return model


def run_lemma(lemma: Lemma, timeout_s: float) -> LemmaResult:
    """Decide ``lemma`` within about ``timeout_s`` seconds of z3 time."""
    start = time.perf_counter()

    def done(
        result: str,
        cex: dict[str, float] | None,
        reason: str,
        method: str,
        obligations: list[dict[str, Any]],
    ) -> LemmaResult:
        return LemmaResult(
            lemma.name,
            result,
            cex,
            time.perf_counter() - start,
            lemma.statement,
            method,
            reason,
            obligations,
            lemma.advisory,
        )

    # A statement (or obligation) whose premises cannot hold would be PROVED vacuously:
    # check that each has a satisfying point first.
    for ob in [lemma.direct, *lemma.plan]:
        answer, _ = _check(list(ob.premises), min(VACUITY_S, timeout_s))
        if answer == z3.unsat:
            return done(
                UNKNOWN,
                None,
                f"premises of {ob.name} are unsatisfiable (vacuous)",
                lemma.method,
                [],
            )
    if not lemma.plan:
        result, model, reason = _decide(lemma.direct, timeout_s)
        if result == REFUTED:
            assert model is not None
            model = _robust(lemma.direct, model, min(ROBUST_S, timeout_s))
            return done(REFUTED, _counterexample(model, lemma.direct), "", lemma.method, [])
        return done(result, None, reason, lemma.method, [])
    # With a plan, the obligations come first (each is easy for z3 when it holds); the
    # statement itself is searched for a counterexample only when one of them fails.
    records: list[dict[str, Any]] = []
    for k, ob in enumerate(lemma.plan):
        left = timeout_s - (time.perf_counter() - start)
        share = left / (len(lemma.plan) - k)
        t0 = time.perf_counter()
        ob_result, ob_model, ob_reason = _decide(ob, share)
        records.append(
            {
                "name": ob.name,
                "result": ob_result,
                "seconds": round(time.perf_counter() - t0, 4),
                "reason": ob_reason,
            }
        )
        if ob_result == PROVED:
            continue
        # An obligation can fail without the lemma failing (it is a sufficient condition):
        # look for a counterexample of the statement itself with the time left.
        left = max(0.001, timeout_s - (time.perf_counter() - start))
        answer, solver = _check([*lemma.direct.premises, z3.Not(lemma.direct.goal)], left)
        if answer == z3.sat:
            found = _robust(lemma.direct, solver.model(), min(ROBUST_S, left))
            return done(
                REFUTED, _counterexample(found, lemma.direct), "", "z3 on the statement", records
            )
        detail = (
            f"obligation {ob.name} {ob_result}"
            + (f" ({ob_reason})" if ob_reason else "")
            + (f", counterexample {_counterexample(ob_model, ob)}" if ob_model else "")
            + f"; the statement itself: z3 {answer} ({solver.reason_unknown()})"
        )
        return done(UNKNOWN, None, detail, lemma.method, records)
    return done(PROVED, None, "", lemma.method, records)


def resolve_requirements(results: list[LemmaResult], lemmas: list[Lemma]) -> None:
    """A lemma whose proof relies on a lemma that is not PROVED is at most UNKNOWN
    (transitively: repeated until nothing changes)."""
    by_name = {r.name: r for r in results}
    changed = True
    while changed:
        changed = False
        for lemma in lemmas:
            res = by_name[lemma.name]
            if res.result != PROVED:
                continue
            missing = [n for n in lemma.requires if n not in by_name or by_name[n].result != PROVED]
            if missing:
                res.result = UNKNOWN
                res.reason = f"relies on {', '.join(missing)}, which is not PROVED"
                changed = True

"""The seed paper's claims, checked one by one against a comparison's runs.

Each claim is a relative effect of a RARL variant (DRARL, RARL-AC) against *the baselines*
(MAPPO-L, MACPO, Bi-AC, MAPPO) with the same shield setting. Per training seed ``s``:
``x_s`` = the variant's figure, ``y_s`` = the mean over the baselines present of theirs, each
taken per scenario family as in Table 4 (claims on one family) or as the macro average over
families (Table 5; the other claims). The measured effect is the relative change of the means
over seeds, with a 95 % percentile bootstrap interval that resamples seeds once for both
(paired): ``1 - mean(x) / mean(y)`` for "lower" claims, ``mean(x) / mean(y) - 1`` for
"higher" ones (a positive effect is always the claimed direction).

**Verdict rule** (the claimed effect ``c``, e.g. 0.30 for "30 % fewer collisions"; for a
claimed range the lower end; for "lower reward variance" 0):

* *reproduced*: the whole interval lies at or beyond ``c`` (``low >= c``; for ``c = 0``:
  ``low > 0``);
* *refuted*: the whole interval lies short of ``c`` (``high < c``);
* *inconclusive*: otherwise, and whenever there is no interval (a reference of 0, a metric
  the runs lack) or fewer than :data:`MIN_SEEDS` seeds behind it: a percentile bootstrap over
  two or three seeds is far narrower than the uncertainty it should show, so it decides
  nothing.

So a claim is reproduced only when the data exclude every effect smaller than the claimed one,
and refuted when they exclude the claimed effect; an interval spanning ``c`` decides nothing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rarl_safe.experiments.paired import BASELINES, RARL_METHODS
from rarl_safe.experiments.stats import Estimate, bootstrap_paired, reduction
from rarl_safe.experiments.tables import GroupedSeeds, RunRecord, macro_values, seed_values

REPRODUCED, REFUTED, INCONCLUSIVE = "reproduced", "refuted", "inconclusive"
#: Fewest training seeds behind an interval for a verdict other than inconclusive (the
#: standard profile's count).
MIN_SEEDS = 5


@dataclass(frozen=True)
class Claim:
    """One claim of the seed paper."""

    key: str
    """Short id."""
    text: str
    """The claim as the seed states it."""
    metric: str
    """The metric it is read on (``rarl_safe.experiments.metrics.METRICS``)."""
    lower: bool
    """True: the claim says "lower" (effect = reduction), else "higher" (effect = increase)."""
    effect: float
    """The claimed effect ``c`` (0.30 = 30 %)."""
    scenario: str | None = None
    """A scenario family, or None for the macro average over families."""


CLAIMS: tuple[Claim, ...] = (
    Claim("collisions-intersection", "30 % fewer collisions on intersections than the baselines",
          "collisions_per_episode", True, 0.30, "intersection-v0"),
    Claim("collisions-highway", "25 % fewer collisions on highways than the baselines",
          "collisions_per_episode", True, 0.25, "highway-merge-v0"),
    Claim("collisions-roundabout", "28 % fewer collisions on roundabouts than the baselines",
          "collisions_per_episode", True, 0.28, "roundabout-v0"),
    Claim("throughput", "+18-25 % throughput (read: at least +18 %)", "throughput_veh_per_h",
          False, 0.18),
    Claim("recognition", "+30 % scenario-recognition accuracy (relative)", "context_accuracy",
          False, 0.30),
    Claim("convergence", "about 20 % faster convergence (read: at least 20 % fewer env steps)",
          "convergence_env_steps", True, 0.20),
    Claim("variance", "lower reward variance (eq. 18: per-step training rewards)",
          "stability_step_reward_var", True, 0.0),
    Claim("variance-eval", "lower reward variance, read on the evaluation returns instead",
          "stability_return_var", True, 0.0),
)


@dataclass(frozen=True)
class ClaimResult:
    """A claim measured for one RARL variant and shield setting."""

    claim: Claim
    method: str
    shield: bool
    effect: Estimate
    """The measured relative effect (positive = the claimed direction), seeds in ``n``."""
    value: float
    """The variant's mean over seeds."""
    baseline_value: float
    """The baselines' mean over seeds (same seeds)."""

    @property
    def verdict(self) -> str:
        """:data:`REPRODUCED`, :data:`REFUTED` or :data:`INCONCLUSIVE` (module docstring)."""
        return verdict(self.effect, self.claim.effect)


def verdict(effect: Estimate, claimed: float) -> str:
    """The rule of the module docstring."""
    if not (math.isfinite(effect.low) and math.isfinite(effect.high)) or effect.n < MIN_SEEDS:
        return INCONCLUSIVE
    if effect.low > claimed or (claimed != 0.0 and effect.low >= claimed):
        return REPRODUCED
    if effect.high < claimed:
        return REFUTED
    return INCONCLUSIVE


def _increase(values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    return np.where(reference > 0, values / np.where(reference > 0, reference, 1.0) - 1.0,
                    np.nan)


def _baseline_mean(groups: Mapping[tuple[str, bool], Mapping[int, Mapping[str, float]]],
                   shield: bool, seeds: Sequence[int], metric: str) -> np.ndarray:
    out = []
    for s in seeds:
        vals = [groups[(b, shield)][s][metric] for b in BASELINES
                if (b, shield) in groups and s in groups[(b, shield)]]
        finite = [v for v in vals if math.isfinite(v)]
        out.append(float(np.mean(finite)) if finite else math.nan)
    return np.array(out)


def _groups(claim: Claim, per_scenario: GroupedSeeds,
            macro: GroupedSeeds) -> dict[tuple[str, bool], dict[int, dict[str, float]]]:
    if claim.scenario is None:
        return {(k[0], k[1]): v for k, v in macro.items()}
    return {(k[1], k[2]): v for k, v in per_scenario.items() if k[0] == claim.scenario}


def check_claims(records: Sequence[RunRecord], rng: np.random.Generator, *,
                 n_boot: int = 2000, claims: Sequence[Claim] = CLAIMS) -> list[ClaimResult]:
    """Every claim for every RARL variant and shield setting present in ``records``."""
    per_scenario = seed_values(records, by_scenario=True)
    macro = macro_values(per_scenario)
    shields = sorted({r.shield for r in records}, reverse=True)
    out = []
    for claim in claims:
        groups = _groups(claim, per_scenario, macro)
        for shield in shields:
            for method in RARL_METHODS:
                mine = groups.get((method, shield))
                if not mine:
                    continue
                seeds = sorted(mine)
                x = np.array([mine[s][claim.metric] for s in seeds])
                y = _baseline_mean(groups, shield, seeds, claim.metric)
                stat = reduction if claim.lower else _increase
                effect = bootstrap_paired(x, y, stat, rng, n_boot=n_boot)
                keep = np.isfinite(x) & np.isfinite(y)
                out.append(ClaimResult(
                    claim, method, shield, effect,
                    float(x[keep].mean()) if keep.any() else math.nan,
                    float(y[keep].mean()) if keep.any() else math.nan))
    return out


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:+.0f} %"


def _g(x: float) -> str:
    return "–" if not math.isfinite(x) else (f"{x:,.0f}" if abs(x) >= 1000 else f"{x:.3g}")


def claims_markdown(results: Sequence[ClaimResult]) -> list[str]:
    """The claims table (Markdown lines)."""
    lines = ["| claim | variant | shield | seeds | RARL | baselines | measured effect "
             "[95 % CI] | claimed | verdict |", "|" + "---|" * 9]
    for r in results:
        e = r.effect
        ci = f" [{_pct(e.low)}, {_pct(e.high)}]" if math.isfinite(e.low) else " (no interval)"
        lines.append(f"| {r.claim.text} | {r.method} | {'on' if r.shield else 'off'} | {e.n} | "
                     f"{_g(r.value)} | {_g(r.baseline_value)} | {_pct(e.value)}{ci} | "
                     f"{_pct(r.claim.effect)} | **{r.verdict}** |")
    return lines


def verdict_counts(results: Sequence[ClaimResult]) -> dict[str, int]:
    """How many rows got each verdict."""
    out = {REPRODUCED: 0, REFUTED: 0, INCONCLUSIVE: 0}
    for r in results:
        out[r.verdict] += 1
    return out

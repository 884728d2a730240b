"""What the ``idm`` controller accrues in the learners' environment: the calibration behind the
per-family, per-demand episode cost limits (rarl_safe/learners/configs/limits/
cost_limits.toml), the risk schedule of eq. 2 and the throughput check of the evaluation
(docs/learners/rewards.md).

Per family x demand, with the learners' own environment (shield off, risk column, the one
cost definition):

* ``train``: ``--episodes`` episodes of ``--episode-s`` (the training length) driven by idm:
  per-agent episode cost (mean, p90), return, collisions, posterior risk quantiles;
* ``throughput``: ``--long-episodes`` evaluation episodes of ``warmup + measure`` seconds
  (the evaluation's length) through :func:`rarl_safe.learners.evaluation.evaluate`: flow
  past the detectors after the warm-up against the demand's inflow (the check: within 10 %);
* ``risk_untrained`` (medium demand): posterior risk quantiles under an untrained MAPPO policy,
  the other end of the risks a learner sees.

Usage: ``python benchmarks/learner_calibration.py --out docs/learners/calibration.json``.
Seeds 50_000 + k (apart from training seeds 0.. and evaluation seeds 10_000 + k).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.learners.evaluation import evaluate
from rarl_safe.learners.expert import ExpertPolicy
from rarl_safe.learners.rollout import Collector, build_env
from scenarios.registry import get_spec

FAMILIES = ("highway-merge-v0", "intersection-v0", "roundabout-v0")
DEMANDS = ("low", "medium", "heavy")
SEED_BASE = 50_000
QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)


def drive(env: Any, policy: Any, seed: int) -> tuple[list[float], list[float], list[float]]:
    """One episode: per-agent costs, per-agent returns, every agent-step's risk."""
    col = Collector(env, np.random.default_rng(seed), learn_from="executed", cost_limit=0.0)
    col.obs, col.infos = env.reset(seed=seed)
    col.running = bool(env.agents)
    risks: list[float] = []
    while col.running:
        tr, _ = col.step(lambda b: policy.act(b, deterministic=False), 0)
        if tr is not None:
            risks += tr.batch.risk.tolist()
    return list(col.log.costs.values()), list(col.log.returns.values()), risks


def calibrate(scenario: str, demand: str, episodes: int, episode_s: float, warmup_s: float,
              measure_s: float, long_episodes: int) -> dict[str, Any]:
    env = build_env(scenario, demand=demand, seed=SEED_BASE, shield=False,
                    action_type="continuous", episode_s=episode_s, av_share=0.3,
                    intervention_cost=0.0)
    expert = ExpertPolicy("idm", env)
    costs: list[float] = []
    returns: list[float] = []
    risks: list[float] = []
    collisions = 0
    for k in range(episodes):
        c, r, rk = drive(env, expert, SEED_BASE + k)
        costs += c
        returns += r
        risks += rk
        collisions += int(env.unwrapped.episode_stats["collisions"]["total"])
    env.close()
    long_env = build_env(scenario, demand=demand, seed=SEED_BASE, shield=False,
                         action_type="continuous", episode_s=warmup_s + measure_s,
                         av_share=0.3, intervention_cost=0.0)
    ev = evaluate(ExpertPolicy("idm", long_env), long_env, episodes=long_episodes,
                  seed_base=SEED_BASE,
                  cost_limit=0.0, learn_from="executed", warmup_s=warmup_s)
    inflow = float(sum(get_spec(scenario).vph(demand).values()))
    cost_arr = np.asarray(costs or [0.0])
    return {
        "train": {"episodes": episodes, "episode_s": episode_s, "agent_episodes": len(costs),
                  "cost_mean": float(cost_arr.mean()),
                  "cost_p90": float(np.quantile(cost_arr, 0.9)),
                  "return_mean": float(np.mean(returns or [0.0])), "collisions": collisions,
                  "risk_quantiles": dict(zip(map(str, QUANTILES),
                                             np.quantile(risks or [0.0], QUANTILES).tolist(),
                                             strict=True))},
        "throughput": {"warmup_s": warmup_s, "measure_s": measure_s, "episodes": long_episodes,
                       "per_episode_veh_per_h": ev["per_episode"]["throughput_veh_per_h"],
                       "idm_veh_per_h": ev["throughput_veh_per_h"], "inflow_veh_per_h": inflow,
                       "ratio": ev["throughput_veh_per_h"] / inflow,
                       "collisions_total": ev["collisions_total"],
                       "mean_speed_mps": ev["mean_speed_mps"]},
    }


def untrained_risk(scenario: str, episode_s: float) -> dict[str, float]:
    from rarl_safe.learners.rollout import env_spec_of
    from rarl_safe.learners.run import RunSpec, make_algorithm, method_config

    env = build_env(scenario, demand="medium", seed=SEED_BASE, shield=False,
                    action_type="continuous", episode_s=episode_s, av_share=0.3,
                    intervention_cost=0.0)
    spec = RunSpec("mappo", scenario, "medium", False, 0, 1, 1, 1)
    algo = make_algorithm(spec, method_config(spec), env, 0)
    assert env_spec_of(env).action_type == "continuous"
    _, _, risks = drive(env, algo, SEED_BASE)
    env.close()
    return dict(zip(map(str, QUANTILES), np.quantile(risks or [0.0], QUANTILES).tolist(),
                    strict=True))


LIMIT_FACTOR = 1.5
"""Cost limit = 1.5 x idm's mean per-agent episode cost, rounded up to 0.5 (at least 1)."""


def cost_limit(idm_cost_mean: float) -> float:
    return max(1.0, float(np.ceil(2.0 * LIMIT_FACTOR * idm_cost_mean) / 2.0))


def limits_toml(results: dict[str, Any]) -> str:
    lines = ["# Per-agent episode cost limits (60-s episodes) per scenario family and demand:",
             f"# {LIMIT_FACTOR} x the idm controller's mean cost, rounded up to 0.5.",
             "# Generated by benchmarks/learner_calibration.py (docs/learners/calibration.json);",
             "# table and reasoning in docs/learners/rewards.md."]
    for fam, by_demand in results.items():
        lines.append(f"\n[{fam}]")
        for demand in DEMANDS:
            if demand in by_demand:
                lines.append(f"{demand} = {cost_limit(by_demand[demand]['train']['cost_mean'])}")
    return "\n".join(lines) + "\n"


def risk_schedules(cal: dict[str, Any]) -> dict[str, float]:
    """Eq. 2's midpoint and width and eq. 7-8's temperature from the medium-demand risk
    quantiles (idm's and an untrained policy's, every family, averaged): the midpoint halfway
    between the median and the 90th percentile, the width a sixth of that gap (eta falls
    from near eta_max at the median to near eta_min at the 90th percentile), the temperature
    2 / (q90 - q50) (an agent at the 90th percentile weighs e^2 ~ 7.4 x one at the median)."""
    q50, q90 = [], []
    for by_demand in cal["results"].values():
        for qs in (by_demand.get("medium", {}).get("train", {}).get("risk_quantiles"),
                   by_demand.get("risk_untrained_medium")):
            if qs:
                q50.append(qs["0.5"])
                q90.append(qs["0.9"])
    m50, m90 = float(np.mean(q50)), float(np.mean(q90))
    return {"q50": m50, "q90": m90, "risk_mid": (m50 + m90) / 2.0,
            "risk_width": (m90 - m50) / 6.0, "joint_risk_temperature": 2.0 / (m90 - m50)}


def markdown(cal: dict[str, Any]) -> str:
    """The tables of docs/learners/rewards.md from a calibration JSON."""
    lines = ["| family | demand | idm cost per agent-episode (mean / p90) | cost limit | "
             "idm return | idm collisions (3 x 60 s) | idm throughput after warm-up [veh/h] "
             "| inflow [veh/h] | ratio | within 10 % |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for fam, by_demand in cal["results"].items():
        for demand in DEMANDS:
            if demand not in by_demand:
                continue
            t, q = by_demand[demand]["train"], by_demand[demand]["throughput"]
            ok = "yes" if abs(q["ratio"] - 1.0) <= 0.1 else "**no**"
            lines.append(f"| {fam} | {demand} | {t['cost_mean']:.2f} / {t['cost_p90']:.1f} | "
                         f"{cost_limit(t['cost_mean'])} | {t['return_mean']:.1f} | "
                         f"{t['collisions']} | {q['idm_veh_per_h']:.0f} | "
                         f"{q['inflow_veh_per_h']:.0f} | {q['ratio']:.2f} | {ok} |")
    lines += ["", "| family | risk under | q10 | q25 | q50 | q75 | q90 |",
              "|---|---|---|---|---|---|---|"]
    for fam, by_demand in cal["results"].items():
        rows = [("idm, medium", by_demand.get("medium", {}).get("train", {}).get(
            "risk_quantiles")), ("untrained MAPPO, medium", by_demand.get(
                "risk_untrained_medium"))]
        for who, qs in rows:
            if qs:
                lines.append(f"| {fam} | {who} | " + " | ".join(
                    f"{qs[str(k)]:.4f}" for k in QUANTILES) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--episode-s", type=float, default=60.0)
    ap.add_argument("--warmup-s", type=float, default=90.0)
    ap.add_argument("--measure-s", type=float, default=120.0)
    ap.add_argument("--long-episodes", type=int, default=3)
    ap.add_argument("--limits", type=Path, default=None,
                    help="also write the cost-limit table (rarl_safe/learners/configs/limits/"
                         "cost_limits.toml)")
    ap.add_argument("--scenarios", nargs="*", default=list(FAMILIES))
    ap.add_argument("--demands", nargs="*", default=list(DEMANDS))
    ap.add_argument("--markdown-from", type=Path, default=None,
                    help="only print the docs' tables from this calibration JSON")
    args = ap.parse_args()
    if args.markdown_from is not None:
        cal = json.loads(args.markdown_from.read_text())
        print(markdown(cal), end="")
        print(json.dumps(risk_schedules(cal)))
        return
    out: dict[str, Any] = {"seed_base": SEED_BASE, "results": {}}
    t0 = time.perf_counter()
    for scenario in args.scenarios:
        fam = get_spec(scenario).family
        out["results"][fam] = {}
        for demand in args.demands:
            got = calibrate(scenario, demand, args.episodes, args.episode_s, args.warmup_s,
                            args.measure_s, args.long_episodes)
            out["results"][fam][demand] = got
            print(scenario, demand, json.dumps(got), flush=True)
        out["results"][fam]["risk_untrained_medium"] = untrained_risk(scenario, args.episode_s)
    out["wall_s"] = time.perf_counter() - t0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=1))
    tmp.replace(args.out)
    if args.limits is not None:
        args.limits.write_text(limits_toml(out["results"]))


if __name__ == "__main__":
    main()

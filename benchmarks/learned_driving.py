"""Trained policies against IDM (issue "learners that drive"; docs/learners/learned_driving.md).

Per scenario family (medium demand, shield off): ``rarl-safe pretrain`` with the idm expert
(DAgger), then ``mappo``, ``mappo-l`` and ``rarl-ac`` trained from it (``--init``) for
``--steps`` env steps, each evaluated on ``--eval-episodes`` held-out seeds (10_000 + k;
90 s warm-up + 120 s measured), and idm on the same seeds. Writes ``OUT/learned_driving.json``
(per run: the final evaluation, idm's, the train log, the targets met or missed) and
``OUT/learned_driving.png`` (learning curves of return, cost, collisions, speed and
training-episode throughput against env steps, the final evaluations as markers).

Targets (highway-merge-v0): at-fault collisions per episode <= 0.2, throughput >= 0.9 x idm's,
mean speed <= the road's limit, MAPPO-L's final training cost within its limit; intersection
and roundabout: at-fault collisions <= idm's + 0.2, throughput >= 0.8 x idm's.

``--action-base idm`` (default) trains and evaluates in the residual layout (the policy
corrects idm's command, config ``action_base``; docs/learners/imitation.md), ``none`` in the
plain one; ``--rl-lr-scale`` scales the actor's and critics' learning rates after the warm
start. Both are recorded per run.

Usage: ``python benchmarks/learned_driving.py --out docs/learners [--steps N]``. The budget
is printed and recorded; the issue's default budget (``rarl-safe train`` without --steps) did
not fit the session that produced the committed figures, which says so.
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
from rarl_safe.learners.imitation import PretrainSpec, pretrain
from rarl_safe.learners.policy import _per_episode_means
from rarl_safe.learners.rollout import build_env
from rarl_safe.learners.run import RunSpec, eval_episode_s, method_config, train_run

FAMILIES = ("highway-merge-v0", "intersection-v0", "roundabout-v0")
METHODS = ("mappo", "mappo-l", "rarl-ac")
EVAL_SEED_BASE = 10_000
COLORS = {"mappo": "tab:blue", "mappo-l": "tab:orange", "rarl-ac": "tab:green"}


def idm_reference(spec: RunSpec, seeds: list[int], cache: Path) -> dict[str, Any]:
    """idm on the evaluation seeds, cached in ``cache`` (parallel processes share it: one
    computing it holds ``cache.lock``, the others wait for the file)."""
    lock = cache.with_suffix(".lock")
    for _ in range(1800):
        if cache.exists():
            got: dict[str, Any] = json.loads(cache.read_text())
            return got
        if not lock.exists():
            break
        time.sleep(1.0)
    cache.parent.mkdir(parents=True, exist_ok=True)
    lock.write_text("computing")
    env = build_env(spec.scenario, demand=spec.demand, seed=seeds[0], shield=False,
                    action_type="continuous", episode_s=eval_episode_s(spec),
                    av_share=spec.av_share, intervention_cost=0.0)
    ev = evaluate(ExpertPolicy("idm", env), env, episodes=len(seeds), seed_base=0,
                  seeds=seeds, cost_limit=method_config(spec).cost_limit,
                  learn_from="executed", warmup_s=spec.eval_warmup_s)
    out = _per_episode_means(ev)
    tmp = cache.with_suffix(".tmp")
    tmp.write_text(json.dumps(out))
    tmp.replace(cache)
    lock.unlink(missing_ok=True)
    return out


def speed_limit_mps(scenario: str) -> float:
    from scenarios.registry import get_spec
    from scenarios.sumo.netinfo import load_netinfo

    return float(max(load_netinfo(get_spec(scenario).net_file).lane_speed_mps.values()))


def targets(scenario: str, method: str, ev: dict[str, Any], idm: dict[str, Any],
            train_log: list[dict[str, Any]], cost_limit: float) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []

    def row(name: str, value: float, bound: float, ok: bool) -> None:
        rows.append({"target": name, "value": value, "bound": bound, "met": bool(ok)})

    ratio = ev["throughput_veh_per_h"] / max(idm["throughput_veh_per_h"], 1e-9)
    if scenario == "highway-merge-v0":
        row("at-fault collisions per episode <= 0.2", ev["collisions_at_fault"], 0.2,
            ev["collisions_at_fault"] <= 0.2)
        row("throughput >= 0.9 x idm", ratio, 0.9, ratio >= 0.9)
        limit = speed_limit_mps(scenario)
        row("mean speed <= limit [m/s]", ev["mean_speed_mps"], limit,
            ev["mean_speed_mps"] <= limit + 1e-9)
        if method == "mappo-l":
            tail = [r["cost_mean"] for r in train_log[-10:]]
            final = float(np.mean(tail)) if tail else float("nan")
            row("final training episode cost <= limit (last 10 episodes)", final, cost_limit,
                final <= cost_limit)
    else:
        bound = idm["collisions_at_fault"] + 0.2
        row("at-fault collisions per episode <= idm + 0.2", ev["collisions_at_fault"], bound,
            ev["collisions_at_fault"] <= bound)
        row("throughput >= 0.8 x idm", ratio, 0.8, ratio >= 0.8)
    return rows


def plot(results: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [("episode_return_mean", "return per agent-episode"),
            ("cost_mean", "cost per agent-episode"),
            ("collisions_total", "collisions per training episode"),
            ("mean_speed_mps", "mean AV speed [m/s]"),
            ("throughput_vph_episode", "throughput, training episode [veh/h]")]
    fams = sorted({r["scenario"] for r in results})
    fig, axes = plt.subplots(len(fams), len(keys), figsize=(4 * len(keys), 3 * len(fams)),
                             squeeze=False)
    for i, fam in enumerate(fams):
        for r in [r for r in results if r["scenario"] == fam and r["train_log"]]:
            log = r["train_log"]
            x = np.array([row["env_steps"] for row in log], dtype=float)
            for j, (k, label) in enumerate(keys):
                y = np.array([np.nan if row.get(k) is None else row[k] for row in log], float)
                xs = x
                if len(y) >= 15:  # a running mean over 5 episodes: single episodes are noisy
                    y = np.convolve(np.nan_to_num(y), np.ones(5) / 5, mode="valid")
                    xs = x[4:]
                axes[i, j].plot(xs, y, marker="." if len(y) < 15 else None,
                                color=COLORS.get(r["method"], "k"),
                                ls=(":" if r.get("rl_lr_scale", 1.0) != 1.0 else
                                    "-" if r.get("action_base", "none") == "idm" else "--"),
                                label=f"{r['method']} {_variant(r)} ({r['steps']} steps)")
                axes[i, j].set_title(f"{fam}: {label}", fontsize=8)
        for j, (k, _) in enumerate(keys):
            if k == "mean_speed_mps":
                axes[i, j].axhline(speed_limit_mps(fam), color="k", ls=":", lw=0.8)
        axes[i, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("env steps")
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def _variant(r: dict[str, Any]) -> str:
    """The run's action layout (and a scaled RL learning rate, if any)."""
    out = str(r.get("action_base", "none"))
    if out == "idm":  # the warm start's actor: exact zero output layer, or a near-zero fit
        ws = r.get("warm_start") or {}
        out += " (zero layer)" if ws.get("bc") == 0.0 else " (fitted)"
    scale = r.get("rl_lr_scale", 1.0)
    return out if scale == 1.0 else f"{out}, lr x{scale:g}"


def markdown(payload: dict[str, Any]) -> str:
    """The tables of docs/learners/learned_driving.md from a learned_driving.json."""
    lines = ["| scenario | method | action base | RL steps | at-fault coll./ep. | idm | "
             "throughput [veh/h] | idm | mean speed [m/s] | idm | cost/agent-ep. | limit |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in payload["runs"]:
        f, i = r["final"], r["idm"]
        lines.append(f"| {r['scenario']} | {r['method']} | {_variant(r)} | {r['steps']} | "
                     f"{f['collisions_at_fault']:.1f} | {i['collisions_at_fault']:.1f} | "
                     f"{f['throughput_veh_per_h']:.0f} | {i['throughput_veh_per_h']:.0f} | "
                     f"{f['mean_speed_mps']:.1f} | {i['mean_speed_mps']:.1f} | "
                     f"{f['cost_mean']:.1f} | {r['cost_limit']} |")
    lines += ["", "| scenario | method | action base | RL steps | target | value | bound | met |",
              "|---|---|---|---|---|---|---|---|"]
    for r in payload["runs"]:
        for t in r["targets"]:
            lines.append(f"| {r['scenario']} | {r['method']} | {_variant(r)} | {r['steps']} | "
                         f"{t['target']} | "
                         f"{t['value']:.2f} | {t['bound']:.2f} | "
                         f"{'met' if t['met'] else '**missed**'} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--runs", type=Path, default=Path("runs/learned_driving"))
    ap.add_argument("--steps", type=int, default=None,
                    help="RL env steps per run (default: `rarl-safe train`'s DEFAULT_STEPS)")
    ap.add_argument("--pretrain-steps", type=int, default=3_000)
    ap.add_argument("--eval-episodes", type=int, default=5)
    ap.add_argument("--scenarios", nargs="*", default=list(FAMILIES))
    ap.add_argument("--methods", nargs="*", default=list(METHODS))
    ap.add_argument("--action-base", choices=("none", "idm"), default="idm",
                    help="the methods' action layout (config action_base): 'idm' = corrections "
                         "to idm's command (residual), 'none' = the command itself")
    ap.add_argument("--rl-lr-scale", type=float, default=1.0,
                    help="scale of the actor's and critics' learning rates after the warm "
                         "start (recorded; 1 = the method's own)")
    ap.add_argument("--idm-only", action="store_true",
                    help="only compute (and cache in RUNS) idm's reference per scenario")
    ap.add_argument("--merge", type=Path, nargs="*", default=None,
                    help="only merge these learned_driving.json files (runs made in parallel "
                         "processes) into OUT and plot")
    ap.add_argument("--markdown", action="store_true",
                    help="only print the docs' tables from OUT/learned_driving.json")
    args = ap.parse_args()
    if args.markdown:
        print(markdown(json.loads((args.out / "learned_driving.json").read_text())), end="")
        return
    if args.merge:
        merged = [json.loads(p.read_text()) for p in args.merge]
        payload = {**{k: v for k, v in merged[0].items() if k != "runs"},
                   "runs": [r for m in merged for r in m["runs"]]}
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "learned_driving.json").write_text(json.dumps(payload, indent=1))
        plot(payload["runs"], args.out / "learned_driving.png")
        return
    from rarl_safe.commands.train import DEFAULT_STEPS

    seeds = [EVAL_SEED_BASE + k for k in range(args.eval_episodes)]
    out_json = args.out / "learned_driving.json"
    done: dict[str, Any] = json.loads(out_json.read_text()) if out_json.exists() else {}
    results: list[dict[str, Any]] = done.get("runs", [])
    have = {(r["scenario"], r["method"], r["steps"], r.get("action_base", "none"),
             r.get("rl_lr_scale", 1.0)) for r in results}
    t0 = time.perf_counter()
    for scenario in args.scenarios:
        cache = args.runs / f"idm__{scenario}__{args.eval_episodes}.json"
        if args.idm_only:
            ref = RunSpec(method="mappo", scenario=scenario, demand="medium", shield=False,
                          seed=0, total_env_steps=1, eval_every_steps=1,
                          eval_episodes=args.eval_episodes, eval_seed_base=EVAL_SEED_BASE)
            idm_reference(ref, seeds, cache)
            continue
        pre_dir = args.runs / f"pretrain__{scenario}"
        if not (pre_dir / "pretrain.json").exists():
            pretrain(PretrainSpec(scenario=scenario, steps=args.pretrain_steps), pre_dir)
        pre = json.loads((pre_dir / "pretrain.json").read_text())
        idm: dict[str, Any] | None = None
        for method in args.methods:
            steps = args.steps if args.steps is not None else DEFAULT_STEPS[method]
            if (scenario, method, steps, args.action_base, args.rl_lr_scale) in have:
                continue
            overrides: dict[str, Any] = {"action_base": args.action_base}
            if args.rl_lr_scale != 1.0:
                base_cfg = method_config(RunSpec(method, scenario, "medium", False, 0, 1, 1, 1))
                for name in ("lr_actor", "lr_critic", "lr"):
                    if hasattr(base_cfg, name):
                        overrides[name] = getattr(base_cfg, name) * args.rl_lr_scale
            spec = RunSpec(method=method, scenario=scenario, demand="medium", shield=False,
                           seed=0, total_env_steps=steps, eval_every_steps=steps,
                           eval_episodes=args.eval_episodes, eval_seed_base=EVAL_SEED_BASE,
                           init=str(pre_dir), config_overrides=overrides)
            t1 = time.perf_counter()
            res = train_run(spec, args.runs / spec.run_id())
            ev = _per_episode_means(res["evaluations"][-1])
            if idm is None:
                idm = idm_reference(spec, seeds, cache)
            limit = res["config"]["cost_limit"]
            results.append({"scenario": scenario, "method": method, "steps": steps,
                            "action_base": args.action_base,
                            "rl_lr_scale": args.rl_lr_scale,
                            "init": "pretrain (idm expert, DAgger)",
                            "warm_start": res.get("warm_start"), "wall_s":
                            time.perf_counter() - t1, "cost_limit": limit, "final": ev,
                            "idm": idm, "pretrain_clone": pre["clone"],
                            "pretrain_expert": pre["expert"],
                            "targets": targets(scenario, method, ev, idm, res["train_log"],
                                               limit),
                            "train_log": res["train_log"]})
            print(scenario, method, json.dumps(results[-1]["targets"]), flush=True)
            payload = {"seeds": seeds, "demand": "medium", "shield": False,
                       "wall_s_this_call": time.perf_counter() - t0, "runs": results}
            args.out.mkdir(parents=True, exist_ok=True)
            tmp = out_json.with_suffix(".tmp")
            tmp.write_text(json.dumps(payload, indent=1))
            tmp.replace(out_json)
            plot(results, args.out / "learned_driving.png")


if __name__ == "__main__":
    main()

"""Proposal or executed action: how far the shield moves what an on-policy learner would
learn from (docs/learners/index.md, "What the learner sees with the shield").

One shielded episode per policy (highway-merge-v0, medium, seed 30_000): an untrained MAPPO
policy and the behaviour-cloned one of a ``rarl-safe pretrain`` directory (``--init``). Per
policy: the share of agent-steps the shield changed, the mean |executed - proposed|
acceleration on those, and the mean log-likelihood gap ``log pi(proposed) - log pi(executed)``
of the policy's own Gaussian on the changed steps: learning from the executed action feeds
the gradient with actions of that (log) likelihood under the policy that "sampled" them,
which the on-policy estimator assumes were drawn from it.

Usage: ``python benchmarks/learn_from.py --init DIR --out docs/learners/learn_from.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from rarl_safe.learners.rollout import Collector, build_env
from rarl_safe.learners.run import RunSpec, make_algorithm, method_config
from rarl_safe.learners.warmstart import load_demos, warm_start

SEED = 30_000


def measure(algo: Any, episode_s: float) -> dict[str, float]:
    env = build_env("highway-merge-v0", demand="medium", seed=SEED, shield=True,
                    action_type="continuous", episode_s=episode_s, av_share=0.3,
                    intervention_cost=0.1)
    col = Collector(env, np.random.default_rng(SEED), learn_from="executed", cost_limit=0.0)
    col.obs, col.infos = env.reset(seed=SEED)
    col.running = bool(env.agents)
    n = changed = 0
    delta: list[float] = []
    gap: list[float] = []
    while col.running:
        tr, _ = col.step(lambda b: algo.act(b, deterministic=False), 0)
        if tr is None:
            continue
        n += len(tr)
        rows = np.flatnonzero(tr.intervened)
        changed += len(rows)
        if len(rows):
            delta += np.abs(tr.actions[rows, 0] - tr.proposed[rows, 0]).tolist()
            with torch.no_grad():
                x = torch.from_numpy(algo.obs_norm(tr.batch.obs[rows]))
                dist = algo.actor.dist_from_features(algo.actor.features(x))
                lp = [algo.actor.log_prob(dist, torch.from_numpy(
                    algo.to_norm_action(a[rows]).astype(np.float32))).numpy()
                    for a in (tr.proposed, tr.actions)]
            gap += (lp[0] - lp[1]).tolist()
    env.close()
    return {"agent_steps": float(n), "intervention_rate": changed / max(n, 1),
            "mean_abs_delta_accel_mps2": float(np.mean(delta)) if delta else 0.0,
            "mean_loglik_gap": float(np.mean(gap)) if gap else 0.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--init", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--episode-s", type=float, default=60.0)
    args = ap.parse_args()
    spec = RunSpec("mappo", "highway-merge-v0", "medium", True, 0, 1, 1, 1)
    out: dict[str, Any] = {"seed": SEED, "episode_s": args.episode_s}
    for name in ("untrained", "cloned"):
        env = build_env("highway-merge-v0", demand="medium", seed=SEED, shield=True,
                        action_type="continuous", episode_s=args.episode_s, av_share=0.3,
                        intervention_cost=0.1)
        algo = make_algorithm(spec, method_config(spec), env, 0)
        env.close()
        if name == "cloned":
            warm_start(algo, load_demos(args.init))
        out[name] = measure(algo, args.episode_s)
        print(name, json.dumps(out[name]), flush=True)
    args.out.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()

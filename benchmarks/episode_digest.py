"""Full-episode digests of training, every method, shield on and off: the same-seed check that
a change of the hot path left the outputs bit for bit as they were.

For every method and shield setting a one-process trainer (:class:`rarl_safe.learners.run.
Trainer`, shipped config, seed 0) runs one whole training episode of ``--episode-s``
simulated seconds on medium-demand ``highway-merge-v0`` with the updates that fall in it,
and every transition's arrays (observations, centralised states, risk, keys, proposed and
executed actions, rewards, reward terms, costs, barrier values, interventions, context
labels, next observations, terminations) are fed as raw bytes into one SHA-256 per row;
the learner's parameters after the episode are hashed too. Only the public trainer API is
used, so the same script runs against an older build (``PYTHONPATH`` pointing at its
checkout) and the two JSON files compare key by key.

Usage: python benchmarks/episode_digest.py [--episode-s 30] [--av-share 0.3] [--out FILE]
       [--methods ...] [--compare OTHER.json]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from rarl_safe.learners import METHODS
from rarl_safe.learners.run import RunSpec, Trainer

SCENARIO, DEMAND, SEED = "highway-merge-v0", "medium", 0
FIELDS = ("obs", "state", "risk", "keys", "proposed", "actions", "rewards", "reward_terms",
          "costs", "barrier_m", "intervened", "context", "next_obs", "next_state",
          "next_risk", "terminated", "truncated")


def _value(tr: Any, name: str) -> Any:
    if name in ("obs", "state", "risk", "keys"):
        return getattr(tr.batch, name)
    return getattr(tr, name)


def _feed(h: Any, arr: Any) -> None:
    a = np.ascontiguousarray(np.asarray(arr))
    h.update(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())


def _feed_tree(h: Any, prefix: str, tree: Any) -> None:
    """Every tensor of a state dict, in key order (optimiser step counts included)."""
    if isinstance(tree, dict):
        for k in sorted(tree, key=str):
            _feed_tree(h, f"{prefix}.{k}", tree[k])
    elif isinstance(tree, list | tuple):
        for i, v in enumerate(tree):
            _feed_tree(h, f"{prefix}.{i}", v)
    elif isinstance(tree, torch.Tensor):
        h.update(prefix.encode())
        _feed(h, tree.detach().cpu().numpy())


def digest_run(method: str, shield: bool, episode_s: float, av_share: float,
               tmp: Path) -> dict[str, Any]:
    spec = RunSpec(method=method, scenario=SCENARIO, demand=DEMAND, shield=shield, seed=SEED,
                   total_env_steps=10**9, eval_every_steps=10**9, eval_episodes=1,
                   episode_s=episode_s, av_share=av_share)
    tr = Trainer(spec, tmp / f"{method}-{shield}", None)
    per_field = {f: hashlib.sha256() for f in FIELDS}
    steps = agent_rows = 0
    try:
        end = None
        while end is None:
            t, end = tr.collector.step(tr.algo.act, steps + 1)
            if t is None:
                continue
            steps += 1
            agent_rows += len(t)
            for f in FIELDS:
                _feed(per_field[f], _value(t, f))
            tr.algo.record(t)
            tr.update_while_ready()
        params = hashlib.sha256()
        _feed_tree(params, "", tr.algo.state_dict())
    finally:
        tr.close()
    out = {f: h.hexdigest()[:16] for f, h in per_field.items()}
    return {"method": method, "shield": shield, "steps": steps, "agent_rows": agent_rows,
            "updates": tr.st.updates, "params": params.hexdigest()[:16], **out}


def compare(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """The (method, shield, field) entries that differ between two digest files."""
    diffs = []
    rows_b = {(r["method"], r["shield"]): r for r in b["results"]}
    for r in a["results"]:
        other = rows_b.get((r["method"], r["shield"]))
        if other is None:
            diffs.append(f"{r['method']} shield={r['shield']}: missing")
            continue
        diffs += [f"{r['method']} shield={r['shield']}: {k}" for k in r
                  if k not in ("method", "shield") and r[k] != other.get(k)]
    return diffs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episode-s", type=float, default=30.0)
    ap.add_argument("--av-share", type=float, default=0.3)
    ap.add_argument("--methods", nargs="*", default=list(METHODS))
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--compare", type=Path, default=None,
                    help="another digest file: print the entries that differ, exit 1 if any")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="rarl_dg_") as tmp:
        for method in a.methods:
            for shield in (False, True):
                r = digest_run(method, shield, a.episode_s, a.av_share, Path(tmp))
                rows.append(r)
                print(f"{method:8s} shield={'on ' if shield else 'off'} steps {r['steps']} "
                      f"rows {r['agent_rows']} updates {r['updates']} obs {r['obs']} "
                      f"params {r['params']}", flush=True)
    out = {"scenario": SCENARIO, "demand": DEMAND, "seed": SEED, "episode_s": a.episode_s,
           "av_share": a.av_share, "results": rows}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = a.out.with_name(f".{a.out.name}.tmp")
    tmp_path.write_text(json.dumps(out, indent=1))
    os.replace(tmp_path, a.out)
    print(f"wrote {a.out}")
    if a.compare is not None:
        diffs = compare(out, json.loads(a.compare.read_text()))
        print("\n".join(diffs) if diffs else "identical")
        sys.exit(1 if diffs else 0)


if __name__ == "__main__":
    main()

"""Digests of the bare environment's outputs on every scenario: the same-seed check of the
world/env layer (bridge scene, observations, rewards, costs, infos) where
``benchmarks/episode_digest.py`` covers training on ``highway-merge-v0`` only.

For every scenario one episode of ``--episode-s`` simulated seconds (seed 0, medium demand,
AV share 0.5): the agents drive the reference IDM of the world's scene with seeded random
lane-change requests; every step's observations, rewards, terminations, truncations and
infos (reward terms, costs, context, flags), in agent order, and the scene's relation arrays
are fed as raw bytes into one SHA-256 per scenario. Only the public API is used, so the same
script runs against an older build (``PYTHONPATH`` at its checkout) and the JSON files
compare key by key.

Usage: python benchmarks/env_digest.py --out FILE [--episode-s 40] [--compare OTHER.json]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from scenarios import make
from scenarios.sumo.reference import idm_accel

SEED, DEMAND, AV_SHARE = 0, "medium", 0.5
SCENE_FIELDS = ("speed_mps", "lane_pos_m", "pairs", "gap_m", "pair_kind", "lat_pairs",
                "lat_side", "lat_role", "lat_gap_m", "conflicts", "conflict_ego_dist_m",
                "conflict_foe_dist_m", "conflict_ego_yields", "context")


def _feed(h: Any, value: Any) -> None:
    a = np.ascontiguousarray(np.asarray(value))
    h.update(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())


def digest(sid: str, episode_s: float) -> dict[str, Any]:
    env = make(sid, demand=DEMAND, av_share=AV_SHARE, seed=SEED, episode_s=episode_s)
    rng = np.random.default_rng(SEED)
    h_obs, h_rest, h_scene = hashlib.sha256(), hashlib.sha256(), hashlib.sha256()
    steps = rows = 0
    try:
        obs, infos = env.reset(seed=SEED)
        while env.agents:
            sc = env.world.scene
            assert sc is not None
            acc = idm_accel(sc, 30.0 if env.spec.family == "highway-merge" else 13.0)
            idx = sc.index()
            lc = rng.choice([-1.0, 0.0, 1.0], len(env.agents), p=[0.02, 0.96, 0.02])
            actions = {a: np.array([acc[idx[a]], lc[k]], dtype=np.float32)
                       for k, a in enumerate(env.agents)}
            obs, rew, term, trunc, infos = env.step(actions)
            for a in obs:
                h_obs.update(a.encode())
                _feed(h_obs, obs[a])
                h_rest.update(json.dumps([a, rew[a], term[a], trunc[a], infos[a]],
                                         sort_keys=True).encode())
            sc = env.world.scene
            if sc is not None:
                for name in SCENE_FIELDS:
                    _feed(h_scene, getattr(sc, name))
            steps += 1
            rows += len(obs)
    finally:
        env.close()
    return {"scenario": sid, "steps": steps, "agent_rows": rows,
            "obs": h_obs.hexdigest()[:16], "rewards_infos": h_rest.hexdigest()[:16],
            "scene": h_scene.hexdigest()[:16]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episode-s", type=float, default=40.0)
    ap.add_argument("--scenarios", nargs="+",
                    default=["highway-merge-v0", "intersection-v0", "roundabout-v0"])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--compare", type=Path, default=None)
    args = ap.parse_args()
    results = []
    for sid in args.scenarios:
        r = digest(sid, args.episode_s)
        print(" ".join(f"{k} {v}" for k, v in r.items()), flush=True)
        results.append(r)
    out = {"seed": SEED, "demand": DEMAND, "av_share": AV_SHARE, "episode_s": args.episode_s,
           "results": results}
    tmp = args.out.with_suffix(args.out.suffix + ".tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    tmp.replace(args.out)
    print(f"wrote {args.out}")
    if args.compare is not None:
        other = {r["scenario"]: r for r in json.loads(args.compare.read_text())["results"]}
        diff = [(r["scenario"], k) for r in results for k, v in r.items()
                if other.get(r["scenario"], {}).get(k) != v]
        print("identical" if not diff else f"DIFFERENT: {diff}")
        sys.exit(1 if diff else 0)


if __name__ == "__main__":
    main()

"""highway-env behind the shield: highway-v0, merge-v0, roundabout-v0 and intersection-v1 with
highway-env's own IDM ego (IDM + MOBIL) and a random agent, with and without the shield over
the same seeds; highway-env's ``crashed`` flag is the ground truth.

Writes benchmarks/results/shield_highway_env.json (atomically) and prints a table.
Usage: python benchmarks/shield_highway_env.py [--seeds 0 1] [--envs ...] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from rarl_safe.shielded_sumo.run.report import clean, write_atomic
from rarl_safe.wrappers.highway_env import make_highway

ENVS = ("highway-v0", "merge-v0", "roundabout-v0", "intersection-v1")
AGENTS = ("idm", "random")


def episode(env_id: str, agent: str, shield: bool, seed: int,
            config: dict[str, Any] | None, max_steps: int) -> dict[str, Any]:
    """One episode of at most ``max_steps`` policy steps (merge-v0 never truncates: a
    stopped ego would run for ever); the random agent's actions come from the action space
    seeded with ``seed``, so both runs of a seed start from the same state and the same action
    stream."""
    env = make_highway(env_id, shield=shield, ego_idm=agent == "idm", seed=seed, config=config)
    try:
        env.reset(seed=seed)
        env.action_space.seed(seed)  # after reset: highway-env rebuilds its spaces there
        steps = frames = changed = refused = proposed = fallback = 0
        crashed = done = False
        speed_sum = 0.0
        while not done and steps < max_steps:
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            sh = info["shield"]
            steps += 1
            frames += sh["frames"]
            changed += sh["intervened_frames"]
            refused += sh["lane_changes_refused"]
            proposed += sh["lane_changes_proposed"]
            fallback += sh["fallback_frames"]
            speed_sum += float(info.get("speed", 0.0))
            crashed |= bool(info.get("crashed", False))
            done = terminated or truncated
        return {"env": env_id, "agent": agent, "shield": shield, "seed": seed, "steps": steps,
                "crashed": crashed, "capped": not done, "frames": frames,
                "intervention_rate": changed / frames if frames else 0.0,
                "lane_changes_refused": refused, "lane_changes_proposed": proposed,
                "fallback_frames": fallback, "mean_speed_mps": speed_sum / max(steps, 1)}
    finally:
        env.close()


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--envs", nargs="+", default=list(ENVS))
    parser.add_argument("--agents", nargs="+", default=list(AGENTS))
    parser.add_argument("--highway-duration", type=int, default=15,
                        help="highway-v0 episode length [policy steps] (its default is 40)")
    parser.add_argument("--max-steps", type=int, default=30,
                        help="policy steps at most per episode")
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).parent / "results" / "shield_highway_env.json")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    runs = []
    summary: dict[str, dict[str, Any]] = {}
    print("| env | agent | crashes with shield | crashes without | episodes | intervention "
          "rate | mean speed m/s (shield / none) |")
    print("|---|---|---|---|---|---|---|")
    for env_id in args.envs:
        config = {"duration": args.highway_duration} if env_id == "highway-v0" else None
        for agent in args.agents:
            got = {True: [], False: []}  # type: dict[bool, list[dict[str, Any]]]
            for seed in args.seeds:
                for shield in (True, False):
                    res = episode(env_id, agent, shield, seed, config, args.max_steps)
                    got[shield].append(res)
                    runs.append(res)
            sh, un = got[True], got[False]
            row = {
                "episodes": len(sh),
                "crashes_shielded": sum(r["crashed"] for r in sh),
                "crashes_unshielded": sum(r["crashed"] for r in un),
                "intervention_rate": sum(r["intervention_rate"] for r in sh) / len(sh),
                "mean_speed_shielded_mps": sum(r["mean_speed_mps"] for r in sh) / len(sh),
                "mean_speed_unshielded_mps": sum(r["mean_speed_mps"] for r in un) / len(un),
            }
            summary[f"{env_id}/{agent}"] = row
            print(f"| `{env_id}` | {agent} | {row['crashes_shielded']} | "
                  f"{row['crashes_unshielded']} | {row['episodes']} | "
                  f"{100 * row['intervention_rate']:.0f} % | "
                  f"{row['mean_speed_shielded_mps']:.1f} / "
                  f"{row['mean_speed_unshielded_mps']:.1f} |", flush=True)
            # after every row, so that an interrupted run keeps what it measured
            doc = _document(args, summary, runs, start, complete=False)
            write_atomic(args.out, json.dumps(clean(doc), indent=2) + "\n")
    doc = _document(args, summary, runs, start, complete=True)
    write_atomic(args.out, json.dumps(clean(doc), indent=2) + "\n")
    print(f"wrote {args.out}")
    return doc


def _document(args: argparse.Namespace, summary: dict[str, Any], runs: list[dict[str, Any]],
              start: float, complete: bool) -> dict[str, Any]:
    return {"seeds": args.seeds, "highway_duration": args.highway_duration,
            "max_steps": args.max_steps,
            "complete": complete, "summary": summary, "runs": runs,
            "crashes_shielded": sum(r["crashed"] for r in runs if r["shield"]),
            "crashes_unshielded": sum(r["crashed"] for r in runs if not r["shield"]),
            "wall_s": time.perf_counter() - start}


if __name__ == "__main__":
    main()

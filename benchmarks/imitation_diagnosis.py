"""Why a behaviour-cloned policy does not drive like idm: a measurement
(docs/learners/imitation.md, "Diagnosis").

Per scenario family (medium demand, shield off) the ``idm`` expert drives ``--episodes``
episodes of ``--episode-s`` s (seeds 30 000 + k, apart from training and evaluation seeds).
At every agent-step the script records the expert's label (acceleration clipped to the env's
[-6, 3] m/s², lane change) and asks whether the learner's observation determines it:

* ``recon_obs_limit``: IDM recomputed from the observation's own columns (speed, gap and speed
  of the nearest vehicle leader, gap of the nearest virtual obstacle at speed 0) with the
  *true* lane speed limit as desired speed (the limit is not an observation column);
* ``recon_obs_const``: the same with one constant desired speed (the network's highest
  limit): what a policy that cannot see the limit could at best do;
  (a leader at or beyond the observation range, 100 m, reads as none);
* ``recon_all_pairs``: IDM over every leader row of the scene with the true limit (= the
  label up to the clip; a check of the reconstruction itself);

and reports the share of agent-steps whose reconstruction misses the label by more than
0.5 m/s², the mean absolute error, and where the misses are (junction lanes, a virtual
obstacle binding, the binding row not among the two observed ones, the binding leader
beyond the observation range). Lane changes: the share
of agent-steps with a nonzero label and how many of those are MOBIL's or the route's
(strategic, from SUMO's lane-change state: not in the observation).

Then the behaviour cloning of ``rarl-safe pretrain`` (``warm_start``, 20 epochs) is fitted
on the first ``1 - holdout`` of the rows and judged on the rest: the clone's deterministic
mean action against the label (error quantiles in m/s², lane-change agreement at the env's
0.5 threshold).

Usage: ``python benchmarks/imitation_diagnosis.py --out docs/learners`` (writes
``imitation_diagnosis.json``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.controllers.python_models import lane_speed_limits
from rarl_safe.learners.base import ActOutput, AgentBatch
from rarl_safe.learners.expert import ExpertPolicy
from rarl_safe.learners.rollout import Collector, build_env
from scenarios.sumo.reference import A_MIN, IDM_A, IDM_B, IDM_S0, IDM_T, mobil_lane_change

FAMILIES = ("highway-merge-v0", "intersection-v0", "roundabout-v0")
SEED_BASE = 30_000
MISS_MPS2 = 0.5


def idm_rows(v: np.ndarray, v0: np.ndarray, gap: np.ndarray | None,
             v_lead: np.ndarray | None) -> np.ndarray:
    """Elementwise IDM (free road where ``gap`` is None or NaN)."""
    free = IDM_A * (1.0 - (v / np.maximum(v0, 0.1)) ** 4)
    if gap is None or v_lead is None:
        return free
    brake = v * (v - v_lead) / (2 * np.sqrt(IDM_A * IDM_B))
    s_star = IDM_S0 + np.maximum(0.0, v * IDM_T + brake)
    gap_ok = np.maximum(np.nan_to_num(gap), 0.1)
    inter = np.where(np.isnan(gap), 0.0, IDM_A * (s_star / gap_ok) ** 2)
    return free - inter


class _Recorder:
    """Drives with the expert and records, per agent-step, labels and reconstructions."""

    def __init__(self, expert: ExpertPolicy, cap_m: float, v_const: float) -> None:
        self.expert, self.cap, self.v_const = expert, cap_m, v_const
        self.rows: dict[str, list[Any]] = {}

    def __call__(self, batch: AgentBatch) -> ActOutput:
        accel, lc = self.expert.label(batch)
        world = self.expert.inner.world
        sc = world.scene
        index = sc.index()
        idx = np.array([index[a] for a in batch.ids], dtype=np.int64)
        obs = np.asarray(batch.obs, dtype=float)
        v = obs[:, 0]
        limit = lane_speed_limits(sc, world)[idx]
        has_lead = obs[:, 7] < self.cap - 1e-6
        has_obst = obs[:, 9] < self.cap - 1e-6
        lead_gap = np.where(has_lead, obs[:, 7], np.nan)
        obst_gap = np.where(has_obst, obs[:, 9], np.nan)

        def recon(v0: np.ndarray) -> np.ndarray:
            a = np.minimum(idm_rows(v, v0, lead_gap, obs[:, 8]),
                           idm_rows(v, v0, obst_gap, np.zeros_like(v)))
            return np.clip(np.clip(a, A_MIN, IDM_A), -6.0, 3.0)

        # IDM over every leader row (the controller's own computation), and which row binds
        all_pairs = idm_rows(v, limit, None, None)
        binding_kind = np.full(len(idx), -1)
        binding_observed = np.ones(len(idx), dtype=bool)
        binding_beyond = np.zeros(len(idx), dtype=bool)
        if sc.pairs.size:
            pos = {int(i): r for r, i in enumerate(idx)}
            for m, (f, lead) in enumerate(sc.pairs.tolist()):
                r = pos.get(f)
                if r is None:
                    continue
                vl = 0.0 if lead < 0 else float(sc.speed_mps[lead])
                a = float(idm_rows(v[r:r + 1], limit[r:r + 1], np.array([sc.gap_m[m]]),
                                   np.array([vl]))[0])
                if a < all_pairs[r]:
                    all_pairs[r] = a
                    binding_kind[r] = int(sc.pair_kind[m])
                    observed_gap = obs[r, 7] if lead >= 0 else obs[r, 9]
                    binding_observed[r] = abs(min(sc.gap_m[m], self.cap) - observed_gap) < 1e-3
                    binding_beyond[r] = sc.gap_m[m] >= self.cap
        all_pairs = np.clip(np.clip(all_pairs, A_MIN, IDM_A), -6.0, 3.0)
        mobil = mobil_lane_change(sc, lane_speed_limits(sc, world), None)[idx]
        for name, val in (("label", accel), ("lc", lc), ("mobil_lc", mobil),
                          ("recon_obs_limit", recon(limit)),
                          ("recon_obs_const", recon(np.full_like(v, self.v_const))),
                          ("recon_all_pairs", all_pairs), ("limit", limit),
                          ("in_junction", obs[:, 6]), ("binding_kind", binding_kind),
                          ("binding_observed", binding_observed),
                          ("binding_beyond_range", binding_beyond)):
            self.rows.setdefault(name, []).append(np.asarray(val))
        return ActOutput(self.expert.encode(accel, lc))


def _miss(err: np.ndarray) -> dict[str, float]:
    e = np.abs(err)
    return {"share_over_0.5_mps2": float(np.mean(e > MISS_MPS2)) if len(e) else float("nan"),
            "mae_mps2": float(np.mean(e)) if len(e) else float("nan"), "rows": len(e)}


def diagnose(scenario: str, episodes: int, episode_s: float) -> dict[str, Any]:
    from rarl_safe.learners.imitation import _collect
    from rarl_safe.learners.run import RunSpec, make_algorithm, method_config
    from rarl_safe.learners.warmstart import Demos, warm_start
    from scenarios.registry import get_spec
    from scenarios.sumo.netinfo import load_netinfo

    v_const = float(max(load_netinfo(get_spec(scenario).net_file).lane_speed_mps.values()))
    env = build_env(scenario, demand="medium", seed=SEED_BASE, shield=False,
                    action_type="continuous", episode_s=episode_s, av_share=0.3,
                    intervention_cost=0.0)
    expert = ExpertPolicy("idm", env)
    rec = _Recorder(expert, 100.0, v_const)
    demo_rows: dict[str, list[np.ndarray]] = {}
    t0 = time.perf_counter()

    class _Labelled:
        """The recorder as ``_collect``'s behaviour (labels = the expert's)."""

        labels = np.zeros((0, 2))

        def __call__(self, batch: AgentBatch) -> ActOutput:
            out = rec(batch)
            self.labels = np.stack([rec.rows["label"][-1], rec.rows["lc"][-1].astype(float)], 1)
            return out

    steps = round(episode_s / 0.1)
    for k in range(episodes):
        col = Collector(env, np.random.default_rng(SEED_BASE + k), learn_from="proposed",
                        cost_limit=0.0)
        col.obs, col.infos = env.reset(seed=SEED_BASE + k)
        col.running, col.episode = bool(env.agents), 1
        _collect(col, _Labelled(), expert, steps, k * steps, demo_rows)  # type: ignore[arg-type]
    env.close()
    r = {k: np.concatenate(v) for k, v in rec.rows.items()}
    lab = r["label"]
    junction = r["in_junction"] > 0.5
    virtual = r["binding_kind"] > 0
    out: dict[str, Any] = {"scenario": scenario, "agent_steps": len(lab),
                           "collect_wall_s": time.perf_counter() - t0,
                           "lane_limits_mps": sorted({round(float(x), 2) for x in r["limit"]})}
    for name in ("recon_obs_limit", "recon_obs_const", "recon_all_pairs"):
        err = r[name] - lab
        out[name] = {"all": _miss(err), "junction_lanes": _miss(err[junction]),
                     "normal_lanes": _miss(err[~junction]),
                     "virtual_obstacle_binds": _miss(err[virtual]),
                     "binding_row_not_observed": _miss(err[~r["binding_observed"]]),
                     "binding_leader_beyond_range": _miss(err[r["binding_beyond_range"]])}
    out["share_binding_row_not_observed"] = float(np.mean(~r["binding_observed"]))
    out["share_binding_leader_beyond_range"] = float(np.mean(r["binding_beyond_range"]))
    out["share_virtual_obstacle_binds"] = float(np.mean(virtual))
    out["share_limit_below_max"] = float(np.mean(r["limit"] < v_const - 1e-6))
    nz = r["lc"] != 0
    out["lane_change"] = {"share_nonzero": float(np.mean(nz)),
                          "of_which_mobil": float(np.mean(r["mobil_lc"][nz] != 0)) if nz.any()
                          else float("nan"),
                          "of_which_strategic_only": float(np.mean(r["mobil_lc"][nz] == 0))
                          if nz.any() else float("nan")}
    # behaviour cloning as pretrain does it, judged on held-out rows (the last episode)
    demos = Demos(**{k: np.concatenate(v) for k, v in demo_rows.items()})
    n_fit = int(np.sum(demos.step < (episodes - 1) * steps)) if episodes > 1 else len(demos.obs)
    fit = Demos(**{k: v[:n_fit] for k, v in demos.__dict__.items()})
    run = RunSpec("mappo", scenario, "medium", False, 0, 1, 1, 1)
    env2 = build_env(scenario, demand="medium", seed=0, shield=False, action_type="continuous",
                     episode_s=1.0, av_share=0.3, intervention_cost=0.0)
    clone = make_algorithm(run, method_config(run), env2, 0)
    env2.close()
    warm_start(clone, fit)
    held = slice(n_fit, None) if n_fit < len(demos.obs) else slice(0, None)
    obs, label = demos.obs[held], demos.action[held]
    pred = clone.act(AgentBatch(obs, obs, np.zeros(len(obs)), np.zeros(len(obs), np.int64),
                                np.zeros(len(obs)), ids=()), deterministic=True).actions
    a_err = np.clip(pred[:, 0], -6, 3) - label[:, 0]
    lc_pred = np.where(pred[:, 1] > 0.5, 1, np.where(pred[:, 1] < -0.5, -1, 0))
    lc_true = label[:, 1].astype(int)
    j = obs[:, 6] > 0.5
    out["bc_heldout"] = {
        "fit_rows": n_fit, "heldout_rows": len(obs),
        "accel": {**_miss(a_err), "abs_err_q50_q90_q99": [float(q) for q in np.quantile(
            np.abs(a_err), [0.5, 0.9, 0.99])], "bias_mps2": float(np.mean(a_err))},
        "accel_when_label_brakes_below_-1": _miss(a_err[label[:, 0] < -1.0]),
        "accel_junction_lanes": _miss(a_err[j]),
        "lane_change_label_nonzero_matched": float(np.mean(lc_pred[lc_true != 0]
                                                           == lc_true[lc_true != 0]))
        if (lc_true != 0).any() else float("nan"),
        "lane_change_spurious_share": float(np.mean(lc_pred[lc_true == 0] != 0)),
    }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--scenarios", nargs="*", default=list(FAMILIES))
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--episode-s", type=float, default=90.0)
    args = ap.parse_args()
    path = args.out / "imitation_diagnosis.json"
    done = json.loads(path.read_text()) if path.exists() else {"runs": []}
    runs = [r for r in done["runs"] if r["scenario"] not in args.scenarios]
    for scenario in args.scenarios:
        runs.append(diagnose(scenario, args.episodes, args.episode_s))
        print(json.dumps(runs[-1], indent=1), flush=True)
        payload = {"episodes": args.episodes, "episode_s": args.episode_s,
                   "seeds": [SEED_BASE + k for k in range(args.episodes)], "runs": runs}
        args.out.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(payload, indent=1))
        tmp.replace(path)


if __name__ == "__main__":
    main()

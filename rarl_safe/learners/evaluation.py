"""Periodic evaluation (contract C2): deterministic policy, shield on/off as in the run,
episode ``k`` seeded ``eval_seed_base + k`` (fixed, apart from the training seeds).

Metrics (one dict per evaluation; docs/learners/index.md):

* ``return_mean`` / ``return_std`` / ``returns``: per episode, the mean over its agents of
  the agent's summed reward;
* ``cost_mean``: mean over episodes of the mean per-agent episode cost;
  ``constraint_violation_rate``: share of agent-episodes whose cost exceeds ``cost_limit``;
* ``collisions_total``: every collision SUMO reported (background contacts included),
  ``collisions_controlled``: those involving a controlled vehicle, ``collisions_at_fault``:
  a controlled vehicle at fault by :class:`rarl_safe.shielded_sumo.closed_loop.FaultJudge`'s rules;
* ``vehicle_km``: distance driven by all vehicles of the scene (for collisions per vehicle-km),
  summed over the environment's steps (the few SUMO steps the environment advances on its
  own while no controlled vehicle is present are not seen);
* ``throughput_veh_per_h``: mean over episodes of the vehicles per hour past the scenario's
  measurement edges (summed over edges), counted only after ``warmup_s`` (the window from the
  first step at or after ``warmup_s`` to the last step: an empty network's first minute
  would count its filling, not its flow; docs/learners/rewards.md checks that ``idm``'s
  count matches the inflow); ``mean_speed_mps``: mean over controlled vehicle-steps after
  ``warmup_s``; ``travel_time_s``: mean time an agent spent in the episode; collisions and
  costs count over the whole episode (every crash counts);
* ``per_episode``: the per-episode values of the keys above (same seeds for every policy);
* ``context_accuracy``: the context head's accuracy on the labelled agent-steps;
  ``context_label_counts``: those steps per true context (the majority-class rate is their
  maximum over their sum); ``context_recogniser_accuracy``: the dedicated recogniser's
  (:class:`rarl_safe.risk.context.ContextRecogniser`, fed the scene every step) accuracy on
  the scene's labelled (controlled) vehicle-steps of the same episodes (SUMO only);
* ``intervention_rate``: share of agent-steps the shield changed; ``fallback_steps``:
  agent-steps on the shield's fallback;
* ``deadlock_s``: seconds the network stood still (mean speed below 0.1 m/s for 60 s or
  longer), summed over episodes; ``vehicles_stuck_60s``: most vehicles at once that had stood
  for 60 s, over the episodes (:mod:`scenarios.sumo.deadlock`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rarl_safe.learners.base import Algorithm
from rarl_safe.learners.rollout import Collector, scenario_env
from rarl_safe.risk.context import ContextRecogniser
from rarl_safe.risk.context_features import CONTEXT_NAMES

N_CONTEXTS = len(CONTEXT_NAMES)


def evaluate(algo: Algorithm | Any, env: Any, *, episodes: int, seed_base: int,
             cost_limit: float, learn_from: str, warmup_s: float = 0.0,
             seeds: list[int] | None = None, recognise: bool = True) -> dict[str, Any]:
    """Run ``episodes`` evaluation episodes of ``algo`` (a learner or an
    :class:`~rarl_safe.learners.expert.ExpertPolicy`) on ``env`` (closed afterwards), episode
    ``k`` on seed ``seeds[k]`` (default ``seed_base + k``). ``recognise``: also score the
    dedicated context recogniser (about 0.9 ms per step, measured on the medium highway with
    ~50 vehicles: worth it for the evaluation whose figures are reported, not for every one)."""
    from rarl_safe.shielded_sumo.closed_loop import FaultJudge
    from scenarios.drivers import is_av_type

    returns: list[float] = []
    costs: list[float] = []
    agent_costs: list[float] = []
    tot = {"collisions_total": 0, "collisions_controlled": 0, "collisions_at_fault": 0,
           "fallback_steps": 0}
    vkm = speed_sum = 0.0
    speed_n = agent_steps = intervened = ctx_ok = ctx_n = 0
    throughput: list[float] = []
    alive_s: list[float] = []
    deadlock_s, stuck = 0.0, 0
    label_counts = np.zeros(N_CONTEXTS, dtype=np.int64)
    rec_ok = rec_n = 0
    inner = scenario_env(env)
    seed_list = list(seeds) if seeds is not None else [seed_base + k for k in range(episodes)]
    per_episode: dict[str, list[float]] = {"seed": [], "collisions_total": [],
                                           "collisions_at_fault": [], "mean_speed_mps": [],
                                           "throughput_veh_per_h": [], "cost_mean": [],
                                           "return_mean": []}
    try:
        for seed in seed_list:
            col = Collector(env, np.random.default_rng(0), learn_from=learn_from,
                            cost_limit=cost_limit)
            col.obs, col.infos = env.reset(seed=seed)
            window: list[tuple[float, int]] = []  # (time, loop count) at the window's ends
            ep_speed = ep_n = 0.0
            ep_coll = (tot["collisions_total"], tot["collisions_at_fault"])
            col.running = bool(env.agents)
            judge = FaultJudge()
            seen = 0
            steps_alive: dict[str, int] = {}
            recogniser = ContextRecogniser(dt_s=inner.world.dt) if (
                inner is not None and recognise) else None

            def act(batch: Any) -> Any:
                return algo.act(batch, deterministic=True)

            while col.running:
                agents, batch = col.batch()
                if inner is not None and inner.world.scene is not None:
                    sc = inner.world.scene
                    judge.observe(sc)
                    if recogniser is not None and len(sc.ids):
                        true = np.asarray(sc.context, dtype=np.int64)
                        said = np.argmax(recogniser.update(sc), axis=1)
                        rec_ok += int((said[true >= 0] == true[true >= 0]).sum())
                        rec_n += int((true >= 0).sum())
                    vkm += float(sc.speed_mps.sum()) * inner.world.dt / 1000.0
                    if inner.world.time_s >= warmup_s - 1e-9:
                        ep_speed += float(sc.speed_mps[sc.controlled].sum())
                        ep_n += int(sc.controlled.sum())
                        point = (inner.world.time_s, sum(inner.world.loop_counts().values()))
                        window = [window[0] if window else point, point]
                labels = np.array([int(col.infos.get(a, {}).get("context", -1))
                                   for a in agents], dtype=np.int64)
                if len(agents) and getattr(algo, "predicts_context", True):
                    pred = algo.predict_context(batch)
                    keep = labels >= 0
                    label_counts += np.bincount(labels[keep], minlength=N_CONTEXTS)[:N_CONTEXTS]
                    ctx_ok += int((pred[keep] == labels[keep]).sum())
                    ctx_n += int(keep.sum())
                tr, end = col.step(act, 0)
                for a in agents:
                    steps_alive[a] = steps_alive.get(a, 0) + 1
                if tr is not None:
                    agent_steps += len(tr)
                    intervened += int(tr.intervened.sum())
                    tot["fallback_steps"] += sum(
                        bool(col.infos.get(a, {}).get("shield_fallback", False))
                        for a in agents)
                if inner is not None:
                    events = inner.world.collisions.events
                    for ev in events[seen:]:
                        ctrl = {v for v, t in ((ev.collider, ev.collider_type),
                                               (ev.victim, ev.victim_type)) if is_av_type(t)}
                        verdict = judge.judge(ev, ctrl)
                        tot["collisions_total"] += 1
                        tot["collisions_controlled"] += int(ev.controlled_involved)
                        tot["collisions_at_fault"] += int(verdict["at_fault"] is not None)
                    seen = len(events)
                if end is not None:
                    if inner is not None:
                        deadlock_s += inner.world.deadlock.deadlock_s
                        stuck = max(stuck, inner.world.deadlock.vehicles_stuck_60s)
                    s = end["summary"]
                    returns.append(s["return_mean"])
                    costs.append(s["cost_mean"])
                    agent_costs += list(col.log.costs.values())
                    thr = end["env_stats"].get("throughput_vph", {})
                    if inner is not None and warmup_s > 0:
                        span = window[-1][0] - window[0][0] if window else 0.0
                        throughput.append((window[-1][1] - window[0][1]) * 3600.0 / span
                                          if span > 0 else 0.0)
                    else:
                        throughput.append(float(sum(thr.values())) if thr else 0.0)
                    speed_sum += ep_speed
                    speed_n += int(ep_n)
                    for key, value in (("seed", seed), ("return_mean", s["return_mean"]),
                                       ("cost_mean", s["cost_mean"]),
                                       ("throughput_veh_per_h", throughput[-1]),
                                       ("mean_speed_mps", ep_speed / ep_n if ep_n else 0.0),
                                       ("collisions_total",
                                        tot["collisions_total"] - ep_coll[0]),
                                       ("collisions_at_fault",
                                        tot["collisions_at_fault"] - ep_coll[1])):
                        per_episode[key].append(float(value))
            dt = col.spec.dt_s
            alive_s += [n * dt for n in steps_alive.values()]
    finally:
        env.close()
    r = np.array(returns or [0.0])
    return {
        "episodes": len(returns), "return_mean": float(r.mean()), "return_std": float(r.std()),
        "returns": [float(x) for x in returns], "cost_mean": float(np.mean(costs or [0.0])),
        "constraint_violation_rate": float(np.mean(np.array(agent_costs) > cost_limit))
        if agent_costs else 0.0,
        **tot, "vehicle_km": vkm,
        "throughput_veh_per_h": float(np.mean(throughput or [0.0])),
        "mean_speed_mps": speed_sum / speed_n if speed_n else 0.0,
        "travel_time_s": float(np.mean(alive_s)) if alive_s else 0.0,
        "context_accuracy": ctx_ok / ctx_n if ctx_n else float("nan"),
        "context_label_counts": [int(c) for c in label_counts],
        "context_recogniser_accuracy": rec_ok / rec_n if rec_n else float("nan"),
        "intervention_rate": intervened / agent_steps if agent_steps else 0.0,
        "warmup_s": warmup_s, "per_episode": per_episode,
        "deadlock_s": deadlock_s, "vehicles_stuck_60s": stuck,
    }

"""A trained run's policy outside its trainer: loading it (``rarl-safe evaluate``) and driving
the bridge scene with it as a controller (``rarl-safe shield --controller policy:RUN_DIR``).

:func:`load_trained` rebuilds the run's :class:`~rarl_safe.learners.run.RunSpec` and config
from ``RUN_DIR/result.json`` (or the checkpoint of an unfinished run) and loads the
learner's state from ``RUN_DIR/checkpoints/last.pt`` (written again when the run finishes).

:class:`PolicyController` implements :class:`rarl_safe.controllers.Controller`: per step it
observes the controlled vehicles as the learners' environment does
(:class:`scenarios.observe.Observer`, k = 6 neighbours within 100 m), appends each vehicle's
posterior risk (its own particle filter, as the shielded wrapper computes it) and lets the
policy act deterministically; discrete actions are decoded with the environment's levels.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.learners.base import AgentBatch, Algorithm
from rarl_safe.learners.rollout import centralised

DEFAULT_K_NEIGHBOURS = 6
DEFAULT_OBS_RANGE_M = 100.0


def load_trained(run_dir: Path) -> tuple[Any, Any, Algorithm]:
    """(RunSpec, config, learner with the run's last state) of ``run_dir``."""
    from rarl_safe.learners.run import (
        CHECKPOINT,
        RunSpec,
        load_checkpoint,
        make_algorithm,
        make_run_env,
        method_config,
    )

    run_dir = Path(run_dir)
    ck_path = run_dir / CHECKPOINT
    if not ck_path.exists():
        raise FileNotFoundError(f"{run_dir} holds no trained policy ({CHECKPOINT} missing): "
                                "is it a run directory of `rarl-safe train`?")
    ck = load_checkpoint(ck_path)
    result = run_dir / "result.json"
    spec_d = (json.loads(result.read_text())["spec"] if result.exists()
              else json.loads(ck["spec"]))
    spec = RunSpec(**spec_d)
    config = method_config(spec)
    env = make_run_env(spec, config, spec.seed)
    try:
        algo = make_algorithm(spec, config, env, spec.seed)
    finally:
        env.close()
    algo.load_state_dict(ck["algo"])
    return spec, config, algo


class PolicyController:
    """A trained run's policy as a ``rarl-safe shield`` controller (module docstring)."""

    def __init__(self, run_dir: str) -> None:
        self.name = f"policy:{run_dir}"
        self.spec, self.config, self.algo = load_trained(Path(run_dir))
        self._world: Any = None
        self._observer: Any = None
        self._filter: Any = None
        self._keys: dict[str, int] = {}
        self._odometer: dict[str, float] = {}

    def reset(self, world: Any, rng: np.random.Generator) -> None:
        from rarl_safe.shielded_sumo.closed_loop import shield_config_for
        from rarl_safe.shielded_sumo.safety_filter import SumoSafetyFilter
        from scenarios.observe import Observer

        self._world = world
        self._observer = Observer(world.net, DEFAULT_K_NEIGHBOURS, DEFAULT_OBS_RANGE_M)
        self._filter = SumoSafetyFilter(shield_config_for(world), world.spec.net_file,
                                        np.random.default_rng(rng.integers(0, 2**31 - 1)),
                                        shield=False)
        self._keys, self._odometer = {}, {}
        self._base: Any = None
        if self.config.action_base == "idm":  # the policy outputs corrections to idm
            from rarl_safe.controllers.python_models import IdmMobilController

            self._base = IdmMobilController()
            self._base.reset(world, np.random.default_rng(rng.integers(0, 2**31 - 1)))

    def __call__(self, scene: Any) -> tuple[np.ndarray, np.ndarray]:
        if self._world is None:
            raise RuntimeError("PolicyController.reset(world, rng) was not called")
        n = scene.n
        accel, lc = np.zeros(n), np.zeros(n, dtype=np.int64)
        risk_all = self._filter.update_risk(scene)
        ego = scene.controlled_idx
        if len(ego) == 0:
            return accel, lc
        obs = np.concatenate([self._observer.observe(scene, ego),
                              risk_all[ego, None].astype(np.float32)], axis=1).astype(np.float32)
        ids = tuple(scene.ids[int(i)] for i in ego)
        keys = np.array([self._keys.setdefault(v, len(self._keys)) for v in ids], dtype=np.int64)
        for v, i in zip(ids, ego.tolist(), strict=True):
            self._odometer[v] = self._odometer.get(v, 0.0) + float(scene.speed_mps[i]) * \
                self._world.dt
        order = np.array([self._odometer[v] for v in ids])
        batch = AgentBatch(obs, centralised(obs), risk_all[ego].astype(float), keys, order,
                           ids=ids)
        act = np.asarray(self.algo.act(batch, deterministic=True).actions)
        if act.ndim == 2:
            a_cmd, lc_val = act[:, 0], act[:, 1].astype(float)
        else:
            from scenarios.env import DEFAULT_ACCEL_LEVELS_MPS2

            levels = np.asarray(DEFAULT_ACCEL_LEVELS_MPS2)
            a_cmd, lc_val = levels[act // 3], (act % 3 - 1).astype(float)
        if self._base is not None:  # residual layout (rarl_safe/learners/residual.py)
            b_accel, b_lc = self._base(scene)
            a_cmd = np.clip(b_accel[ego] + a_cmd, -6.0, 3.0)
            lc_val = b_lc[ego] + lc_val
        accel[ego] = a_cmd
        lc[ego] = np.where(lc_val > 0.5, 1, np.where(lc_val < -0.5, -1, 0))
        return accel, lc


#: The evaluation keys of ``result.json`` that ``metrics.json`` reports (per-episode means).
METRIC_KEYS = ("episodes", "return_mean", "cost_mean", "constraint_violation_rate",
               "collisions_total", "collisions_controlled", "collisions_at_fault",
               "vehicle_km", "throughput_veh_per_h", "mean_speed_mps", "travel_time_s",
               "context_accuracy", "intervention_rate", "fallback_steps")


def _per_episode_means(ev: dict[str, Any]) -> dict[str, Any]:
    """The evaluation's counts as per-episode means (its rates and means stay as they are)."""
    n = max(int(ev["episodes"]), 1)
    out = {k: ev[k] for k in METRIC_KEYS if k in ev}
    for k in ("collisions_total", "collisions_controlled", "collisions_at_fault",
              "vehicle_km", "fallback_steps"):
        out[k] = float(ev[k]) / n
    out["per_episode"] = ev.get("per_episode", {})
    return out


def evaluate_run(run_dir: Path, *, scenario: str | None = None, demand: str | None = None,
                 seeds: list[int] | None = None, episodes: int = 5, shield: bool | None = None,
                 ) -> dict[str, Any]:
    """A trained run's policy and the ``idm`` controller on the same scenario, demand, shield
    setting and seeds (default: the run's, seeds ``eval_seed_base + k``); the metrics of
    :func:`rarl_safe.learners.evaluation.evaluate` as per-episode means, idm's under
    ``"idm"``."""
    import dataclasses as dc

    from rarl_safe.learners.evaluation import evaluate
    from rarl_safe.learners.expert import ExpertPolicy
    from rarl_safe.learners.run import eval_episode_s, make_run_env
    from rarl_safe.learners.toy import TOY_SCENARIO

    spec, config, algo = load_trained(run_dir)
    spec = dc.replace(spec, scenario=scenario or spec.scenario, demand=demand or spec.demand,
                      shield=spec.shield if shield is None else shield)
    seed_list = list(seeds) if seeds else [spec.eval_seed_base + k for k in range(episodes)]
    ep_s = eval_episode_s(spec)
    warmup = 0.0 if spec.scenario == TOY_SCENARIO else spec.eval_warmup_s
    out: dict[str, Any] = {"run_dir": str(run_dir), "method": spec.method,
                           "scenario": spec.scenario, "demand": spec.demand,
                           "shield": spec.shield, "seeds": seed_list, "episode_s": ep_s,
                           "warmup_s": warmup, "cost_limit": config.cost_limit}
    for name in ("policy", "idm"):
        # idm commands absolutely: its env never takes residual actions
        env = make_run_env(spec, config if name == "policy" else dc.replace(
            config, action_base="none"), seed_list[0], ep_s)
        who: Any = algo
        if name == "idm":
            who = ExpertPolicy("optimal" if spec.scenario == TOY_SCENARIO else "idm", env)
        ev = evaluate(who, env, episodes=len(seed_list), seed_base=0, seeds=seed_list,
                      cost_limit=config.cost_limit, learn_from=config.learn_from,
                      warmup_s=warmup)
        if name == "policy":
            out.update(_per_episode_means(ev))
        else:
            out["idm"] = _per_episode_means(ev)
    return out

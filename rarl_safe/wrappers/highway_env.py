"""``HighwayEnvShield``: the risk posterior and the shield inside a highway-env environment.

highway-env (PyPI ``highway-env``, the optional extra ``highway``) is imported lazily: this
module needs it only when a wrapper is built (a clear ``ImportError`` says how to install it).

The shield acts at the vehicle level, on every simulation frame (``1 / simulation_frequency``
seconds, 15 Hz by default), whatever the action type: highway-env turns the agent's action
into the controlled vehicle's ``action = {"acceleration", "steering"}`` (continuous actions
directly; discrete meta-actions through the vehicle's speed and lane controllers), and just
before the vehicle integrates it, the wrapper builds the local :class:`~rarl_safe.shield.Scene`
(:mod:`rarl_safe.wrappers.highway_scene`), updates the ego's risk posterior
(:class:`rarl_safe.risk.RiskEstimator`) and replaces the acceleration by the shield's. A lane
change (a new ``target_lane_index`` on the same road: meta-actions ``LANE_LEFT`` /
``LANE_RIGHT``, or the IDM ego's MOBIL) is admitted once, when it is proposed; a refused one is
cancelled (the target lane is reset to the current lane and the steering recomputed). With
continuous steering the lateral motion is the agent's own and is not shielded.

``ego_idm=True`` replaces the controlled vehicle, at every reset, by highway-env's own
``IDMVehicle`` (IDM + MOBIL, its route kept or planned as the env plans it): the "IDM agent";
``step`` then ignores the action. ``info["shield"]`` reports the frames of the step: how many
were changed, refused lane changes, fallbacks, the mean risk. ``info["crashed"]`` is
highway-env's own ground truth.
"""

from __future__ import annotations

import types
import weakref
from typing import Any

import gymnasium as gym
import numpy as np

from rarl_safe.risk import ArrayScene, RiskEstimator
from rarl_safe.shield import Shield, ShieldConfig
from rarl_safe.shielded_sumo.safety_filter import default_risk_params
from rarl_safe.wrappers.highway_scene import LocalScene, SceneBuilder

INSTALL_HINT = ("rarl_safe.wrappers.highway_env needs highway-env: pip install highway-env "
                "(or the extra: pip install 'rarl-safe[highway]')")

# vehicle -> its hook; a deep copy of a vehicle (highway-env predicts trajectories on copies)
# is not in the registry and steps unshielded
_HOOKS: weakref.WeakKeyDictionary[Any, _VehicleHook] = weakref.WeakKeyDictionary()


def require_highway_env() -> Any:
    """Import highway_env (registers its environments) or raise a clear ImportError."""
    try:
        import highway_env
    except ImportError as err:
        raise ImportError(INSTALL_HINT) from err
    return highway_env


def make_highway(env_id: str, *, shield: bool = True, ego_idm: bool = False,
                 seed: int | None = None, config: dict[str, Any] | None = None,
                 **kwargs: Any) -> HighwayEnvShield:
    """``gym.make(env_id, config=config)`` (highway-env registered first), wrapped."""
    require_highway_env()
    env = gym.make(env_id, config=config) if config is not None else gym.make(env_id)
    return HighwayEnvShield(env, shield=shield, ego_idm=ego_idm, seed=seed, **kwargs)


def _shielded_step(vehicle: Any, dt: float) -> None:
    hook = _HOOKS.get(vehicle)
    if hook is not None:
        hook.before_step(vehicle)
    type(vehicle).step(vehicle, dt)


class _VehicleHook:
    """Per controlled vehicle: risk estimator, proposal bookkeeping, the frame counters."""

    def __init__(self, owner: HighwayEnvShield, rng: np.random.Generator) -> None:
        self.owner = owner
        self.estimator = RiskEstimator(default_risk_params(), rng, shield_cfg=owner.config)
        self.proposal: tuple[int, float] | None = None  # (id of the action dict, its accel)
        self.admitted: Any = None

    def before_step(self, vehicle: Any) -> None:
        owner = self.owner
        action = vehicle.action
        if vehicle.crashed or not vehicle.lane_index:
            return
        if self.proposal is not None and self.proposal[0] == id(action):
            accel = self.proposal[1]  # the same action dict: what the agent gave, not our output
        else:
            accel = float(action["acceleration"])
            self.proposal = (id(action), accel)
        local = owner.builder.build(vehicle.road, vehicle)
        risk = self._risk(local)
        lc = self._lane_change(vehicle)
        stats = owner.frame_stats
        stats["frames"] += 1
        stats["risk_sum"] += float(risk[0])
        n = local.scene.n_vehicles
        prop = np.zeros(n)
        prop[0] = accel
        lcs = np.zeros(n, dtype=np.int64)
        lcs[0] = lc
        out = owner.shield.filter(local.scene, accel_mps2=prop, risk=risk, lane_change=lcs)
        safe = float(out.accel_mps2[0])
        if abs(safe - accel) > 1e-9:
            stats["intervened_frames"] += 1
            stats["delta_sum_mps2"] += abs(safe - accel)
        stats["fallback_frames"] += int(out.fallback[0])
        if lc:
            stats["lane_changes_proposed"] += 1
            if int(out.lane_change[0]) == 0:
                stats["lane_changes_refused"] += 1
                vehicle.target_lane_index = vehicle.lane_index
                self.admitted = None
                if hasattr(vehicle, "steering_control"):
                    action["steering"] = vehicle.steering_control(vehicle.lane_index)
            else:
                self.admitted = vehicle.target_lane_index
        action["acceleration"] = safe

    def _risk(self, local: LocalScene) -> np.ndarray:
        sc = local.scene
        view = ArrayScene(ids=tuple(sc.vehicle_ids or ()), speed_mps=sc.speed_mps,
                         accel_mps2=local.accel_mps2, lane_index=local.lane_index,
                         xy_m=local.xy_m, controlled=sc.controlled, pairs=sc.pairs,
                         gap_m=sc.gap_m)
        est = self.estimator.update(view)
        return np.clip(np.asarray(est.for_shield(), dtype=float), 0.0, 1.0)

    def _lane_change(self, vehicle: Any) -> int:
        """+1 left / -1 right for a newly proposed change on the same road, else 0."""
        target = getattr(vehicle, "target_lane_index", None)
        lane = vehicle.lane_index
        if target is None or target == lane:
            self.admitted = None
            return 0
        if target[:2] != lane[:2] or target == self.admitted:
            return 0
        return 1 if target[2] < lane[2] else -1


class HighwayEnvShield(gym.Wrapper[Any, Any, Any, Any]):
    """Shield the controlled vehicle(s) of a highway-env environment (module docstring).

    ``config``: default :meth:`default_config` (dt = one simulation frame, -6..6 m/s²,
    highway-env's top speed 40 m/s). ``shield=False`` hooks nothing (the env runs as is, the
    counters stay 0; ``ego_idm`` still applies). ``seed`` seeds the particle filters.
    """

    def __init__(self, env: gym.Env[Any, Any], *, shield: bool = True,
                 config: ShieldConfig | None = None, ego_idm: bool = False,
                 horizon_m: float = 120.0, seed: int | None = None) -> None:
        require_highway_env()
        super().__init__(env)
        base = env.unwrapped
        if not hasattr(base, "road") or not hasattr(base, "controlled_vehicles"):
            raise TypeError(f"HighwayEnvShield wraps a highway-env environment, got "
                            f"{type(base).__name__}")
        self.shielded = shield
        self.ego_idm = ego_idm
        self.config = config if config is not None else self.default_config(base)
        self.shield = Shield(self.config)
        self.builder = SceneBuilder(horizon_m)
        self._rng = np.random.default_rng(seed)
        self.frame_stats = self._zero()

    @staticmethod
    def default_config(base: Any) -> ShieldConfig:
        """One simulation frame per shield step, highway-env's actuation and top speed."""
        freq = float(base.config.get("simulation_frequency", 15))
        # The other vehicle at a conflict is assumed to accelerate at least as hard as a
        # controlled one can (docs/shield.md, ranges).
        return ShieldConfig(dt_s=1.0 / freq, accel_min_mps2=-6.0, accel_max_mps2=6.0,
                            speed_max_mps=40.0, conflict_other_accel_mps2=6.0)

    @staticmethod
    def _zero() -> dict[str, float]:
        return dict.fromkeys(("frames", "intervened_frames", "delta_sum_mps2",
                              "lane_changes_proposed", "lane_changes_refused",
                              "fallback_frames", "risk_sum"), 0.0)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None,
              ) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng([0x48574559, seed])
        obs, info = self.env.reset(seed=seed, options=options)
        base: Any = self.env.unwrapped
        if self.ego_idm:
            self._swap_in_idm(base)
        self.builder = SceneBuilder(self.builder.horizon_m)  # a new road network
        if self.shielded:  # without the shield nothing is hooked: highway-env runs as is
            for vehicle in base.controlled_vehicles:
                _HOOKS[vehicle] = _VehicleHook(self, self._rng)
                vehicle.step = types.MethodType(_shielded_step, vehicle)
        self.frame_stats = self._zero()
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        self.frame_stats = self._zero()
        obs, reward, terminated, truncated, info = self.env.step(
            None if self.ego_idm else action)
        s = self.frame_stats
        frames = max(s["frames"], 1.0)
        info["shield"] = {
            "frames": int(s["frames"]),
            "intervened_frames": int(s["intervened_frames"]),
            "mean_intervention_mps2": s["delta_sum_mps2"] / max(s["intervened_frames"], 1.0),
            "lane_changes_proposed": int(s["lane_changes_proposed"]),
            "lane_changes_refused": int(s["lane_changes_refused"]),
            "fallback_frames": int(s["fallback_frames"]),
            "risk_mean": s["risk_sum"] / frames,
        }
        return obs, float(reward), bool(terminated), bool(truncated), info

    @staticmethod
    def _swap_in_idm(base: Any) -> None:
        from highway_env.vehicle.behavior import IDMVehicle

        swapped = []
        for ego in base.controlled_vehicles:
            idm = IDMVehicle(ego.road, ego.position, heading=ego.heading, speed=ego.speed)
            route = getattr(ego, "route", None)
            if route:
                idm.route = list(route)
            elif "destination" in base.config:  # intersection: plan as the env plans
                dest = base.config["destination"] or f"o{int(base.np_random.integers(1, 4))}"
                idm.plan_route_to(dest)
            roads = base.road.vehicles
            roads[roads.index(ego)] = idm
            swapped.append(idm)
        base.controlled_vehicles = swapped

"""Cross-check of the shield's required gap against ad-rss (Intel's RSS library).

Two mappings of the shield's parameters onto RSS dynamics, for same-direction traffic (the
follower is the shield's controlled vehicle, the leader a vehicle ahead):

- ``"actuation"``: RSS's response time is one control step ``dt`` during which the follower
  may accelerate at ``accel_max`` (the shield decides once per step and holds the command),
  then brakes at ``brake_min = B_F``; the leader brakes at ``brake_max = B_L``; RSS caps the
  follower's speed during the response at ``max_speed_on_acceleration = speed_max``; no
  minimum distance. The shield's ``d0(r) + tau(r) v`` margin must cover RSS's response-time
  terms, so ``required_gap_m >= d_RSS`` is a real condition on the configuration.
- ``"response"``: RSS's response time is the shield's ``tau(r)`` with no acceleration during
  it (``accel_max = 0``), the minimum distance is ``d0(r)``. Then RSS computes
  ``d0 + max(0, tau v + v^2/(2 B_F) - u^2/(2 B_L))``, which is the shield's formula with
  ``tau v`` moved inside the max: the shield is never below it and equal whenever the
  braking term is non-negative (an independent check of the formula itself).

ad-rss's Python binding returns False instead of raising on invalid input (its own NaN
defaults of the unstructured fields included), so every call's return value is checked.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rarl_safe.shield.barrier import required_gap_m
from rarl_safe.shield.config import ShieldConfig

MAPPINGS = ("actuation", "response")


@dataclass(frozen=True)
class RssParams:
    """RSS longitudinal dynamics (positive magnitudes) of both vehicles."""

    response_time_s: float
    """RSS response time rho [s]."""
    accel_max_mps2: float
    """Largest acceleration during the response time [m/s^2]."""
    brake_min_mps2: float
    """Braking the follower is sure to apply after the response [m/s^2]."""
    brake_max_mps2: float
    """Hardest braking of the leader [m/s^2]."""
    max_speed_mps: float
    """Speed cap while accelerating during the response [m/s]."""
    min_distance_m: float
    """Minimum longitudinal safety distance added by ad-rss [m]."""


def _state(speed_mps: float, p: RssParams) -> Any:
    import ad_rss

    core, phys, world = ad_rss.rss.core, ad_rss.physics, ad_rss.rss.world
    obj = core.RelativeObjectState()
    obj.object_type = world.ObjectType.OtherVehicle
    dyn = obj.dynamics
    dyn.alpha_lon.accel_max = phys.Acceleration(p.accel_max_mps2)
    dyn.alpha_lon.brake_max = phys.Acceleration(-p.brake_max_mps2)
    dyn.alpha_lon.brake_min = phys.Acceleration(-p.brake_min_mps2)
    dyn.alpha_lon.brake_min_correct = phys.Acceleration(-p.brake_min_mps2)
    dyn.alpha_lat.accel_max = phys.Acceleration(0.1)
    dyn.alpha_lat.brake_min = phys.Acceleration(-0.8)
    dyn.response_time = phys.Duration(p.response_time_s)
    dyn.max_speed_on_acceleration = phys.Speed(p.max_speed_mps)
    dyn.min_longitudinal_safety_distance = phys.Distance(p.min_distance_m)
    # The unstructured settings default to NaN, which the library rejects even for
    # structured checks: give them valid (unused) values.
    settings = dyn.unstructured_settings
    settings.pedestrian_turning_radius = phys.Distance(2.0)
    settings.drive_away_max_angle = phys.Angle(2.4)
    settings.vehicle_yaw_rate_change = phys.AngularAcceleration(0.3)
    settings.vehicle_min_radius = phys.Distance(3.5)
    settings.vehicle_trajectory_calculation_step = phys.Duration(0.2)
    dyn.unstructured_settings = settings
    obj.dynamics = dyn
    unstructured = obj.unstructured_object_state
    unstructured.yaw = phys.Angle(0.0)
    unstructured.yaw_rate = phys.AngularVelocity(0.0)
    unstructured.steering_angle = phys.Angle(0.0)
    unstructured.dimension.length = phys.Distance(4.5)
    unstructured.dimension.width = phys.Distance(2.0)
    unstructured.center_point.x = phys.Distance(0.0)
    unstructured.center_point.y = phys.Distance(0.0)
    unstructured.speed_range.minimum = phys.Speed(speed_mps)
    unstructured.speed_range.maximum = phys.Speed(speed_mps)
    obj.unstructured_object_state = unstructured
    structured = obj.structured_object_state
    structured.velocity.speed_lon_min = phys.Speed(speed_mps)
    structured.velocity.speed_lon_max = phys.Speed(speed_mps)
    structured.velocity.speed_lat_min = phys.Speed(0.0)
    structured.velocity.speed_lat_max = phys.Speed(0.0)
    structured.distance_to_enter_intersection = phys.Distance(1000.0)
    structured.distance_to_leave_intersection = phys.Distance(1000.0)
    obj.structured_object_state = structured
    return obj


def rss_safe_distance_m(follower_speed_mps: float, leader_speed_mps: float, p: RssParams) -> float:
    """ad-rss's safe longitudinal distance, same direction, follower behind leader [m]."""
    import ad_rss

    distance = ad_rss.physics.Distance(0.0)
    ok = ad_rss.rss.structured.calculateSafeLongitudinalDistanceSameDirection(
        _state(leader_speed_mps, p), _state(follower_speed_mps, p), distance
    )
    if not ok:
        raise ValueError(
            f"ad-rss rejected the input (follower {follower_speed_mps} m/s, leader "
            f"{leader_speed_mps} m/s, {p}); it returns False instead of raising"
        )
    return float(distance.mDistance)


def rss_params(cfg: ShieldConfig, risk: float, mapping: str) -> RssParams:
    """The RSS dynamics of the shield's parameters at ``risk`` (see the module docstring)."""
    if mapping == "actuation":
        return RssParams(
            cfg.dt_s, cfg.accel_max_mps2, cfg.brake_mps2, cfg.leader_brake, cfg.speed_max_mps, 0.0
        )
    if mapping == "response":
        return RssParams(
            float(cfg.risk.response_time(risk)),
            0.0,
            cfg.brake_mps2,
            cfg.leader_brake,
            cfg.speed_max_mps,
            float(cfg.risk.standstill_gap(risk)),
        )
    raise ValueError(f"unknown mapping {mapping!r}; known: {MAPPINGS}")


def cross_check(
    cfg: ShieldConfig,
    rng: np.random.Generator,
    *,
    grid_points: int = 9,
    random_samples: int = 200,
    risks: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0),
) -> dict[str, Any]:
    """Shield gap minus RSS distance over a speed grid and random speeds at every risk.

    Returns per mapping and risk the smallest margin [m] with its speeds, the number of
    pairs checked and of pairs where the shield's gap is below RSS's (``violations``).
    """
    grid = np.linspace(0.0, cfg.speed_max_mps, grid_points)
    pairs = [(float(v), float(u)) for v in grid for u in grid]
    out: dict[str, Any] = {"mappings": {}, "pairs_per_risk": 0}
    for mapping in MAPPINGS:
        rows = []
        for r in risks:
            sample = rng.uniform(0.0, cfg.speed_max_mps, size=(random_samples, 2))
            speeds = pairs + [(float(a), float(b)) for a, b in sample]
            p = rss_params(cfg, r, mapping)
            margins = []
            for v, u in speeds:
                shield_gap = float(required_gap_m(v, u, r, cfg))
                margins.append(shield_gap - rss_safe_distance_m(v, u, p))
            margin = np.asarray(margins)
            k = int(np.argmin(margin))
            rows.append(
                {
                    "risk": r,
                    "min_margin_m": float(margin[k]),
                    "at_follower_speed_mps": speeds[k][0],
                    "at_leader_speed_mps": speeds[k][1],
                    "violations": int(np.count_nonzero(margin < -1e-6)),
                }
            )
            out["pairs_per_risk"] = len(speeds)
        out["mappings"][mapping] = rows
    out["violations"] = sum(r["violations"] for rows in out["mappings"].values() for r in rows)
    return out

"""Labelled SUMO rollouts for fitting and evaluating the risk models.

Controlled vehicles drive with the scenarios' reference IDM controller (no shield), with
``mobil=True`` also changing lanes by its seeded MOBIL decision
(:func:`scenarios.sumo.reference.mobil_lane_change`, so that lane-change contexts occur), humans
with SUMO's own models; every step records each vehicle's features, its TTC to a vehicle
leader and whether it collided. Labels follow :mod:`rarl_safe.risk.offline.labels`. SUMO is imported
only when a rollout runs.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import RiskConfig
from rarl_safe.risk.context_features import CONTEXT_FEATURE_NAMES, ContextFeatureTracker
from rarl_safe.risk.features import N_FEATURES, FeatureExtractor
from rarl_safe.risk.offline.labels import (
    conflict_events,
    future_conflict_labels,
    time_to_collision_s,
)
from rarl_safe.risk.scene import check_scene

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Rollout:
    """One rollout as (T steps, V vehicles ever seen) arrays."""

    name: str
    ids: tuple[str, ...]
    features: FloatArray
    """(T, V, F) raw features (0 where absent)."""
    present: NDArray[np.bool_]
    """(T, V) whether the vehicle is in the scene at the step."""
    controlled: NDArray[np.bool_]
    """(V,) AV or human."""
    labels: NDArray[np.int8]
    """(T, V) future-conflict labels."""
    valid: NDArray[np.bool_]
    """(T, V) present and not censored by the end of the rollout."""
    context_features: FloatArray
    """(T, V, C) :data:`~rarl_safe.risk.context_features.CONTEXT_FEATURE_NAMES` (0 where
    absent)."""
    context: NDArray[np.int8]
    """(T, V) the SUMO bridge's ground-truth context label; -1 where absent or uncontrolled."""

    def save(self, path: Path) -> None:
        """Write the arrays to one ``.npz`` file."""
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, name=np.array(self.name), ids=np.array(self.ids),
                            **{f.name: getattr(self, f.name) for f in fields(self)
                               if f.name not in ("name", "ids")})

    @classmethod
    def load(cls, path: Path) -> Rollout:
        """Read a rollout written by :meth:`save`."""
        with np.load(path) as data:
            values = {k: data[k] for k in data.files}
        return cls(name=str(values.pop("name")), ids=tuple(str(v) for v in values.pop("ids")),
                   **values)

    def step_ids(self, t: int) -> tuple[list[str], NDArray[np.int64]]:
        """Ids of the vehicles present at step t and their columns."""
        cols = np.flatnonzero(self.present[t])
        return [self.ids[c] for c in cols], cols


def collect_rollout(scenario: str, demand: str, seed: int, duration_s: float,
                    cfg: RiskConfig, av_share: float = 0.3, mobil: bool = False) -> Rollout:
    """Run one SUMO rollout of ``duration_s`` seconds and label it; ``mobil``: the AVs also
    change lanes by the reference MOBIL decision (its dice seeded from ``seed``)."""
    from scenarios.sumo import World
    from scenarios.sumo.reference import idm_accel, mobil_lane_change

    lc_rng = np.random.default_rng([seed, 1]) if mobil else None

    extractor = FeatureExtractor(cfg.features, cfg.aggressiveness)
    context_tracker = ContextFeatureTracker(cfg.dt_s)
    column: dict[str, int] = {}
    rows: list[tuple[NDArray[np.int64], FloatArray, FloatArray, NDArray[np.bool_],
                     FloatArray, NDArray[np.int8]]] = []
    controlled: dict[str, bool] = {}
    with World(scenario, np.random.default_rng(seed), demand=demand, av_share=av_share,
               duration_s=duration_s + 60.0, step_length=cfg.dt_s) as world:
        scene = world.start()
        seen_events = 0
        while world.time_s < duration_s - 1e-9:
            lane_change = mobil_lane_change(scene, rng=lc_rng) if mobil else None
            scene = world.step(idm_accel(scene), lane_change)
            # SUMO reports negative gaps while vehicles overlap (a collision with action
            # "warn" leaves them in place): treated as touching, which the features cap.
            checked = check_scene(replace(scene, gap_m=np.maximum(scene.gap_m, 0.0)))
            x = extractor.extract(checked)
            cx = context_tracker.extract(checked, scene)
            ttc = time_to_collision_s(checked)
            events = world.collisions.events[seen_events:]
            seen_events = len(world.collisions.events)
            hit = {e.collider for e in events} | {e.victim for e in events}
            collided = np.array([vid in hit for vid in checked.ids], dtype=bool)
            cols = np.array([column.setdefault(vid, len(column)) for vid in checked.ids],
                            dtype=np.int64)
            for vid, ctrl in zip(checked.ids, checked.controlled, strict=True):
                controlled[vid] = bool(ctrl)
            rows.append((cols, x, ttc, collided, cx, np.asarray(scene.context, dtype=np.int8)))
    steps, vehicles = len(rows), len(column)
    features = np.zeros((steps, vehicles, N_FEATURES))
    present = np.zeros((steps, vehicles), dtype=bool)
    ttc_all = np.full((steps, vehicles), np.inf)
    collided_all = np.zeros((steps, vehicles), dtype=bool)
    context_x = np.zeros((steps, vehicles, len(CONTEXT_FEATURE_NAMES)))
    context = np.full((steps, vehicles), -1, dtype=np.int8)
    for t, (cols, x, ttc, collided, cx, ctx) in enumerate(rows):
        features[t, cols], present[t, cols] = x, True
        context_x[t, cols], context[t, cols] = cx, ctx
        ttc_all[t, cols], collided_all[t, cols] = ttc, collided
    labels, valid = future_conflict_labels(conflict_events(ttc_all, collided_all, cfg.labels),
                                           present, cfg.dt_s, cfg.labels)
    ids = tuple(sorted(column, key=column.__getitem__))
    return Rollout(name=f"{scenario}/{demand}/seed{seed}", ids=ids, features=features,
                   present=present, controlled=np.array([controlled[v] for v in ids]),
                   labels=labels, valid=valid, context_features=context_x, context=context)

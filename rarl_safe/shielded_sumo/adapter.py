"""The SUMO bridge's per-step scene as the shield's :class:`~rarl_safe.shield.Scene`.

``scenarios`` never imports ``rarl_safe``; this module is the one place that knows both.
Everything is array work on the bridge's arrays (docs/shield_sumo.md):

* speeds, controlled mask, vehicle ids, and the longitudinal relations ``pairs`` / ``gap_m``
  (vehicle leaders and the bridge's stationary obstacles, leader ``-1``: red/yellow lights,
  pedestrians on crossings, the bridge's own conflict-yield points, lane ends, keep-clear
  stop lines) are passed through unchanged;
* ``LateralRelations`` from ``lat_pairs`` / ``lat_side`` / ``lat_role`` / ``lat_gap_m``, with
  ``allowed`` = the adjacent lane exists on the edge, is open to cars (not a sidewalk), and the
  vehicle is not on an internal junction lane (SUMO's non-sublane model changes lanes only on
  normal edges); ``continues`` and ``obstacle_m`` from the bridge's ``lat_continues`` /
  ``lat_obstacle_m`` (the target lane leads on along the route, per SUMO's ``getBestLanes``;
  the gap to its end or to a red/yellow light's stop line on it);
* ``comfort``: the relations ``(human follower, controlled leader)`` whose leader changed lanes
  less than ``comfort_window_s`` ago (the bridge's ``since_lane_change_s``): its braking is
  bounded so that the new follower never has to brake harder than comfortable
  (docs/constraints/comfort.md);
* ``ConflictRelations`` from the bridge's junction conflicts. The bridge gives each front's
  distance to the conflict *point* and whether the ego yields; the zone is approximated as
  ``[point - AT_POINT_M, point + AT_POINT_M]`` along each path (the bridge's "covers the point"
  band), so ``entry = dist - AT_POINT_M`` and ``exit = dist + length + AT_POINT_M`` (the rear
  has left the band). Priority is the bridge's yield decision: the foe has it where
  ``conflict_ego_yields``, else the ego; between two controlled vehicles whose two decisions
  disagree, first come, first served (``FIRST_COME``). The bridge's own yield obstacles stay
  in ``pairs``, so the shield's conflict rule can only add stops (e.g. a priority ego facing a
  committed human that will not yield).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rarl_safe.shield import FIRST_COME, ConflictRelations, LateralRelations, Scene, ShieldConfig
from rarl_safe.shield._valid import scene_arrays_ok
from scenarios.sumo.junctions import AT_POINT_M
from scenarios.sumo.lanes import LaneTable, scene_lanes
from scenarios.sumo.scene import Scene as BridgeScene

BoolArray = NDArray[np.bool_]
#: Default comfort window [s]: the shield's default lane-change duration.
DEFAULT_COMFORT_WINDOW_S = ShieldConfig().lane_change_duration_s


@lru_cache(maxsize=8)
def closed_lanes(net_file: Path | str) -> frozenset[str]:
    """Lane ids of a net file that passenger cars may not use (sidewalks, bike lanes)."""
    closed = set()
    for lane in ET.parse(net_file).getroot().iter("lane"):
        allow, disallow = lane.get("allow"), lane.get("disallow", "")
        if (allow is not None and "passenger" not in allow.split()) or (
            "passenger" in disallow.split()
        ):
            closed.add(lane.get("id", ""))
    return frozenset(closed)


class SceneAdapter:
    """Converts bridge scenes of one network into shield scenes (call once per step).

    ``net_file``: the network (``World.spec.net_file``), read once for lane permissions;
    without it every lane counts as open to cars. ``conflicts=False`` leaves junction
    conflicts entirely to the bridge's yield obstacles in ``pairs``. ``comfort_window_s``: how
    long after a controlled vehicle's lane change its human followers are comfort relations
    (default: the shield's default manoeuvre duration; 0 turns them off).
    """

    def __init__(
        self,
        net_file: Path | str | None = None,
        *,
        conflicts: bool = True,
        comfort_window_s: float = DEFAULT_COMFORT_WINDOW_S,
    ) -> None:
        if not (comfort_window_s >= 0.0):
            raise ValueError(f"comfort_window_s must be >= 0, got {comfort_window_s!r}")
        self.closed = closed_lanes(str(net_file)) if net_file is not None else frozenset()
        self.conflicts = conflicts
        self.comfort_window_s = float(comfort_window_s)
        self._sides: dict[str, tuple[bool, bool]] = {}  # lane id -> (right open, left open)
        self._by_code: tuple[LaneTable, BoolArray] | None = None  # the same by lane code

    def __call__(self, scene: BridgeScene) -> Scene:
        allowed = self.allowed(scene)
        conflicts = _conflict_arrays(scene) if self.conflicts else None
        comfort = self.comfort(scene)
        fast = _fast_scene(scene, allowed, conflicts, comfort)
        if fast is not None:
            return fast
        # a value the shield would refuse: the validating constructors name it
        return Scene(
            speed_mps=scene.speed_mps,
            controlled=scene.controlled,
            pairs=scene.pairs,
            gap_m=scene.gap_m,
            vehicle_ids=scene.ids,
            lateral=_lateral(scene, allowed),
            conflicts=None if conflicts is None else ConflictRelations(*conflicts),
            comfort=comfort,
        )

    def comfort(self, scene: BridgeScene) -> BoolArray | None:
        """(M,) relations (uncontrolled follower, controlled leader that changed lanes less
        than ``comfort_window_s`` ago), or None when there are none."""
        since = scene.since_lane_change_s
        if since.shape[0] != scene.n or not scene.pairs.size:
            return None
        recent = scene.controlled & (since < self.comfort_window_s)
        if not recent.any():
            return None
        f, lead = scene.pairs[:, 0], scene.pairs[:, 1]
        return (lead >= 0) & recent[np.maximum(lead, 0)] & ~scene.controlled[f]

    def _lane_sides(self, lane: str, n_lanes: int) -> tuple[bool, bool]:
        got = self._sides.get(lane)
        if got is None:
            road, _, idx = lane.rpartition("_")
            k = int(idx) if idx.isdigit() else 0
            inside = lane.startswith(":") or not idx.isdigit()
            right = not inside and k > 0 and f"{road}_{k - 1}" not in self.closed
            left = not inside and k + 1 < n_lanes and f"{road}_{k + 1}" not in self.closed
            got = self._sides[lane] = (right, left)
        return got

    def allowed(self, scene: BridgeScene) -> BoolArray:
        """(N, 2) lane changes (right, left) the road allows each controlled vehicle."""
        n = scene.n
        out = np.zeros((n, 2), dtype=bool)
        ctrl = scene.controlled_idx
        if ctrl.size == 0:
            return out
        got = scene_lanes(scene)
        if got is not None:  # the world's lane codes: one fancy index per step
            out[ctrl] = self._code_sides(got[0])[got[1][ctrl]]
            return out
        # a scene built by hand: trust the lane index only on the left
        n_lanes = [int(scene.lane_index[i]) + 2 for i in ctrl.tolist()]
        lanes = scene.lane_ids
        sides = [self._lane_sides(lanes[i], k) for i, k in zip(ctrl.tolist(), n_lanes, strict=True)]
        out[ctrl] = np.array(sides, dtype=bool).reshape(-1, 2)
        return out

    def _code_sides(self, table: LaneTable) -> BoolArray:
        """(lanes coded so far, 2) :meth:`_lane_sides` of every lane of the world's lane
        table by its code, extended when the table has grown."""
        cached = self._by_code
        if cached is None or cached[0] is not table:
            cached = (table, np.zeros((0, 2), dtype=bool))
        have = cached[1]
        if len(have) < len(table.road):
            lane_of = {k: lane for lane, k in table.code.items() if k >= len(have)}
            n_lanes = table.n_lanes.tolist()
            more = [self._lane_sides(lane_of[k], n_lanes[k])
                    for k in range(len(have), len(table.road))]
            have = np.concatenate([have, np.array(more, dtype=bool).reshape(-1, 2)])
            cached = (table, have)
        self._by_code = cached
        return have

    def lateral(self, scene: BridgeScene) -> LateralRelations:
        """Target-lane leaders and followers, and the allowed lane changes."""
        return _lateral(scene, self.allowed(scene))

    @staticmethod
    def conflict_relations(scene: BridgeScene) -> ConflictRelations:
        """The bridge's junction conflicts as zones with entry, exit and priority."""
        return ConflictRelations(*_conflict_arrays(scene))


ConflictArrays = tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64],
                       NDArray[np.int64]]
_NO_CONFLICT_PAIRS = np.zeros((0, 2), dtype=np.int64)
_NO_CONFLICT_ZONES = np.zeros((0, 2))
_NO_PRIORITY = np.zeros(0, dtype=np.int64)


def _lateral(scene: BridgeScene, allowed: BoolArray) -> LateralRelations:
    """:meth:`SceneAdapter.lateral` with the allowed changes already computed (validated)."""
    n = scene.n
    ok = scene.lat_continues.shape == (n, 2) and scene.lat_obstacle_m.shape == (n, 2)
    return LateralRelations(
        scene.lat_pairs,
        scene.lat_side,
        scene.lat_role,
        scene.lat_gap_m,
        allowed,
        obstacle_m=scene.lat_obstacle_m if ok else None,
        continues=scene.lat_continues if ok else None,
    )


def _conflict_arrays(scene: BridgeScene) -> ConflictArrays:
    """(pairs, entry, exit, priority) of the bridge's junction conflicts (module docstring)."""
    pairs = np.asarray(scene.conflicts, dtype=np.int64).reshape(-1, 2)
    if pairs.shape[0] == 0:
        return _NO_CONFLICT_PAIRS, _NO_CONFLICT_ZONES, _NO_CONFLICT_ZONES, _NO_PRIORITY
    dist = np.stack([scene.conflict_ego_dist_m, scene.conflict_foe_dist_m], axis=1)
    entry = dist - AT_POINT_M
    exit_ = dist + scene.length_m[pairs] + AT_POINT_M
    yields = np.asarray(scene.conflict_ego_yields, dtype=bool)
    priority = np.where(yields, 1, 0)
    # Two controlled vehicles appear twice, (a, b) and (b, a), each with the bridge's
    # decision for its ego. Where the two agree (exactly one yields) that is the priority;
    # where they do not (neither yields, or both) the shield assigns first come, first
    # served: two opposite priorities would stop both (a deadlock inside the junction).
    n = max(scene.n, 1)
    key = pairs[:, 0] * n + pairs[:, 1]
    rkey = pairs[:, 1] * n + pairs[:, 0]
    order = np.argsort(key, kind="stable")
    at = np.minimum(np.searchsorted(key[order], rkey), key.size - 1)
    has_rev = key[order][at] == rkey
    agree = yields != yields[order[at]]
    priority = np.where(has_rev & ~agree, FIRST_COME, priority)
    keep = ~has_rev | (pairs[:, 0] < pairs[:, 1])
    return pairs[keep], entry[keep], exit_[keep], priority[keep].astype(np.int64, copy=False)


_F8, _I8, _BOOL = np.dtype(np.float64), np.dtype(np.int64), np.dtype(np.bool_)


def _fast_scene(scene: BridgeScene, allowed: BoolArray, conflicts: ConflictArrays | None,
                comfort: BoolArray | None) -> Scene | None:
    """The shield scene of ``scene`` built without the constructors' per-field checks, equal
    to the validated one field by field (dtypes included); None when a shape, a dtype or a
    value is not what the constructors accept as is (one compiled pass checks the values):
    the caller then builds it through them, which names the problem."""
    n = scene.n
    ids = scene.ids
    speed = scene.speed_mps
    ctrl = scene.controlled
    pairs = scene.pairs
    gap = scene.gap_m
    lat_pairs = scene.lat_pairs
    lat_gap = scene.lat_gap_m
    if (speed.dtype != _F8 or speed.shape != (n,) or ctrl.dtype != _BOOL or ctrl.shape != (n,)
            or len(ids) != n):
        return None
    if pairs.ndim != 2 or pairs.shape[1] != 2 or pairs.dtype.kind not in "iu":
        return None
    m = pairs.shape[0]
    if gap.shape != (m,) or gap.dtype != _F8 or (comfort is not None and comfort.shape != (m,)):
        return None
    if lat_pairs.ndim != 2 or lat_pairs.shape[1] != 2 or lat_pairs.dtype.kind not in "iu":
        return None
    k = lat_pairs.shape[0]
    side = scene.lat_side
    role = scene.lat_role
    if (side.shape != (k,) or role.shape != (k,) or lat_gap.shape != (k,)
            or side.dtype.kind not in "iu" or role.dtype.kind not in "iu"
            or lat_gap.dtype != _F8 or allowed.shape != (n, 2)):
        return None
    obstacle = scene.lat_obstacle_m
    continues = scene.lat_continues
    if obstacle.shape == (n, 2) and continues.shape == (n, 2):
        if obstacle.dtype != _F8 or continues.dtype != _BOOL:
            return None
        obstacle_arr, continues_arr = obstacle, continues
    else:
        obstacle_arr, continues_arr = np.full((n, 2), np.inf), np.ones((n, 2), dtype=bool)
    c_pairs, entry, exit_, priority = (
        (_NO_CONFLICT_PAIRS, _NO_CONFLICT_ZONES, _NO_CONFLICT_ZONES, _NO_PRIORITY)
        if conflicts is None else conflicts)
    # the constructors' conversions (copies where they copy), then one check of the values
    pairs64 = pairs.astype(_I8)
    lat64 = lat_pairs.astype(_I8, copy=False)
    side64 = side.astype(_I8, copy=False)
    role64 = role.astype(_I8, copy=False)
    speed_c = np.array(speed, dtype=_F8)
    gap_c = np.array(gap, dtype=_F8)
    if not scene_arrays_ok(speed_c, pairs64, gap_c, lat64, side64, role64, lat_gap,
                           obstacle_arr, c_pairs, entry, exit_, priority):
        return None
    lateral = LateralRelations._trusted(lat64, side64, role64, lat_gap, allowed, obstacle_arr,
                                        continues_arr)
    conflict_rel = ConflictRelations._trusted(c_pairs, entry, exit_, priority)
    return Scene._trusted(speed_c, ctrl, pairs64, gap_c, tuple(str(v) for v in ids), lateral,
                          conflict_rel, np.zeros(m, dtype=bool) if comfort is None else comfort)


def to_shield_scene(
    scene: BridgeScene,
    net_file: Path | str | None = None,
    *,
    conflicts: bool = True,
    comfort_window_s: float = DEFAULT_COMFORT_WINDOW_S,
) -> Scene:
    """One-off conversion (a loop should keep one :class:`SceneAdapter`, which caches)."""
    return SceneAdapter(net_file, conflicts=conflicts, comfort_window_s=comfort_window_s)(scene)

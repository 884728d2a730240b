"""Junction obstacles for controlled vehicles: occupied crossings and conflict points.

Each vehicle near a junction is mapped to its junction path (the internal lane it is on, or the
one it will take: first entry of ``vehicle.getNextLinks``) and ``d0``, the distance from its front
bumper to the start of that path (negative once inside). With the precomputed offsets of
:mod:`scenarios.sumo.netinfo`, distances to crossings and conflict points are plain sums.

A conflict is kept while the ego's front has not passed the point and the foe's rear is not
past it by more than ``clearance``: a car is not a point, and one that crosses another path at
an angle covers it until its rear is ``(w_ego + w_foe) / 2 / sin(angle)`` beyond the centreline
crossing (``angle`` between the two paths' directions at the point, widths from SUMO), at least
``AT_POINT_M`` and at most ``CLEAR_MAX_M`` (near-parallel merges, where the sine vanishes;
after a merge the leader relation takes over). (Issue: a left turner whose rear had just
passed the point still blocked a straight path at 200.1 s, intersection, seed 3.)

A controlled vehicle *yields* at a conflict (and gets a leader -1 obstacle ``CONFLICT_MARGIN_M``
before the point; on a link without priority before its path's *first* conflict point, so
that it never waits standing across another path). A vehicle *covers* the point when its
front is less than ``AT_POINT_M`` before it (and its rear not past it).
- both inside the junction: if exactly one covers the point, that one goes (it must clear it);
  else never for a human foe stopped (below ``STOPPED_MPS``) short of the point (it is
  waiting, e.g. a left turner); else when the foe's link had priority and the ego's had not;
  else when the foe entered first, then when it is closer, then by index; so two vehicles
  never wait for each other;
- ego outside, foe inside: when the foe covers the point (then the obstacle is the stop line:
  do not enter) or reaches it before the ego could clear it plus ``yield_horizon_s``;
- both outside: when the ego's link has no priority (SUMO's link state: minor green,
  roundabout entry, ...) and the same gap-acceptance test fails;
- never when the ego is inside and the foe outside, nor when the foe follows the ego (its
  leader is the ego, or the leader of its leader and so on along a queue:
  :func:`scenarios.sumo.passage.follows_through`).
Yields that wait in a circle (controlled vehicles only, all standing) are broken by one
order of passage: entry into the junction, then id (:mod:`scenarios.sumo.passage`).
The ego's arrival time assumes it accelerates at ``EGO_ACCEL`` from its current speed; the
foe's assumes constant speed, except for an ego whose link has no priority: there the foe is
the worst case its vType allows and a "go" given once the ego can no longer stop is final
(:mod:`scenarios.sumo.yield_gate`), so that a yield obstacle never appears inside the
stopping distance of a vehicle that obeyed the earlier ones. A vehicle whose front has left
the junction while its rear still covers a point is a foe there too
(:mod:`scenarios.sumo.junction_tails`).

Paths from the same incoming lane share their start: while a vehicle ahead on such a diverging
path (any lane of its chain) has not moved its rear to where the paths are
``netinfo.DIVERGE_WIDTH_M`` apart, it is a leader (vehicle row).

Keep clear: a controlled vehicle outside a junction gets an obstacle at the start of its path
(the stop line) when the lane its path leads to has a slow vehicle (below 4 x ``STOPPED_MPS``)
whose rear is less than the ego's length + ``KEEP_CLEAR_GAP_M`` from the lane's start.

A pedestrian crossing is an obstacle when a person on it, or about to step on from a walking
area, is within ``PED_WINDOW_M`` (along the crossing) of the point where the vehicle's path
crosses it (:mod:`scenarios.sumo.pedestrians`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.junction_tails import Tails, tail_rows
from scenarios.sumo.lane_change_foes import parallel_paths, shadow_pairs, shadow_rows
from scenarios.sumo.netinfo import NetInfo
from scenarios.sumo.passage import follows_through, release_yield_cycles
from scenarios.sumo.pedestrians import PED_WINDOW_M as PED_WINDOW_M  # kept public
from scenarios.sumo.pedestrians import pedestrian_rows, people_near_crossings
from scenarios.sumo.scene import ObstacleRows, _f, _i2
from scenarios.sumo.yield_gate import YieldGate, stop_distance_m

CONFLICT_MARGIN_M = 4.0
AT_POINT_M = 2.5
EGO_ACCEL = 2.0
STOPPED_MPS = 0.5
KEEP_CLEAR_GAP_M = 3.0
CLEAR_MAX_M = 6.0  # cap of the foe's clearance past the point (near-parallel paths)


def _direction(shape: np.ndarray, s: float, half: float = 1.0) -> np.ndarray:
    """Unit direction of polyline ``shape`` around offset ``s`` (chord over +-``half`` m)."""
    seg = np.linalg.norm(np.diff(shape, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    lo, hi = max(s - half, 0.0), min(s + half, float(cum[-1]))
    d = np.array([np.interp(hi, cum, shape[:, 0]) - np.interp(lo, cum, shape[:, 0]),
                  np.interp(hi, cum, shape[:, 1]) - np.interp(lo, cum, shape[:, 1])])
    norm = float(np.linalg.norm(d))
    return d / norm if norm > 1e-9 else d


def conflict_sines(net: NetInfo) -> np.ndarray:
    """(P, P) |sin| of the angle between the two paths at each conflict point (NaN: none)."""
    n = len(net.path_ids)
    out = np.full((n, n), np.nan)
    a_idx, b_idx = np.nonzero(~np.isnan(net.conf_s_ego))
    for a, b in zip(a_idx.tolist(), b_idx.tolist(), strict=True):
        da = _direction(net.path_shape[net.path_ids[a]], float(net.conf_s_ego[a, b]))
        db = _direction(net.path_shape[net.path_ids[b]], float(net.conf_s_foe[a, b]))
        out[a, b] = abs(float(da[0] * db[1] - da[1] * db[0]))
    return out


def conflict_clearance(half_widths: np.ndarray, sin_angle: np.ndarray) -> np.ndarray:
    """How far the foe's rear must be past the conflict point before the conflict ends:
    ``half_widths`` (half the sum of both vehicles' widths) over the sine of the crossing
    angle, clipped to [``AT_POINT_M``, ``CLEAR_MAX_M``]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        raw = half_widths / np.abs(sin_angle)
    # fmin takes CLEAR_MAX_M for NaN (no conflict, 0 / 0) and +inf alike (= nan_to_num + clip)
    return np.maximum(np.fmin(raw, CLEAR_MAX_M), AT_POINT_M)


def _arrival_s(dist: np.ndarray, v: np.ndarray, a: float) -> np.ndarray:
    """Time to cover ``dist`` from speed ``v`` at constant acceleration ``a`` > 0."""
    d = np.maximum(dist, 0.0)
    return (-v + np.sqrt(v * v + 2.0 * a * d)) / a


class NextLinks:
    """The junction path a vehicle on an approach lane will take (first entry of
    ``vehicle.getNextLinks``) and whether its link has priority.

    The path is asked of SUMO once per (vehicle, lane) and cached: it follows from the lane and
    the route. The priority of a signalised link changes with its light, so after the first
    answer it is read from the light's current state (uppercase: priority, as SUMO's
    ``MSLink::havePriority``), one ``getRedYellowGreenState`` per light per step; an
    unsignalised link keeps its state. It also holds the crossing angles of the network's
    conflicts (:func:`conflict_sines`, once) and each vehicle's width (asked once)."""

    def __init__(self, sumo: Any, net: NetInfo) -> None:
        self.sumo, self.net = sumo, net
        self._cache: dict[str, tuple[str, int, bool, str]] = {}  # vid -> lane, code, prio, via
        self._tls: dict[str, str] = {}
        self._width: dict[str, float] = {}
        self.conf_sin = conflict_sines(net)
        # offset of each path's first conflict point (inf: none): where a minor link waits
        self.first_conf_m = np.min(np.where(np.isnan(net.conf_s_ego), np.inf, net.conf_s_ego),
                                   axis=1, initial=np.inf)
        self.gate = YieldGate(net)
        self.tails = Tails(net)
        self.parallel = parallel_paths(net)  # adjacent lanes of each path's edge
        self.path_len_m = np.array([net.lane_length.get(p, 0.0) for p in net.path_ids])

    def new_step(self) -> None:
        self._tls.clear()
        self.gate.new_step()

    def tls_state(self, tls_id: str) -> str:
        """The light's current state string (one letter per link), read once per step."""
        state = self._tls.get(tls_id)
        if state is None:
            state = self._tls[tls_id] = self.sumo.trafficlight.getRedYellowGreenState(tls_id)
        return state

    def forget(self, vid: str) -> None:
        self._cache.pop(vid, None)
        self._width.pop(vid, None)
        self.gate.forget(vid)
        self.tails.forget(vid)

    def widths(self, ids: list[str], idx: np.ndarray) -> np.ndarray:
        """Widths (m) of vehicles ``ids[idx]``; SUMO is asked once per vehicle."""
        out = np.empty(len(idx))
        for k, i in enumerate(idx.tolist()):
            vid = ids[i]
            w = self._width.get(vid)
            if w is None:
                w = self._width[vid] = float(self.sumo.vehicle.getWidth(vid))
            out[k] = w
        return out

    def get(self, vid: str, lane: str) -> tuple[int, bool]:
        """(path code or -1, priority) of the vehicle's next link."""
        got = self._cache.get(vid)
        if got is not None and got[0] == lane:
            _, code, prio, via = got
            tl = self.net.link_tls.get(via)
            if tl is not None:
                state = self._tls.get(tl[0])
                if state is None:
                    state = self._tls[tl[0]] = self.sumo.trafficlight.getRedYellowGreenState(tl[0])
                prio = "A" <= state[tl[1]] <= "Z"
            return code, prio
        links = self.sumo.vehicle.getNextLinks(vid)
        via = links[0][4] if links else ""
        code = self.net.path_index.get(via, -1) if links else -1
        prio = bool(links[0][1]) if links else True
        self._cache[vid] = (lane, code, prio, via)
        return code, prio


def junction_rows(
    net: NetInfo,
    next_links: NextLinks,
    ids: list[str],
    lanes: list[str],
    lane_path: np.ndarray,
    lane_approach: np.ndarray,
    lane_len: np.ndarray,
    pos: np.ndarray,
    controlled: np.ndarray,
    speed: np.ndarray,
    length: np.ndarray,
    rows: ObstacleRows,
    lookahead_m: float,
    yield_horizon_s: float,
    entered: dict[str, tuple[float, bool]],
    time_s: float,
    following: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """Add pedestrian, diverging-leader and conflict rows; return the conflict arrays.

    Per vehicle: ``lanes`` its lane id, ``lane_path`` the path code of its lane (-1 off the
    junction paths), ``lane_approach`` whether a path starts at its lane's end, ``lane_len`` its
    lane's length, ``pos`` its lane position.
    ``entered`` maps vehicle id -> (time it entered its junction, or inf while approaching;
    whether its link had priority), kept across steps by the caller and updated here.
    ``following`` (F, 2) holds the [follower, leader] rows found so far: a controlled vehicle
    never yields to a foe that follows it."""
    n = len(ids)
    code = lane_path.copy()
    d0 = np.where(code >= 0, -pos, np.inf)
    prio = np.ones(n, dtype=bool)
    t_in = np.full(n, np.inf)
    near = np.flatnonzero((code < 0) & lane_approach & (lane_len - pos < lookahead_m))
    active: set[str] = set()
    for i in np.flatnonzero(code >= 0).tolist():
        vid = ids[i]
        t0, p0 = entered.get(vid, (np.inf, True))
        if t0 == np.inf:
            entered[vid] = (time_s, p0)
        t_in[i], prio[i] = entered[vid]
        active.add(vid)
    for i in near.tolist():
        vid = ids[i]
        c, p = next_links.get(vid, lanes[i])
        if c < 0:
            continue
        code[i], d0[i], prio[i] = c, lane_len[i] - pos[i], p
        entered[vid] = (np.inf, bool(p))
        active.add(vid)
    if len(entered) > len(active):
        for vid in [v for v in entered if v not in active]:
            del entered[vid]
    ego = np.flatnonzero(controlled & (code >= 0))
    tail_rows(next_links, ids, lanes, lane_path, pos, length, ego, code, d0, rows)
    foe = np.flatnonzero(code >= 0)
    empty = (_i2([]), _f([]), _f([]), np.zeros(0, dtype=bool))
    if ego.size == 0:
        return empty
    _pedestrian_rows(next_links.sumo, net, ego, code, d0, rows, lookahead_m)
    _lane_change_foe_rows(net, next_links, ids, lanes, ego, foe, code, d0, prio, controlled,
                          speed, length, rows, yield_horizon_s)
    _keep_clear_rows(net, lanes, pos, ego, code, d0, speed, length, rows)
    ce, cf = code[ego][:, None], code[foe][None, :]
    same = ego[:, None] == foe[None, :]
    # diverging paths: a foe ahead whose rear has not yet left the shared start area
    clear = net.div_clear[ce, cf]
    x_i = (net.chain_off[code[ego]] - d0[ego])[:, None]
    rear = (net.chain_off[code[foe]] - d0[foe] - length[foe])[None, :]
    div = ~np.isnan(clear) & (d0[foe] <= 0.0)[None, :] & (x_i < rear) & (rear < clear) & ~same
    a, b = np.nonzero(div)
    if a.size:
        rows.extend(np.stack([ego[a], foe[b]], axis=1), (rear - x_i)[a, b], ObstacleKind.VEHICLE)
    # crossing / merging conflicts
    de = d0[ego][:, None] + net.conf_s_ego[ce, cf]
    df = d0[foe][None, :] + net.conf_s_foe[ce, cf]
    # the foe covers the point until its rear is past it by the width-and-angle clearance
    width = np.zeros(n)
    width[foe] = next_links.widths(ids, foe)
    half = 0.5 * (width[ego][:, None] + width[foe][None, :])
    clearance = conflict_clearance(half, next_links.conf_sin[ce, cf])
    valid = (~np.isnan(de) & ~same & (de >= 0.0)
             & (df + length[foe][None, :] + clearance >= 0.0))
    a, b = np.nonzero(valid)
    if a.size == 0:
        return empty
    ei, fj, de, df = ego[a], foe[b], de[a, b], df[a, b]
    ego_in, foe_in = d0[ei] <= 0.0, d0[fj] <= 0.0
    cover_i, cover_j = de < AT_POINT_M, df < AT_POINT_M
    waiting = ~cover_j & ~controlled[fj] & (speed[fj] < STOPPED_MPS)
    closer = (df < de) | ((df == de) & (fj < ei))
    later = (t_in[fj] < t_in[ei]) | ((t_in[fj] == t_in[ei]) & closer)
    y_both = np.where(cover_i != cover_j, cover_j,
                      np.where(waiting, False, np.where(prio[ei] != prio[fj], ~prio[ei], later)))
    t_foe = df / np.maximum(speed[fj], 0.1)
    minor = ~prio[ei]
    # links without priority: the worst-case foe (scenarios/sumo/yield_gate.py), unless it is
    # stopped at a link without priority itself (it must give way: a red light, a yield)
    wc = minor & (prio[fj] | (speed[fj] >= STOPPED_MPS))
    if wc.any():
        t_foe = np.where(wc, next_links.gate.foe_arrival_s(lanes, fj, code[fj], df, speed[fj]),
                         t_foe)
    late = t_foe < _arrival_s(de + length[ei], speed[ei], EGO_ACCEL) + yield_horizon_s
    y_out = (foe_in & (cover_j | late)) | (~prio[ei] & late)
    y = np.where(ego_in & foe_in, y_both, np.where(ego_in, False, y_out))
    if following.size:  # the foe queues behind the ego (directly or along its queue)
        ask = np.flatnonzero(y | late)
        behind = np.zeros(len(ei), dtype=bool)
        behind[ask] = follows_through(following, fj[ask], ei[ask])
        y &= ~behind
        late &= ~behind
    show = y
    # a link without priority waits before its path's first conflict point, never between two
    # (an AV standing across the ring's outer lane while it waits for the inner one locks it)
    stop_m = de - CONFLICT_MARGIN_M
    early_m = d0[ei] + np.maximum(next_links.first_conf_m[code[ei]] - CONFLICT_MARGIN_M, 0.0)
    stop_m = np.where(minor & (early_m >= 0.0) & (early_m < stop_m), early_m, stop_m)
    if minor.any():  # a "go" given past the point where the ego can stop is final
        y, show = next_links.gate.decide(ids, ei, fj, code[ei], code[fj], minor, y, late,
                                         cover_j, np.maximum(stop_m, 0.0),
                                         speed[ei], ego_in, foe_in)
    # circular waits between standing controlled vehicles: one order of passage
    y, show = release_yield_cycles(ids, ei, fj, y, show, controlled, speed, t_in)
    if show.any():
        # an occupied conflict point keeps an outside ego at the stop line (do not enter)
        gap = np.where(~ego_in & foe_in & cover_j, d0[ei], stop_m)
        rows.extend(np.stack([ei[show], np.full(int(show.sum()), -1)], axis=1),
                    np.maximum(gap[show], 0.0), ObstacleKind.CONFLICT)
    return np.stack([ei, fj], axis=1), de, df, y.astype(bool)


def _lane_change_foe_rows(net: NetInfo, next_links: NextLinks, ids: list[str],
                          lanes: list[str], ego: np.ndarray, foe: np.ndarray, code: np.ndarray,
                          d0: np.ndarray, prio: np.ndarray, controlled: np.ndarray,
                          speed: np.ndarray, length: np.ndarray, rows: ObstacleRows,
                          yield_horizon_s: float) -> None:
    """Rows for humans beside a conflicting path (:mod:`scenarios.sumo.lane_change_foes`):
    the worst-case gap test and obstacle of a link without priority, for shadow pairs."""
    ei, fj, sc, sd = shadow_pairs(next_links.parallel, ego, foe, code, d0, controlled, prio,
                                  next_links.path_len_m)
    if ei.size == 0:
        return
    de = d0[ei] + net.conf_s_ego[code[ei], sc]
    df = sd + net.conf_s_foe[code[ei], sc]
    ok = ~np.isnan(de)
    if not ok.any():
        return
    ei, fj, sc, sd, de, df = ei[ok], fj[ok], sc[ok], sd[ok], de[ok], df[ok]
    half = 0.5 * (next_links.widths(ids, ei) + next_links.widths(ids, fj))
    clearance = conflict_clearance(half, next_links.conf_sin[code[ei], sc])
    t_foe = next_links.gate.foe_arrival_s(lanes, fj, sc, df, speed[fj])
    t_ego = _arrival_s(de + length[ei], speed[ei], EGO_ACCEL)
    stop_m = d0[ei] + np.maximum(next_links.first_conf_m[code[ei]] - CONFLICT_MARGIN_M, 0.0)
    stop_m = np.minimum(stop_m, de - CONFLICT_MARGIN_M)
    shadow_rows(net, ei, fj, sc, sd, code, d0, speed, length, clearance, t_foe, t_ego, stop_m,
                stop_distance_m(speed[ei]), yield_horizon_s, rows)


def _keep_clear_rows(net: NetInfo, lanes: list[str], pos: np.ndarray, ego: np.ndarray,
                     code: np.ndarray, d0: np.ndarray, speed: np.ndarray, length: np.ndarray,
                     rows: ObstacleRows) -> None:
    """Stop line of the junction when the ego's exit lane has no room for it."""
    outside = [int(i) for i in ego if d0[i] > 0.0]
    if not outside:
        return
    exits = {net.path_to.get(net.path_ids[code[i]], "") for i in outside}
    room: dict[str, float] = {}  # exit lane -> free length behind its last slow vehicle
    slow = (speed < STOPPED_MPS * 4).tolist()
    for k, lane in enumerate(lanes):
        if slow[k] and lane in exits:
            rear = float(pos[k]) - float(length[k])
            room[lane] = min(room.get(lane, np.inf), rear)
    for i in outside:
        free = room.get(net.path_to.get(net.path_ids[code[i]], ""), np.inf)
        if free < length[i] + KEEP_CLEAR_GAP_M:
            rows.add(i, -1, float(d0[i]), ObstacleKind.EXIT_BLOCKED)


def _pedestrian_rows(sumo: Any, net: NetInfo, ego: np.ndarray, code: np.ndarray,
                     d0: np.ndarray, rows: ObstacleRows, lookahead_m: float) -> None:
    """Crossings with a person on or about to step on (:mod:`scenarios.sumo.pedestrians`)."""
    if not net.crossing_edges:
        return
    ped_pos = people_near_crossings(sumo, net.crossing_edges, net.crossing_entries,
                                    lambda tls: sumo.trafficlight.getRedYellowGreenState(tls))
    pedestrian_rows(ped_pos, net.crossings, net.path_ids, ego, code, d0, rows, lookahead_m)

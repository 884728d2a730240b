"""End-to-end tests of the SUMO bridge (libsumo, in-process)."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from scenarios.registry import list_scenarios
from scenarios.sumo import Context, ObstacleKind, World, WorldAlreadyRunning
from scenarios.sumo.lanes import scene_lanes
from scenarios.sumo.reference import idm_accel
from scenarios.sumo.scene import ObstacleRows

pytest.importorskip("libsumo")


def run(world: World, seconds: float, v0: float = 13.0) -> None:
    sc = world.scene
    assert sc is not None
    while world.time_s < seconds - 1e-9:
        sc = world.step(idm_accel(sc, v0))


@pytest.mark.parametrize("sid", list_scenarios())
def test_scene_arrays(sid: str) -> None:
    with World(sid, np.random.default_rng(1), demand="medium", av_share=0.5,
               duration_s=120) as w:
        w.start()
        run(w, 60.0)
        sc = w.scene
        assert sc is not None
        n = sc.n
        assert n > 5 and sc.controlled.any()
        assert sc.speed_mps.shape == (n,) and sc.speed_mps.dtype == float
        assert sc.controlled.dtype == bool and len(sc.ids) == n == len(sc.lane_ids)
        m = len(sc.gap_m)
        assert sc.pairs.shape == (m, 2) and sc.pairs.dtype == np.int64
        assert sc.pair_kind.shape == (m,)
        assert (sc.pairs[:, 0] >= 0).all() and (sc.pairs[:, 1] >= -1).all()
        assert (sc.pairs < n).all()
        virtual = sc.pairs[:, 1] == -1
        assert (sc.pair_kind[virtual] != ObstacleKind.VEHICLE).all()
        assert sc.controlled[sc.pairs[virtual, 0]].all()  # obstacles for AVs only
        assert sc.lat_pairs.shape == (len(sc.lat_gap_m), 2)
        assert sc.controlled[sc.lat_pairs[:, 0]].all()
        assert set(np.unique(sc.context[~sc.controlled])) <= {-1}
        assert ((sc.context[sc.controlled] >= 0) & (sc.context[sc.controlled] <= 7)).all()
        assert sum(w.throughput_vph().values()) > 0


def test_gap_is_bumper_to_bumper() -> None:
    with World("highway-merge-v0", np.random.default_rng(2), av_share=0.3,
               duration_s=120) as w:
        w.start()
        run(w, 40.0, 30.0)
        sc = w.scene
        assert sc is not None
        veh = sc.pairs[:, 1] >= 0
        fol, lead = sc.pairs[veh, 0], sc.pairs[veh, 1]
        same = np.array([sc.lane_ids[a] == sc.lane_ids[b] for a, b in zip(fol, lead,
                                                                               strict=True)])
        assert same.sum() > 10
        f, ld = fol[same], lead[same]
        expect = sc.lane_pos_m[ld] - sc.length_m[ld] - sc.lane_pos_m[f]
        assert np.allclose(sc.gap_m[veh][same], expect, atol=1e-6)
        # lateral neighbours: none on the right of lane 0, the side's lane index is ego's +/- 1
        assert len(sc.lat_gap_m) > 0
        ego, other = sc.lat_pairs[:, 0], sc.lat_pairs[:, 1]
        assert not ((sc.lane_index[ego] == 0) & (sc.lat_side == -1)).any()
        on_edge = np.array([sc.lane_ids[a].rsplit("_", 1)[0] == sc.lane_ids[b].rsplit("_", 1)[0]
                            for a, b in zip(ego, other, strict=True)])
        d = (sc.lane_index[other] - sc.lane_index[ego])[on_edge]
        assert np.array_equal(d, sc.lat_side[on_edge].astype(np.int64))


def test_second_libsumo_world_is_an_error() -> None:
    with World("roundabout-v0", np.random.default_rng(0), duration_s=60) as w:
        w.start()
        other = World("roundabout-v0", np.random.default_rng(0), duration_s=60)
        with pytest.raises(WorldAlreadyRunning):
            other.start()
    with World("roundabout-v0", np.random.default_rng(0), duration_s=60) as w2:
        w2.start()  # fine once the first is closed


def test_acceleration_is_exact_ballistic() -> None:
    with World("highway-merge-v0", np.random.default_rng(0), av_share=1.0,
               duration_s=120) as w:
        sc = w.start()
        # below the lane limit (33.3 m/s), where the bridge passes commands unchanged
        ok = sc.controlled & (sc.speed_mps > 5) & (sc.speed_mps < 30)
        while not ok.any():
            sc = w.step(np.where(sc.speed_mps > 30, -3.0, 0.0))
            ok = sc.controlled & (sc.speed_mps > 5) & (sc.speed_mps < 30)
        i = int(np.flatnonzero(ok)[0])
        vid, v, x = sc.ids[i], float(sc.speed_mps[i]), float(sc.lane_pos_m[i])
        lane = sc.lane_ids[i]
        for a in (-1.5, 0.7, -3.0):
            acc = np.zeros(sc.n)
            acc[i] = a
            sc = w.step(acc)
            j = sc.index()[vid]
            assert sc.lane_ids[j] == lane
            v2 = v + a * w.dt
            assert sc.speed_mps[j] == pytest.approx(v2, abs=1e-9)
            assert sc.lane_pos_m[j] - x == pytest.approx((v + v2) / 2 * w.dt, abs=1e-6)
            assert sc.accel_mps2[j] == pytest.approx(a, abs=1e-6)
            v, x, i = v2, float(sc.lane_pos_m[j]), j


def trajectories(seed: int, steps: int) -> list[tuple[list[str], np.ndarray]]:
    out = []
    with World("intersection-v0", np.random.default_rng(seed), av_share=0.3,
               duration_s=120) as w:
        sc = w.start()
        for _ in range(steps):
            sc = w.step(idm_accel(sc, 13.0))
            out.append((list(sc.ids), np.concatenate([sc.xy_m.ravel(), sc.speed_mps])))
    return out


def test_same_seed_same_trajectories() -> None:
    a, b, c = trajectories(7, 400), trajectories(7, 400), trajectories(8, 400)
    assert all(x[0] == y[0] and np.array_equal(x[1], y[1]) for x, y in zip(a, b, strict=True))
    assert any(x[0] != y[0] or not np.array_equal(x[1], y[1]) for x, y in zip(a, c, strict=True))


def test_collision_recorded_with_fault() -> None:
    with World("highway-merge-v0", np.random.default_rng(0), demand="heavy", av_share=0.5,
               duration_s=120) as w:
        sc = w.start()
        for _ in range(1500):
            sc = w.step(np.where(sc.controlled, 3.0, np.nan))  # AVs floor it, no checks
            if w.collisions.events:
                break
        ev = w.collisions.events
        assert ev and ev[0].controlled_involved
        counts = w.collisions.counts()
        assert counts["total"] == len(ev)
        assert counts["controlled_at_fault"] == sum(e.controlled_at_fault for e in ev)
        assert any(e.controlled_at_fault and e.collider_type == "av" for e in ev)


def test_red_light_and_contexts_at_intersection() -> None:
    seen_kinds: set[int] = set()
    seen_ctx: set[int] = set()
    with World("intersection-v0", np.random.default_rng(0), demand="heavy", av_share=0.5,
               duration_s=200) as w:
        sc = w.start()
        while w.time_s < 150:
            sc = w.step(idm_accel(sc, 13.0))
            seen_kinds |= set(sc.pair_kind.tolist())
            seen_ctx |= set(sc.context[sc.controlled].tolist())
        assert w.collisions.counts()["controlled_at_fault"] <= 1
    assert {ObstacleKind.RED_LIGHT, ObstacleKind.CONFLICT, ObstacleKind.PEDESTRIAN} <= seen_kinds
    assert {Context.STOPPED_AT_RED_LIGHT, Context.CAR_FOLLOWING} <= seen_ctx


def test_merge_and_roundabout_contexts() -> None:
    for sid, ctx, kind in (("highway-merge-v0", Context.ON_RAMP_MERGE, ObstacleKind.LANE_END),
                           ("roundabout-v0", Context.ROUNDABOUT_ENTRY, ObstacleKind.CONFLICT)):
        seen: set[int] = set()
        kinds: set[int] = set()
        with World(sid, np.random.default_rng(0), av_share=0.5, duration_s=120) as w:
            sc = w.start()
            while w.time_s < 115 and not (ctx in seen and kind in kinds):
                sc = w.step(idm_accel(sc, 13.0))
                seen |= set(sc.context[sc.controlled].tolist())
                kinds |= set(sc.pair_kind.tolist())
            assert w.collisions.counts()["controlled_at_fault"] == 0, sid
        assert ctx in seen and kind in kinds, sid


def test_traci_backend_same_api() -> None:
    if not (shutil.which("sumo") or (Path(sys.executable).parent / "sumo").exists()):
        pytest.skip("sumo binary (eclipse-sumo) not installed")
    pytest.importorskip("traci")
    with World("roundabout-v0", np.random.default_rng(0), duration_s=60,
               backend="traci") as w:
        sc = w.start()
        for _ in range(100):
            sc = w.step(idm_accel(sc, 10.0))
        assert sc.n > 0 and sc.pairs.shape[1] == 2


def test_overlapping_vehicles_have_gap_zero_and_are_flagged() -> None:
    rows = ObstacleRows()
    rows.extend(np.array([[0, 1], [2, 1]]), np.array([5.0, -2.96]), ObstacleKind.VEHICLE)
    rows.add(0, -1, 3.0, ObstacleKind.RED_LIGHT)
    pairs, gaps, kinds = rows.arrays()
    assert gaps.tolist() == [5.0, 0.0, 3.0]
    assert rows.overlap().tolist() == [False, True, False]
    assert pairs.shape == (3, 2) and kinds.tolist() == [0, 0, 1]
    # in SUMO: AVs flooring it collide; with action "warn" the vehicles stay overlapped
    seen_overlap = False
    with World("highway-merge-v0", np.random.default_rng(0), demand="heavy", av_share=0.5,
               duration_s=120) as w:
        sc = w.start()
        for _ in range(1500):
            sc = w.step(np.where(sc.controlled, 3.0, np.nan))
            assert (sc.gap_m >= 0.0).all() and (sc.lat_gap_m >= 0.0).all()
            assert sc.overlap.shape == sc.gap_m.shape and sc.overlap.dtype == bool
            assert sc.lat_overlap.shape == sc.lat_gap_m.shape
            assert (sc.gap_m[sc.overlap] == 0.0).all()
            seen_overlap |= bool(sc.overlap.any())
            if seen_overlap and w.collisions.events:
                break
    assert seen_overlap


def test_remove_between_steps() -> None:
    # libsumo keeps the subscriptions of a vehicle removed between steps unless they are
    # dropped, and the next step then fails with "Vehicle ... is not known"
    with World("highway-merge-v0", np.random.default_rng(0), demand="medium", av_share=0.5,
               duration_s=60, collision_action="warn") as w:
        sc = w.start()
        while sc.n < 3 or not sc.controlled.any():
            sc = w.step()
        gone = [sc.ids[0], sc.ids[int(sc.controlled_idx[0])]]
        for vid in gone:
            w.remove(vid)
        w.remove(gone[0])  # a second removal is a no-op
        w.apply(np.zeros(sc.n), np.ones(sc.n))  # the stale scene skips removed vehicles
        for _ in range(5):
            sc = w.step()
            assert not set(gone) & set(sc.ids)


def test_commands_stay_within_lane_limit_and_vtype_bounds() -> None:
    """Full throttle and then a hard-braking request: the bridge never lets a controlled
    vehicle pass its lane's speed limit nor leave the vType's [-decel, accel] interval."""
    with World("highway-merge-v0", np.random.default_rng(3), av_share=1.0,
               duration_s=120) as w:
        sc = w.start()
        clipped = 0
        for k in range(900):
            cmd = 9.0 if k < 800 else -20.0
            prev, n_events = sc, len(w.collisions.events)
            sent = w.bounded_accel(sc, sc.controlled_idx, np.full(len(sc.controlled_idx), cmd))
            assert np.all((sent >= -6.0 - 1e-9) & (sent <= 3.0 + 1e-9))
            sc = w.step(np.where(sc.controlled, cmd, np.nan))
            clipped += w.last_clipped
            hit = {v for e in w.collisions.events[n_events:] for v in (e.collider, e.victim)}
            got = scene_lanes(sc)
            assert got is not None
            limit = got[0].speed[got[1]]
            index = prev.index()
            for j in sc.controlled_idx.tolist():
                i = index.get(sc.ids[j])
                if i is None or prev.lane_ids[i] != sc.lane_ids[j] or sc.ids[j] in hit:
                    continue  # entered, changed lane or collided this step
                # SUMO itself may stop a vehicle harder (the end of a lane), never faster
                a = (sc.speed_mps[j] - prev.speed_mps[i]) / w.dt
                assert a <= 3.0 + 1e-6, (sc.ids[j], a)
                assert sc.speed_mps[j] <= max(limit[j], prev.speed_mps[i]) + 1e-6
        assert clipped > 0


def test_a_lane_change_into_a_place_taken_alongside_is_not_executed() -> None:
    """Lane-change mode 256: SUMO refuses a requested change whose target place is taken when
    it makes the change (a human two lanes over can take the gap the shield checked in the
    same step: heavy highway merge, t = 415.0 s, docs/scenarios.md). With mode 0 the change
    below is executed and SUMO reports a side collision."""
    with World("highway-merge-v0", np.random.default_rng(0), demand="heavy", av_share=0.5,
               duration_s=120) as w:
        sc = w.start()
        tried = 0
        for _ in range(900):
            lc = np.zeros(sc.n, dtype=int)
            alongside = np.flatnonzero(sc.lat_overlap)
            wants: dict[str, tuple[str, int]] = {}
            for k in alongside.tolist():
                ego, other = (int(x) for x in sc.lat_pairs[k])
                if sc.ids[ego] not in wants and sc.lane_ids[ego][0] != ":":
                    lc[ego] = int(sc.lat_side[k])
                    wants[sc.ids[ego]] = (sc.lane_ids[ego], other)
            before = len(w.collisions.events)
            sc = w.step(idm_accel(sc, 13.0), lc)
            index = sc.index()
            for vid, (lane, _other) in wants.items():
                if vid in index and sc.lane_ids[index[vid]][0] != ":":
                    assert sc.lane_ids[index[vid]] == lane, vid  # the change was refused
                    tried += 1
            sides = [e for e in w.collisions.events[before:] if e.kind == "side"]
            assert sides == [], sides
            if tried >= 5:
                break
        assert tried >= 5

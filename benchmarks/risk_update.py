"""Cost of the risk update: N=1000 vehicles x K=256 particles, and 20 vehicles per step.

Measured in one run:

- particle-filter update alone and the whole estimator update from features (particle filter,
  Kalman, logistic, ensemble) at N=1000, K=256;
- feature extraction at N=1000;
- the whole per-step risk update for 20 vehicles (features from the scene + estimator), against
  one libsumo step of the medium highway-merge scenario (when libsumo is available): every
  member run (``EnsembleConfig.update_unweighted_members = True``) with K = 64 particles (the
  ``default`` keys, named when that was the default), with K = 256, and with the members of
  ensemble weight 0 skipped (``update_unweighted_members = False``, the
  ``weighted_members_only`` keys: the default now); and its parts (features, particle
  filter) at 20 vehicles;
- the same default 20-vehicle risk step timed *interleaved* with the libsumo steps (one risk
  step after each SUMO step, ``*_interleaved_*`` keys): on a shared machine whose load
  changes from second to second this ratio is the robust one, since both medians come from
  the same seconds;
- the reference is the world's step (``World.step``: commands, SUMO's step and the scene the
  risk update reads); SUMO's ``simulationStep`` inside it is timed too (``*_simulation_step``
  keys: the libsumo call alone, the stricter reading of "one libsumo step");
- the 1-minute load average at the start and at the end of the run.

Prints a table and writes JSON atomically. Usage:
python benchmarks/risk_update.py [--repeats 50] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.risk import (
    FEATURE_NAMES,
    ArrayScene,
    FeatureExtractor,
    RiskEstimator,
    load_default_params,
)
from rarl_safe.risk.config import EnsembleConfig, ParticleFilterConfig, RiskConfig
from rarl_safe.risk.particle import ParticleFilter


def traffic_scene(n: int, rng: np.random.Generator, lanes: int = 3) -> ArrayScene:
    """A three-lane road, vehicles about 25 m apart in each lane, each following the one ahead
    in its lane; a human every fifth vehicle."""
    idx = np.arange(n)
    lane, slot = idx % lanes, idx // lanes
    x = slot * 25.0 + rng.uniform(-3.0, 3.0, n)
    xy = np.stack([x, lane * 3.5], axis=1)
    follower = idx[idx < n - lanes]  # the next slot of its lane is ahead (larger x)
    leader = follower + lanes
    pairs = np.stack([follower, leader], axis=1)
    gap = x[leader] - x[follower] - 5.0
    return ArrayScene(ids=[f"veh{i}" for i in idx], speed_mps=rng.uniform(15.0, 30.0, n),
                        accel_mps2=rng.normal(0.0, 0.5, n), lane_index=lane, xy_m=xy,
                        controlled=idx % 5 != 0, pairs=pairs, gap_m=np.maximum(gap, 0.5))


def median_s(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def libsumo_step_s(repeats: int, between: Callable[[], object] | None = None,
                   ) -> tuple[float, float | None, float] | None:
    """Median wall time of one step of highway-merge-v0 at medium demand (``World.step``:
    commands, SUMO's step, the scene), after 60 s warm-up; when ``between`` is given, the
    median time of one call of it made after each step; and the median of SUMO's own
    ``simulationStep`` inside those steps (the libsumo call alone, with the world's
    subscriptions)."""
    try:
        from scenarios.sumo import World
        from scenarios.sumo.reference import idm_accel
    except ImportError:
        return None
    with World("highway-merge-v0", np.random.default_rng(0), demand="medium",
               duration_s=600.0) as world:
        scene = world.start()
        while world.time_s < 60.0:
            scene = world.step(idm_accel(scene))
        sumo: Any = world.sumo
        real_step = sumo.simulationStep
        sim_times: list[float] = []

        def timed_step(*args: object) -> object:
            start = time.perf_counter()
            out = real_step(*args)
            sim_times.append(time.perf_counter() - start)
            return out

        times, other = [], []
        sumo.simulationStep = timed_step  # libsumo is a module: restored below
        try:
            for _ in range(repeats):
                accel = idm_accel(scene)
                start = time.perf_counter()
                scene = world.step(accel)
                times.append(time.perf_counter() - start)
                if between is not None:
                    start = time.perf_counter()
                    between()
                    other.append(time.perf_counter() - start)
        finally:
            sumo.simulationStep = real_step
    return (statistics.median(times), statistics.median(other) if other else None,
            statistics.median(sim_times))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).parent / "results" / "risk_update.json")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    rng = np.random.default_rng(0)
    params = load_default_params()
    big = traffic_scene(1000, rng)
    features = FeatureExtractor().extract(big)
    pf = ParticleFilter(ParticleFilterConfig(n_particles=256), params.base_rate, 0.9,
                        np.random.default_rng(1))
    llr = params.log_likelihood_ratio(params.standardise(features))
    every = EnsembleConfig(update_unweighted_members=True)  # all three members, as before
    estimator = RiskEstimator(params, np.random.default_rng(2), RiskConfig(ensemble=every))
    small = traffic_scene(20, rng)
    small_estimator = RiskEstimator(params, np.random.default_rng(3), RiskConfig(ensemble=every))
    k256 = RiskEstimator(params, np.random.default_rng(3),
                         RiskConfig(particle=ParticleFilterConfig(n_particles=256),
                                    ensemble=every))
    lean = RiskEstimator(params, np.random.default_rng(3),  # the default since 2026-12-22
                         RiskConfig(ensemble=EnsembleConfig(update_unweighted_members=False)))
    small_features = FeatureExtractor().extract(small)
    small_llr = params.log_likelihood_ratio(params.standardise(small_features))
    small_pf = ParticleFilter(ParticleFilterConfig(), params.base_rate, 0.9,
                              np.random.default_rng(4), evidence_weight=1.0)
    small_extractor = FeatureExtractor()
    result: dict[str, Any] = {
        "default_n_particles": ParticleFilterConfig().n_particles,
        "particle_evidence_weight": params.particle_evidence_weight,
        "ensemble_weights": params.ensemble_weights.tolist(),
        "n_particles": 256,
        "features": list(FEATURE_NAMES),
        "pf_update_n1000_s": median_s(lambda: pf.update(big.ids, llr), args.repeats),
        "estimator_update_from_features_n1000_s": median_s(
            lambda: estimator.update_features(big.ids, features), args.repeats),
        "feature_extraction_n1000_s": median_s(
            lambda: FeatureExtractor().extract(big), max(args.repeats // 5, 3)),
        "risk_step_n20_s": median_s(lambda: small_estimator.update(small), args.repeats * 4),
        "risk_step_n20_k256_s": median_s(lambda: k256.update(small), args.repeats * 4),
        "risk_step_n20_weighted_members_only_s": median_s(lambda: lean.update(small),
                                                          args.repeats * 4),
        "feature_extraction_n20_s": median_s(lambda: small_extractor.extract(small),
                                             args.repeats * 4),
        "pf_update_n20_k64_s": median_s(lambda: small_pf.update(small.ids, small_llr),
                                        args.repeats * 4),
    }
    timed = libsumo_step_s(args.repeats * 4)
    sumo = timed[0] if timed else None
    result["libsumo_step_highway_medium_s"] = sumo
    sim = timed[2] if timed else None
    result["libsumo_simulation_step_s"] = sim
    for key in ("risk_step_n20", "risk_step_n20_k256", "risk_step_n20_weighted_members_only"):
        result[f"{key}_over_libsumo_step"] = result[f"{key}_s"] / sumo if sumo else None
        result[f"{key}_over_simulation_step"] = result[f"{key}_s"] / sim if sim else None
    interleaved = libsumo_step_s(args.repeats * 4, lambda: small_estimator.update(small))
    if interleaved is not None and interleaved[1] is not None:
        result["libsumo_step_interleaved_s"] = interleaved[0]
        result["risk_step_n20_interleaved_s"] = interleaved[1]
        result["risk_step_n20_interleaved_over_libsumo_step"] = interleaved[1] / interleaved[0]
        result["simulation_step_interleaved_s"] = interleaved[2]
        result["risk_step_n20_interleaved_over_simulation_step"] = (interleaved[1]
                                                                   / interleaved[2])
    # the machine's 1-minute load average at the start and at the end: the timings are only
    # comparable between runs under similar load (the ratios are measured in one run)
    result["load_average_1min_start"] = load_before[0]
    result["load_average_1min_end"] = os.getloadavg()[0]
    for key, value in result.items():
        if key.startswith("load_average"):
            print(f"{key:45s} {value:10.2f}")
        elif isinstance(value, float):
            print(f"{key:45s} {value * 1e3:10.3f} ms" if key.endswith("_s") else
                  f"{key:45s} {value:10.3f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=args.out.parent, delete=False, suffix=".tmp") as fh:
        json.dump(result, fh, indent=2)
    os.replace(fh.name, args.out)
    return result


if __name__ == "__main__":
    main()

"""Renderers of docs/tables.py for the benchmark results of docs/wrappers.md, docs/risk.md,
docs/scenarios.md, docs/learners/ and docs/compare.md (benchmarks/results/*.json and
docs/risk/risk_update_loaded.json)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tables_common import _table, load

CONTROLLERS = ("sumo", "idm", "random", "careless")


def _span(values: list[float]) -> str:
    """``lo to hi`` of ``values`` (one figure when they agree to two decimals; - when none)."""
    if not values:
        return "-"
    lo, hi = f"{min(values):.2f}", f"{max(values):.2f}"
    return lo if lo == hi else f"{lo} to {hi}"


def shield_controllers(root: Path) -> str:
    """docs/wrappers.md: benchmarks/shield_controllers.py, per built-in controller and in all.

    The throughput ratio (shielded / unshielded) is taken where the benchmark applies its
    target: runs whose unshielded twin had no at-fault collision."""
    d = load(root, "benchmarks/results/shield_controllers.json")
    rows = []
    for controller in (*CONTROLLERS, None):
        runs = [r for r in d["runs"] if controller in (None, r["controller"])]
        shielded = [r["shielded"] for r in runs]
        applies = [r for r in runs if r["throughput_target_applies"]]
        ratios = [r["throughput_ratio"] for r in applies if r["throughput_ratio"] is not None]
        clean = [r for r in applies if not r["unshielded"]["collisions_total"]]
        rows.append([
            "all" if controller is None else f"`{controller}`", str(len(runs)),
            f"{sum(x['collisions_at_fault'] for x in shielded)} / "
            f"{sum(r['unshielded']['collisions_at_fault'] for r in runs)}",
            str(sum(x["fallback_steps"] for x in shielded)),
            f"{100 * sum(x['intervention_rate'] for x in shielded) / len(shielded):.0f} %",
            _span(ratios),
            f"{sum(r['throughput_within_10pct'] for r in applies)} of {len(applies)}",
            f"{sum(r['throughput_within_10pct'] for r in clean)} of {len(clean)}"])
    return _table(["controller", "runs", "at-fault collisions (shield / none)",
                   "fallback vehicle-steps", "mean intervention rate",
                   "throughput ratio shield / none", "within 10 %",
                   "within 10 %, no collision at all unshielded"], rows)


HIGHWAY_ENV = ("benchmarks/results/shield_highway_env.json",
               "benchmarks/results/shield_highway_env_junctions.json")


def shield_highway_env(root: Path) -> str:
    """docs/wrappers.md: benchmarks/shield_highway_env.py, per env and agent, and in all."""
    rows = []
    episodes = crashes_shielded = crashes_unshielded = capped = 0
    for rel in HIGHWAY_ENV:
        d = load(root, rel)
        for key, v in d["summary"].items():
            env, agent = key.split("/")
            n_capped = sum(1 for r in d["runs"]
                           if r["env"] == env and r["agent"] == agent and r["shield"]
                           and r["capped"])
            rows.append([f"`{env}`", agent, str(v["crashes_shielded"]),
                         str(v["crashes_unshielded"]), str(v["episodes"]), str(n_capped),
                         f"{100 * v['intervention_rate']:.0f} %",
                         f"{v['mean_speed_shielded_mps']:.1f} / "
                         f"{v['mean_speed_unshielded_mps']:.1f}"])
            episodes += v["episodes"]
            crashes_shielded += v["crashes_shielded"]
            crashes_unshielded += v["crashes_unshielded"]
            capped += n_capped
    rows.append(["all", "", str(crashes_shielded), str(crashes_unshielded), str(episodes),
                 str(capped), "", ""])
    return _table(["env", "agent", "crashes with shield", "crashes without", "episodes",
                   "capped with shield", "intervened frames",
                   "mean speed m/s (shield / none)"], rows).replace("| --- " * 8 + "|",
                                                                    "|---" * 8 + "|")



def _risk_update(root: Path, rel: str, default: str, digits: int) -> str:
    """benchmarks/risk_update.py's output ``rel``: the 20-vehicle risk step over both SUMO
    references (the world's step and SUMO's ``simulationStep`` call), then the parts; the
    ``default`` step's ratios in bold, ratios to ``digits`` decimals."""
    d = load(root, rel)

    def ms(seconds: float) -> str:
        return f"{seconds * 1e3:.3f} ms"

    def step(label: str, key: str) -> list[str]:
        mark = "**" if key == default else ""
        return [label, ms(d[f"{key}_s"]),
                f"{mark}{d[f'{key}_over_libsumo_step']:.{digits}f}{mark}",
                f"{mark}{d[f'{key}_over_simulation_step']:.{digits}f}{mark}"]

    rows = [
        step(f"whole risk step, every member (K = {d['default_n_particles']})", "risk_step_n20"),
        step("the same, interleaved with the SUMO steps", "risk_step_n20_interleaved"),
        step(f"K = {d['n_particles']}", "risk_step_n20_k256"),
        step("members of ensemble weight 0 skipped", "risk_step_n20_weighted_members_only"),
        [f"parts: features {ms(d['feature_extraction_n20_s'])}, particle filter "
         f"{ms(d['pf_update_n20_k64_s'])}", "", "", ""],
        [f"N = 1000: particle filter (K = {d['n_particles']}) "
         f"{d['pf_update_n1000_s'] * 1e3:.1f} ms, estimator from features "
         f"{d['estimator_update_from_features_n1000_s'] * 1e3:.1f} ms, features "
         f"{d['feature_extraction_n1000_s'] * 1e3:.1f} ms", "", "", ""],
    ]
    return _table(["20 vehicles, per step", "time",
                   f"over `World.step` ({ms(d['libsumo_step_highway_medium_s'])})",
                   f"over `simulationStep` ({ms(d['libsumo_simulation_step_s'])})"], rows)


def risk_update(root: Path) -> str:
    """docs/risk.md: the committed quiet-machine run of benchmarks/risk_update.py."""
    return _risk_update(root, "benchmarks/results/risk_update.json", "risk_step_n20", 2)


def risk_update_loaded(root: Path) -> str:
    """docs/risk.md: the same benchmark on the loaded machine after the 2026-12-22 changes."""
    return _risk_update(root, "docs/risk/risk_update_loaded.json",
                        "risk_step_n20_weighted_members_only", 3)



def env_step(root: Path) -> str:
    """docs/scenarios.md: benchmarks/env_step.py, mean step times in microseconds."""
    d = load(root, "benchmarks/results/env_step.json")
    rows = [[f"`{r['scenario']}`", r["demand"], f"{r['controlled_mean']:.1f}",
             *(f"{r[k]:.0f}" for k in ("bare_step_us", "floor_min_step_us", "floor_read_step_us",
                                       "floor_api_step_us", "env_step_us")),
             f"{r['ratio']:.2f}", f"{r['floor_api_ratio']:.2f}"] for r in d["rows"]]
    return _table(["scenario", "demand", "controlled", "bare", "floor min", "floor read",
                   "floor read + API", "env", "env / bare", "floor read + API / bare"],
                  rows).replace("| --- " * 10 + "|", "|---" * 10 + "|")


def _share(x: float) -> str:
    return f"{100 * x:.0f} %"


def junction_collisions(root: Path) -> str:
    """docs/scenarios.md: benchmarks/junction_collisions.py, per scenario."""
    d = load(root, "benchmarks/results/junction_collisions.json")
    rows = [[f"`{name}`", str(v["junction_collisions_with_check"]),
             str(v["junction_collisions_unreported"]), str(v["junction_collisions_reported_late"]),
             f"{_share(v['share_unreported'])} (seeds: "
             f"{_share(v['share_unreported_min_over_seeds'])} to "
             f"{_share(v['share_unreported_max_over_seeds'])})"]
            for name, v in d["summary"].items()]
    return _table(["scenario", "junction collisions (with the check)",
                   "never reported without it", "reported later without it",
                   "share never reported"], rows).replace("| --- " * 5 + "|", "|---" * 5 + "|")



AB = "benchmarks/results/train_throughput_ab"


def _verdict(ok: bool) -> str:
    return "met" if ok else "missed"


def _on_off(shield: bool) -> str:
    return "on" if shield else "off"


def train_throughput_ab(root: Path) -> str:
    """docs/learners/throughput.md: pass 1 of benchmarks/train_throughput_ab.py."""
    d = load(root, f"{AB}.json")
    rows = [[f"`{r['method']}`", _on_off(r["shield"]), f"{r['av_share']:.3f}",
             f"{r['mean_agents']:.1f}", "yes" if r["agents_identical_across_builds"] else "no",
             f"{r['baseline_env_steps_per_cpu_s']:.1f}", f"{r['new_env_steps_per_cpu_s']:.1f}",
             f"{r['ratio']:.2f}", _verdict(r["target_met"])] for r in d["results"]]
    return _table(["method", "shield", "AV share", "agents", "same agents both builds",
                   "`c896ccc`", "new", "ratio", f"target {d['target_ratio']:g}x"],
                  rows).replace("| --- " * 9 + "|", "|---" * 9 + "|")


def train_throughput_ab_passes(root: Path) -> str:
    """docs/learners/throughput.md: both passes side by side and the ratio of their means."""
    one, two = load(root, f"{AB}.json"), load(root, f"{AB}_pass2.json")
    second = {(r["method"], r["shield"]): r for r in two["results"]}
    rows = []
    for a in one["results"]:
        b = second[(a["method"], a["shield"])]
        base = a["baseline_env_steps_per_cpu_s"] + b["baseline_env_steps_per_cpu_s"]
        new = a["new_env_steps_per_cpu_s"] + b["new_env_steps_per_cpu_s"]
        rows.append([f"`{a['method']}`", _on_off(a["shield"]),
                     *(f"{r[k]:.1f}" if k != "ratio" else f"{r[k]:.2f}" for r in (a, b)
                       for k in ("baseline_env_steps_per_cpu_s", "new_env_steps_per_cpu_s",
                                 "ratio")),
                     f"{new / base:.2f}", _verdict(new / base >= one["target_ratio"])])
    return _table(["method", "shield", "`c896ccc` pass 1", "new pass 1", "ratio pass 1",
                   "`c896ccc` pass 2", "new pass 2", "ratio pass 2", "ratio of the means",
                   f"target {one['target_ratio']:g}x"],
                  rows).replace("| --- " * 10 + "|", "|---" * 10 + "|")


def train_throughput_ab_summary(root: Path) -> dict[str, float]:
    """Over the rows of both A/B passes: the ratio of the means (``means_min``, ``means_max``,
    ``means_geomean``), the single passes' ratios (``single_min``, ``single_max``), and the
    spread of the baseline's repeats of the ``macpo`` off rerun (``macpo_off_spread``: largest
    over smallest, less 1)."""
    one, two = load(root, f"{AB}.json"), load(root, f"{AB}_pass2.json")
    second = {(r["method"], r["shield"]): r for r in two["results"]}
    means, singles = [], []
    for a in one["results"]:
        b = second[(a["method"], a["shield"])]
        means.append((a["new_env_steps_per_cpu_s"] + b["new_env_steps_per_cpu_s"])
                     / (a["baseline_env_steps_per_cpu_s"] + b["baseline_env_steps_per_cpu_s"]))
        singles += [a["ratio"], b["ratio"]]
    rerun = load(root, f"{AB}_macpo_off.json")["results"][0]["runs"]["baseline"]
    rates = [r["env_steps_per_cpu_s"] for r in rerun]
    return {"means_min": min(means), "means_max": max(means),
            "means_geomean": math.prod(means) ** (1 / len(means)),
            "single_min": min(singles), "single_max": max(singles),
            "macpo_off_spread": max(rates) / min(rates) - 1}


def env_step_medium(root: Path) -> str:
    """docs/learners/throughput.md: benchmarks/env_step.py at medium demand, with the
    safety wrapper against SUMO's ``simulationStep``."""
    d = load(root, "benchmarks/results/env_step_medium.json")
    rows = [[f"`{r['scenario']}`", f"{r['controlled_mean']:.1f}",
             *(f"{r[k]:.0f}" for k in ("bare_step_us", "floor_api_step_us", "env_step_us")),
             f"{r['env_over_api_floor']:.2f}",
             _verdict(r["env_over_api_floor"] <= d["target_env_over_api_floor"]),
             f"{r['wrapper_step_us']:.0f}", f"{r['wrapper_sumo_step_us']:.0f}",
             f"{r['wrapper_over_sumo_step']:.2f}",
             _verdict(r["wrapper_over_sumo_step"] <= d["target_wrapper_over_sumo_step"])]
            for r in d["rows"]]
    return _table(["scenario", "controlled", "bare", "floor read + API", "env", "env / floor",
                   f"target {d['target_env_over_api_floor']:g}", "wrapper own",
                   "`simulationStep`", "wrapper / `simulationStep`",
                   f"target {d['target_wrapper_over_sumo_step']:g}"],
                  rows).replace("| --- " * 11 + "|", "|---" * 11 + "|")


def env_step_medium_summary(root: Path) -> dict[str, float]:
    """Ranges over the rows of benchmarks/results/env_step_medium.json: the env over its
    read + API floor (``floor_min``, ``floor_max``) and the wrapper over ``simulationStep``
    (``wrapper_min``, ``wrapper_max``)."""
    rows = load(root, "benchmarks/results/env_step_medium.json")["rows"]
    floor = [r["env_over_api_floor"] for r in rows]
    wrapper = [r["wrapper_over_sumo_step"] for r in rows]
    return {"floor_min": min(floor), "floor_max": max(floor), "wrapper_min": min(wrapper),
            "wrapper_max": max(wrapper)}


def env_step_medium_c896ccc(root: Path) -> str:
    """docs/learners/throughput.md: the same script on the old build ``c896ccc``."""
    d = load(root, "benchmarks/results/env_step_medium_c896ccc.json")
    rows = [[f"`{r['scenario']}`", f"{r['env_over_api_floor']:.2f}",
             f"{r['wrapper_over_sumo_step']:.2f}"] for r in d["rows"]]
    return _table(["scenario", "env / floor", "wrapper / `simulationStep`"],
                  rows).replace("| --- " * 3 + "|", "|---" * 3 + "|")



def train_throughput(root: Path) -> str:
    """docs/learners/index.md: benchmarks/train_throughput.py, every method, shield off and on."""
    d = load(root, "benchmarks/results/train_throughput.json")
    rows = [[f"`{r['method']}`", _on_off(r["shield"]), f"{r['av_share']:.3f}",
             f"{r['mean_agents']:.1f} ({r['min_agents']}-{r['max_agents']})",
             f"{r['mean_vehicles']:.0f}", f"{r['env_steps_per_s']:.1f}",
             f"{r['env_steps_per_cpu_s']:.1f}", f"{r['agent_steps_per_s']:.0f}",
             f"{r['agent_steps_per_cpu_s']:.0f}",
             f"{r['env_steps_per_cpu_s_ratio_to_unshielded']:.2f}",
             str(r["updates_in_window"])] for r in d["results"]]
    return _table(["method", "shield", "AV share", "agents (min-max)", "vehicles",
                   "env steps/s (wall)", "env steps per CPU s", "agent-steps/s (wall)",
                   "agent-steps per CPU s", "CPU ratio on/off", "updates"],
                  rows).replace("| --- " * 11 + "|", "|---" * 11 + "|")


def train_throughput_summary(root: Path) -> dict[str, float]:
    """Ranges over the rows of benchmarks/results/train_throughput.json, shield on and off:
    ``{on,off}_{cpu,agents,vehicles}_{min,max}`` and the on/off CPU ratio's ``ratio_min``,
    ``ratio_max``."""
    rows = load(root, "benchmarks/results/train_throughput.json")["results"]
    out: dict[str, float] = {}
    for side, shield in (("on", True), ("off", False)):
        for name, key in (("cpu", "env_steps_per_cpu_s"), ("agents", "mean_agents"),
                          ("vehicles", "mean_vehicles")):
            values = [r[key] for r in rows if r["shield"] is shield]
            out[f"{side}_{name}_min"], out[f"{side}_{name}_max"] = min(values), max(values)
    ratios = [r["env_steps_per_cpu_s_ratio_to_unshielded"] for r in rows if r["shield"]]
    out["ratio_min"], out["ratio_max"] = min(ratios), max(ratios)
    out["agents_min"] = min(out["on_agents_min"], out["off_agents_min"])
    out["agents_max"] = max(out["on_agents_max"], out["off_agents_max"])
    return out



def parallel_workers(root: Path) -> str:
    """docs/learners/throughput.md: benchmarks/parallel_workers.py, one row per worker count."""
    d = load(root, "benchmarks/results/parallel_workers.json")
    rows = [[str(r["workers"]), f"{r['env_steps_per_s']:.1f}", f"{r['main_cpu_s']:.2g}",
             f"{r['startup_s']:.1f} s", "yes" if r["dynamo_imported"] else "no"]
            for r in d["runs"]]
    return _table(["workers", "env steps per wall s", "main process CPU s",
                   f"start-up (build + {d['warmup_steps']} steps)", "`torch._dynamo` imported"],
                  rows).replace("| --- " * 5 + "|", "|---" * 5 + "|")


def parallel_workers_summary(root: Path) -> dict[str, float]:
    """The one-worker run of benchmarks/results/parallel_workers.json: its CPU seconds, wall
    seconds and their ratio (``cpu_share``, the share of a core it got)."""
    run = next(r for r in load(root, "benchmarks/results/parallel_workers.json")["runs"]
               if r["workers"] == 1)
    return {"cpu_s": run["main_cpu_s"], "wall_s": run["wall_s"],
            "cpu_share": run["main_cpu_s"] / run["wall_s"]}


#: Figures derived from result files, for inline values whose source is ``derived:NAME``.
DERIVED: dict[str, Callable[[Path], Any]] = {
    "train_throughput": train_throughput_summary,
    "parallel_workers": parallel_workers_summary,
    "train_throughput_ab": train_throughput_ab_summary,
    "env_step_medium": env_step_medium_summary,
}

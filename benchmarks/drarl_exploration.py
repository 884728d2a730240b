"""DRARL's eq. 11 exploration schedules measured on the toy task (docs/learners/rarl.md):
the seed's logistic (exploration rises with risk) against the earlier reversal
(``risk-decreasing``), final evaluation return against the toy's optimum, seeds 0-2, the
learnability test's budget and overrides.

Usage: ``python benchmarks/drarl_exploration.py --out docs/learners/drarl_exploration.json``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

from rarl_safe.learners.rarl.drarl import TOY_OVERRIDES
from rarl_safe.learners.run import RunSpec, train_run
from rarl_safe.learners.toy import TOY_BUDGET_STEPS, TOY_SCENARIO


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2])
    args = ap.parse_args()
    rows: list[dict[str, Any]] = []
    for schedule in ("logistic", "risk-decreasing"):
        for seed in args.seeds:
            spec = RunSpec(method="drarl", scenario=TOY_SCENARIO, demand="medium", shield=False,
                           seed=seed, total_env_steps=TOY_BUDGET_STEPS,
                           eval_every_steps=TOY_BUDGET_STEPS, eval_episodes=5,
                           config_overrides={**TOY_OVERRIDES, "explore_schedule": schedule})
            with tempfile.TemporaryDirectory() as tmp:
                final = train_run(spec, Path(tmp))["evaluations"][-1]
            rows.append({"schedule": schedule, "seed": seed,
                         "return_mean": final["return_mean"], "cost_mean": final["cost_mean"],
                         "context_accuracy": final["context_accuracy"]})
            print(json.dumps(rows[-1]), flush=True)
    args.out.write_text(json.dumps({"budget_env_steps": TOY_BUDGET_STEPS, "runs": rows},
                                   indent=1))


if __name__ == "__main__":
    main()

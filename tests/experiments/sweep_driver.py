"""``python -m tests.experiments.sweep_driver OUT SLEEP_S [RUNS]``: a fake-learner sweep.

Started as a real subprocess by the resume test, which kills it midway and starts it again.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rarl_safe.experiments.profiles import PROFILES
from rarl_safe.experiments.sweep import SweepInterrupted, SweepOptions, run_sweep


def main(argv: list[str]) -> int:
    out, sleep_s = Path(argv[0]), float(argv[1])
    n_runs = int(argv[2]) if len(argv) > 2 else 6
    fields = PROFILES["smoke"].narrowed(methods=["mappo", "mappo-l", "macpo"]).spec_fields()
    fields = fields[:n_runs]
    for f in fields:
        f["config_overrides"] = {"sleep_s": sleep_s}
    options = SweepOptions(
        learner_module="tests.experiments.fake_learner", max_cpus=2, progress_every_s=0.5
    )
    try:
        summary = run_sweep(fields, out, options)
    except SweepInterrupted:
        return 130
    return 1 if summary.failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

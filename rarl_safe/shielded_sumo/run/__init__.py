"""The runner behind ``rarl-safe shield`` (docs/tutorial_shield.md): a scenario driven by a
controller, with the risk posterior and the shield in the loop; metrics, files, table."""

from rarl_safe.shielded_sumo.run.config import ShieldRunConfig
from rarl_safe.shielded_sumo.run.report import summary, table, write_outputs
from rarl_safe.shielded_sumo.run.runner import STEP_COLUMNS, run_shield

__all__ = ["STEP_COLUMNS", "ShieldRunConfig", "run_shield", "summary", "table", "write_outputs"]

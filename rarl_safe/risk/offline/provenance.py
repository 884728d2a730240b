"""When and at which commit an offline run ran (recorded in its JSON, cited by the docs)."""

from __future__ import annotations

import subprocess
from datetime import UTC, datetime
from pathlib import Path


def run_stamp() -> dict[str, str]:
    """``{"date_utc": "YYYY-MM-DD HH:MM", "commit": <short hash>}`` (the commit "unknown"
    outside a git checkout; "+dirty" when a tracked ``.py`` file has uncommitted changes: the
    outputs the runs write, data and docs, do not count)."""
    here = Path(__file__).parent
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, check=True, cwd=here).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                                "*.py"], capture_output=True, text=True, check=True,
                               cwd=here).stdout.strip()
        commit += "+dirty" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return {"date_utc": datetime.now(UTC).strftime("%Y-%m-%d %H:%M"), "commit": commit}

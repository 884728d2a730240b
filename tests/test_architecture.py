"""Architecture rules: import direction and import-time side effects."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _imported_top_levels(package: str) -> dict[str, set[str]]:
    found: dict[str, set[str]] = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        names: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
        found[str(path.relative_to(ROOT))] = names
    return found


@pytest.mark.parametrize("package", ["solvers", "scenarios"])
def test_lower_layers_import_nothing_from_rarl_safe(package: str) -> None:
    offenders = {f: n for f, n in _imported_top_levels(package).items() if "rarl_safe" in n}
    assert not offenders, f"{package} must not import rarl_safe: {sorted(offenders)}"


HEAVY = ("torch", "casadi", "libsumo", "cvxpy", "osqp", "z3", "traci")


@pytest.mark.parametrize(
    "module",
    ["rarl_safe", "rarl_safe.shield", "rarl_safe.risk", "rarl_safe.cli", "solvers", "scenarios"],
)
def test_import_is_light_and_silent(module: str) -> None:
    code = (
        "import sys, io, contextlib\n"
        "buf = io.StringIO()\n"
        "with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):\n"
        f"    import {module}\n"
        f"heavy = sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r})\n"
        "print(repr((heavy, buf.getvalue())))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    heavy, printed = eval(out.stdout.strip())
    assert heavy == [], f"importing {module} pulled in {heavy}"
    assert printed == "", f"importing {module} printed {printed!r}"

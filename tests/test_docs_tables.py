"""The measured tables and figures of docs/ match the committed result files they are rendered
from (docs/tables.py): a refit, a rerun or a hand edit that changes one without the other
fails here."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def tables() -> ModuleType:
    spec = importlib.util.spec_from_file_location("docs_tables", ROOT / "docs" / "tables.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_docs_tables_match_their_sources() -> None:
    stale = tables().run(ROOT, check=True)
    assert not stale, "run `python docs/tables.py`: " + "; ".join(stale)


def test_every_renderer_is_used_and_every_block_has_one() -> None:
    t = tables()
    text = "".join(p.read_text(encoding="utf-8") for p in (ROOT / "docs").rglob("*.md"))
    used = {m["name"] for m in t.BLOCK.finditer(text)}
    assert used == set(t.TABLES), (used ^ set(t.TABLES))
    assert len(list(t.VALUE.finditer(text))) >= 10


def test_a_changed_source_is_caught(tmp_path: Path) -> None:
    t = tables()
    for rel in ("docs/replay.md", "docs/shield.md", "benchmarks/results/shield_latency.json"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, tmp_path / rel)
    shutil.copytree(ROOT / "docs/results/replay", tmp_path / "docs/results/replay")
    assert t.run(tmp_path, check=True) == []
    lanker = tmp_path / "docs/results/replay/lanker.json"
    data = json.loads(lanker.read_text())
    data["context"]["accuracy"] = 0.5  # as after a refit of the recogniser
    lanker.write_text(json.dumps(data))
    stale = t.run(tmp_path, check=True)
    assert "docs/replay.md: table replay-shared-data" in stale
    assert "docs/replay.md: table replay-context" in stale
    assert any("value context.accuracy of docs/results/replay/lanker.json" in s for s in stale)
    assert t.run(tmp_path, check=False) and t.run(tmp_path, check=True) == []  # re-rendered
    assert "| 0.500 (0.587) |" in (tmp_path / "docs/replay.md").read_text()


def test_a_changed_benchmark_result_is_caught(tmp_path: Path) -> None:
    t = tables()
    results = "benchmarks/results"
    for rel in ("docs/wrappers.md", "docs/compare.md", f"{results}/shield_controllers.json",
                f"{results}/shield_highway_env.json",
                f"{results}/shield_highway_env_junctions.json",
                f"{results}/train_throughput.json", f"{results}/compare_cost.json",
                f"{results}/demo_time.json"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, tmp_path / rel)
    assert t.run(tmp_path, check=True) == []
    controllers = tmp_path / results / "shield_controllers.json"
    data = json.loads(controllers.read_text())
    shielded = sum(r["shielded"]["collisions_at_fault"] for r in data["runs"])
    unshielded = sum(r["unshielded"]["collisions_at_fault"] for r in data["runs"])
    data["runs"][0]["shielded"]["collisions_at_fault"] += 1  # one more shielded at-fault
    controllers.write_text(json.dumps(data))
    throughput = tmp_path / results / "train_throughput.json"
    data = json.loads(throughput.read_text())
    next(r for r in data["results"] if r["shield"])["env_steps_per_cpu_s"] = 999.0
    throughput.write_text(json.dumps(data))
    stale = t.run(tmp_path, check=True)
    assert "docs/wrappers.md: table shield-controllers" in stale
    assert any("value on_cpu_max of derived:train_throughput is '999'" in s for s in stale)
    assert t.run(tmp_path, check=False) and t.run(tmp_path, check=True) == []
    row = f"| all | 36 | {shielded + 1} / {unshielded} |"
    assert row in (tmp_path / "docs/wrappers.md").read_text()

"""Top entries of a cProfile file of a training run, per environment step, as JSON.

The profile is taken with (docs/learners/throughput.md)::

    python -m cProfile -o run.prof -m rarl_safe train --method mappo \
        --scenario highway-merge-v0 --demand medium --shield on --steps 3000 \
        --eval-every 100000 --eval-episodes 1 --no-resume

and summarised with ``python benchmarks/profile_summary.py run.prof --steps 3000 --out
FILE.json``: for the ``--top`` functions by cumulative and by own time, their calls, the
seconds and the milliseconds per training step (``--steps``), with paths shortened to the
package (no machine paths in the output).

Usage: python benchmarks/profile_summary.py PROF --steps N --out FILE [--top 30] [--label L]
"""

from __future__ import annotations

import argparse
import json
import os
import pstats
import re
from pathlib import Path
from typing import Any

_PKG = re.compile(r".*?/((?:rarl_safe|scenarios|solvers|torch|numpy|numba|libsumo|scipy|"
                  r"pettingzoo|gymnasium|osqp|clarabel)/.*)")


def short(path: str) -> str:
    m = _PKG.match(path)
    if m:
        return m.group(1)
    return Path(path).name if "/" in path else path


def rows(stats: pstats.Stats, key: str, top: int, steps: int) -> list[dict[str, Any]]:
    raw: dict[Any, Any] = stats.stats  # type: ignore[attr-defined]
    idx = 3 if key == "cumulative" else 2
    entries = sorted(raw.items(), key=lambda kv: kv[1][idx], reverse=True)[:top]
    out = []
    for (file, line, name), (_cc, nc, tt, ct, _callers) in entries:
        out.append({"function": f"{short(file)}:{line}({name})", "calls": nc,
                    "own_s": round(tt, 3), "cumulative_s": round(ct, 3),
                    "cumulative_ms_per_step": round(1e3 * ct / steps, 3),
                    "own_ms_per_step": round(1e3 * tt / steps, 3)})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("prof", type=Path)
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--label", default="")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    st = pstats.Stats(str(a.prof))
    out = {"label": a.label, "steps": a.steps,
           "total_s": round(st.total_tt, 3),  # type: ignore[attr-defined]
           "load_average": os.getloadavg(),
           "by_cumulative": rows(st, "cumulative", a.top, a.steps),
           "by_own_time": rows(st, "own", a.top, a.steps)}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = a.out.with_name(f".{a.out.name}.tmp")
    tmp.write_text(json.dumps(out, indent=1))
    os.replace(tmp, a.out)
    for r in out["by_cumulative"]:
        print(f"{r['cumulative_ms_per_step']:8.3f} ms/step cum {r['own_ms_per_step']:7.3f} own "
              f"{r['calls']:8d}  {r['function']}")


if __name__ == "__main__":
    main()

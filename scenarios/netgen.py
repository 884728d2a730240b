"""Generate the scenario networks (``.net.xml``) from their plain XML sources with netconvert.

Run ``python -m scenarios.netgen`` after editing any file under ``scenarios/networks/<name>/``
(and bump the scenario version in :mod:`scenarios.registry`). ``netconvert`` comes from the
``eclipse-sumo`` package (dev extra); running the scenarios needs only ``libsumo``.

The generated files are committed; ``tests/scenarios/test_scenarios_netgen.py`` regenerates
them into a temporary folder and checks they match (ignoring netconvert's header comment).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
from pathlib import Path

NETWORKS_DIR = Path(__file__).resolve().parent / "networks"

# netconvert options per network, on top of COMMON_OPTIONS.
NETWORK_OPTIONS: dict[str, list[str]] = {
    "highway_merge": [],
    "intersection": [
        "--crossings.guess",
        "--walkingareas",
        "--tls.default-type", "static",
        "--tls.green.time", "27",
        "--tls.yellow.time", "3",
        "--tls.allred.time", "2",
    ],
    "roundabout": ["--roundabouts.guess"],
}

COMMON_OPTIONS: list[str] = [
    "--no-turnarounds",
    "--junctions.corner-detail", "5",
    "--default.lanewidth", "3.5",
    "--offset.disable-normalization",
    "--no-warnings",
]

_HEADER = re.compile(r"<!--.*?-->", re.DOTALL)


def find_netconvert() -> str:
    """Path of the netconvert binary (PATH, then the running interpreter's bin folder)."""
    found = shutil.which("netconvert")
    if found:
        return found
    candidate = Path(sys.executable).parent / "netconvert"
    if candidate.exists():
        return str(candidate)
    raise FileNotFoundError("netconvert not found: install the eclipse-sumo package (dev extra)")


def net_path(name: str, out_dir: Path | None = None) -> Path:
    """Where the generated network ``name`` lives (committed copy unless ``out_dir``)."""
    return (out_dir or NETWORKS_DIR / name) / f"{name}.net.xml"


def generate(name: str, out_dir: Path | None = None) -> Path:
    """Run netconvert on the plain XML of network ``name``; return the written net file."""
    src = NETWORKS_DIR / name
    out = net_path(name, out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    # Relative input paths (run inside the source folder) keep the header free of local paths.
    cmd = [
        find_netconvert(),
        "--node-files", f"{name}.nod.xml",
        "--edge-files", f"{name}.edg.xml",
        *COMMON_OPTIONS,
        *NETWORK_OPTIONS[name],
        "--output-file", out.name if out_dir is None else str(out),
    ]
    if (src / f"{name}.con.xml").exists():
        cmd[3:3] = ["--connection-files", f"{name}.con.xml"]
    subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=src)
    return out


def strip_header(text: str) -> str:
    """Net file text without comments (netconvert writes date, version and paths there)."""
    return _HEADER.sub("", text).strip()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("names", nargs="*", default=sorted(NETWORK_OPTIONS))
    parser.add_argument("--out-dir", type=Path, default=None)
    args = parser.parse_args(argv)
    for name in args.names:
        print(generate(name, args.out_dir))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

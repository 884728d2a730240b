"""Driver and vehicle types: humans from cautious to aggressive, trucks, and controlled AVs.

Each episode draws ``n_profiles`` human car types whose aggressiveness ``a`` is spread over
[0, 1] (with per-episode jitter from the seeded generator); parameters are interpolated between
the cautious (a=0) and aggressive (a=1) ends below. Humans use SUMO's Krauss model with driver
imperfection ``sigma``, the LC2013 lane-change model and the junction model's impatience and
gap acceptance, so neighbour aggressiveness is real and varies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

AV_TYPE_PREFIX = "av"

# parameter: (cautious, aggressive)
HUMAN_RANGES: dict[str, tuple[float, float]] = {
    "accel": (1.8, 3.2),
    "decel": (3.5, 5.0),
    "tau": (1.6, 0.7),
    "minGap": (3.0, 1.5),
    "sigma": (0.2, 0.6),
    "speedFactor": (0.9, 1.2),
    "impatience": (0.0, 0.8),
    "lcAssertive": (0.8, 2.0),
    "lcSpeedGain": (0.5, 2.5),
    "lcCooperative": (1.0, 0.3),
    "jmTimegapMinor": (2.0, 0.8),
}

TRUCK_PARAMS: dict[str, str] = {
    "vClass": "truck", "length": "12.0", "width": "2.5", "accel": "1.0", "decel": "3.5",
    "emergencyDecel": "7.0", "tau": "1.5", "minGap": "3.0", "sigma": "0.4", "maxSpeed": "25.0",
    "speedFactor": "1.0", "guiShape": "truck",
}

# Controlled vehicles: the bridge sets speed mode and lane-change mode so SUMO does not
# override commands; these parameters only matter for insertion and for SUMO's own checks
# (which are off for them).
AV_PARAMS: dict[str, str] = {
    "vClass": "passenger", "length": "4.8", "width": "1.9", "accel": "3.0", "decel": "6.0",
    "emergencyDecel": "9.0", "tau": "1.0", "minGap": "2.0", "sigma": "0.0", "maxSpeed": "40.0",
    "speedFactor": "1.0", "color": "0,160,255",
}


@dataclass(frozen=True)
class VType:
    id: str
    attrs: dict[str, str]
    aggressiveness: float  # nan for trucks and AVs

    def xml(self) -> str:
        body = " ".join(f'{k}="{v}"' for k, v in sorted(self.attrs.items()))
        return f'    <vType id="{self.id}" {body}/>'


def human_profiles(rng: np.random.Generator, n_profiles: int = 6) -> list[VType]:
    """``n_profiles`` human car types spanning cautious to aggressive (seeded)."""
    base = np.linspace(0.0, 1.0, n_profiles)
    jitter = rng.uniform(-0.5, 0.5, n_profiles) / max(n_profiles - 1, 1)
    levels = np.clip(base + jitter, 0.0, 1.0)
    out: list[VType] = []
    for k, a in enumerate(levels):
        attrs = {"vClass": "passenger", "length": "4.5", "width": "1.8",
                 "emergencyDecel": "9.0", "carFollowModel": "Krauss", "laneChangeModel": "LC2013"}
        for name, (lo, hi) in HUMAN_RANGES.items():
            attrs[name] = f"{lo + (hi - lo) * float(a):.3f}"
        attrs["speedDev"] = "0.1"
        out.append(VType(f"human{k}", attrs, float(a)))
    return out


def truck_type() -> VType:
    return VType("truck", dict(TRUCK_PARAMS), float("nan"))


def av_type() -> VType:
    return VType(AV_TYPE_PREFIX, dict(AV_PARAMS), float("nan"))


def is_av_type(type_id: str) -> bool:
    return type_id == AV_TYPE_PREFIX

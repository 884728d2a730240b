"""Rewrite the recorded estimates of ``data/golden_risk_step.json`` with the current code
(only for an intentional change of results: say which in ``--note``).

``python -m tests.risk.regenerate_golden --note "..." [--unchanged particle logistic]
[--cases shipped/n5 ...]``: the
features are checked unchanged first (they do not read the parameters); members named in
``--unchanged`` are checked equal to the recorded ones (to the tests' 1e-12) before anything is
written, so that a change meant for one member cannot slip into another unseen.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.risk import FeatureExtractor, RiskConfig, RiskEstimator, load_default_params
from tests.risk.helpers import synthetic_params
from tests.risk.test_fast_path import scene_sequence

PATH = Path(__file__).parent / "data" / "golden_risk_step.json"


def estimates(case: str) -> list[dict[str, Any]]:
    """The estimates of one golden case, as ``test_estimator_reproduces_recorded_posteriors``
    computes them."""
    name, size = case.split("/")
    params = load_default_params()
    if name == "evidence":
        params = replace(synthetic_params(), particle_evidence_weight=0.5)
    n = int(size[1:])
    est = RiskEstimator(params, np.random.default_rng(7), RiskConfig())
    out: list[dict[str, Any]] = []
    for scene in scene_sequence(n, 6, seed=n):
        res = est.update(scene)
        out.append({"ids": list(res.ids), "mean": res.mean.tolist(),
                    "upper_quantile": res.upper_quantile.tolist(),
                    "variance": res.variance.tolist(),
                    "members": {m: e.mean.tolist() for m, e in res.members.items()}})
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--note", required=True)
    parser.add_argument("--unchanged", nargs="*", default=[])
    parser.add_argument("--cases", nargs="*", default=None,
                        help="regenerate only these estimate cases (default: all); the others "
                             "are checked unchanged")
    args = parser.parse_args(argv)
    golden = json.loads(PATH.read_text())
    for case, want in golden["features"].items():
        n = int(case[1:])
        extractor = FeatureExtractor()
        for scene, rows in zip(scene_sequence(n, 4, seed=100 + n), want, strict=True):
            np.testing.assert_allclose(extractor.extract(scene), rows, rtol=1e-12, atol=1e-12)
    fresh = {case: estimates(case) for case in golden["estimates"]}
    for case, steps in fresh.items():
        if args.cases is not None and case not in args.cases:
            for got, want in zip(steps, golden["estimates"][case], strict=True):
                for field in ("mean", "upper_quantile", "variance"):
                    np.testing.assert_allclose(np.asarray(got[field], dtype=float),
                                               want[field], rtol=1e-12, atol=1e-14,
                                               err_msg=f"{case}: {field} changed")
            fresh[case] = golden["estimates"][case]
            continue
        for got, want in zip(steps, golden["estimates"][case], strict=True):
            for member in args.unchanged:
                np.testing.assert_allclose(got["members"][member],
                                           want["members"][member], rtol=1e-12, atol=1e-14,
                                           err_msg=f"{case}: member {member} changed")
    golden["estimates"] = fresh
    golden["note"] = f"{golden['note']} {args.note}"
    partial = PATH.with_suffix(f".{os.getpid()}.tmp")
    partial.write_text(json.dumps(golden))
    os.replace(partial, PATH)
    print(f"wrote {PATH}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Fitted parameters of the likelihood, Kalman and logistic models, and their JSON form.

All models work on standardised features ``z = (x - feature_mean) / feature_std``. The
defaults ship as ``rarl_safe/risk/data/risk_params.json`` (written by
``rarl_safe.risk.offline.fit``).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe._io import write_json_atomic

FloatArray = NDArray[np.float64]

DEFAULT_PARAMS_FILE = "risk_params.json"


@dataclass(frozen=True)
class RiskParams:
    """What fitting on labelled (features, future-conflict) data produces."""

    feature_names: tuple[str, ...]
    """Names of the F features, in column order; must match the extractor's."""
    feature_mean: FloatArray
    """(F,) mean of each raw feature on the training data."""
    feature_std: FloatArray
    """(F,) standard deviation of each raw feature (1 where a feature was constant)."""
    base_rate: float
    """Share of positive labels in the training data: the prior mean of the risk."""
    class_means: FloatArray
    """(2, F) mean standardised features of label 0 and label 1 (LDA, Kalman's c and H)."""
    pooled_covariance: FloatArray
    """(F, F) within-class covariance of the standardised features (with a small ridge)."""
    llr_scale: float
    """beta: the LDA log likelihood ratio is tempered by this factor (fitted, calibrates it)."""
    llr_bias: float
    """Added to the tempered log likelihood ratio (fitted jointly with beta)."""
    logistic_coef: FloatArray
    """(F + 1,) logistic regression [intercept, weights] on standardised features."""
    logistic_covariance: FloatArray
    """(F + 1, F + 1) Laplace-approximation covariance of ``logistic_coef``."""
    platt_scale: float
    """Platt recalibration of the logistic logit on held-out data: ``a * logit + b``, a."""
    platt_bias: float
    """Platt recalibration, b."""
    n_samples: int
    """Number of (vehicle, step) samples the parameters were fitted on."""
    source: str
    """Where the training data came from (scenarios, seeds, label definition)."""
    particle_evidence_weight: float = 1.0
    """Power ``alpha`` of the particle filter's per-step likelihood (``p(x | r)^alpha``):
    consecutive 10 Hz features are strongly correlated, so one step is worth less than one
    independent observation; fitted on whole validation sequences (docs/risk.md)."""
    kalman_evidence_weight: float = 1.0
    """The same for the Kalman update (its measurement covariance is ``R / alpha``)."""
    member_calibration: FloatArray = field(
        default_factory=lambda: np.tile([1.0, 0.0], (3, 1)))
    """(3, 2) ``[a, b]`` per member (particle, Kalman, logistic): the calibration map
    ``p -> sigmoid(a logit(p) + b)`` fitted on validation sequences."""
    ensemble_weights: FloatArray = field(default_factory=lambda: np.full(3, 1.0 / 3.0))
    """(3,) stacking weights of the calibrated members (non-negative, sum 1), fitted on
    validation sequences by least Brier score."""

    @property
    def lda_direction(self) -> FloatArray:
        """(F,) ``Sigma^-1 (mu_1 - mu_0)``, the LDA log likelihood ratio's gradient."""
        return np.asarray(np.linalg.solve(self.pooled_covariance,
                                          self.class_means[1] - self.class_means[0]))

    def log_likelihood_ratio(self, standardised: FloatArray) -> FloatArray:
        """(N,) tempered ``log p1(x) / p0(x)`` of the LDA model (shared covariance):
        ``beta * direction . (z - (mu_0 + mu_1) / 2) + bias``."""
        midpoint = 0.5 * (self.class_means[0] + self.class_means[1])
        return np.asarray(self.llr_scale * ((standardised - midpoint) @ self.lda_direction)
                          + self.llr_bias)

    def standardise(self, features: FloatArray) -> FloatArray:
        """(N, F) standardised features."""
        return np.asarray((features - self.feature_mean) / self.feature_std)

    def to_json_dict(self) -> dict[str, Any]:
        """Plain-data form (arrays become lists)."""
        out = asdict(self)
        return {k: v.tolist() if isinstance(v, np.ndarray) else
                list(v) if isinstance(v, tuple) else v for k, v in out.items()}

    @classmethod
    def from_json_dict(cls, data: dict[str, Any]) -> RiskParams:
        """Inverse of :meth:`to_json_dict`; unknown or missing keys raise ``ValueError``."""
        names = set(cls.__dataclass_fields__)
        optional = {"particle_evidence_weight", "kalman_evidence_weight", "member_calibration",
                    "ensemble_weights"}  # absent from files written before they existed
        if not set(data) <= names or not names - optional <= set(data):
            raise ValueError(f"RiskParams: unknown keys {sorted(set(data) - names)}, "
                             f"missing keys {sorted(names - optional - set(data))}")
        arrays = {"feature_mean", "feature_std", "class_means", "pooled_covariance",
                  "logistic_coef", "logistic_covariance", "member_calibration",
                  "ensemble_weights"}
        values: dict[str, Any] = {k: np.asarray(v, dtype=float) if k in arrays else v
                                  for k, v in data.items()}
        values["feature_names"] = tuple(data["feature_names"])
        params = cls(**values)
        f = len(params.feature_names)
        for name, shape in (("feature_mean", (f,)), ("feature_std", (f,)),
                            ("class_means", (2, f)), ("pooled_covariance", (f, f)),
                            ("logistic_coef", (f + 1,)), ("logistic_covariance", (f + 1, f + 1)),
                            ("member_calibration", (3, 2)), ("ensemble_weights", (3,))):
            arr = np.asarray(getattr(params, name))
            if arr.shape != shape or not np.all(np.isfinite(arr)):
                raise ValueError(f"RiskParams.{name} must be finite with shape {shape}, "
                                 f"got {arr.shape}")
        weights = params.ensemble_weights
        if (weights < 0.0).any() or weights.sum() <= 0.0:
            raise ValueError(f"RiskParams.ensemble_weights must be non-negative with a positive "
                             f"sum, got {weights.tolist()}")
        if (params.member_calibration[:, 0] <= 0.0).any():
            raise ValueError("RiskParams.member_calibration scales must be positive (the map "
                             "must be increasing)")
        return params

    def save(self, path: Path) -> None:
        """Write JSON atomically: a reader never sees half a file (``rarl_safe._io``)."""
        write_json_atomic(path, self.to_json_dict(), indent=1)

    @classmethod
    def load(cls, path: Path) -> RiskParams:
        """Read parameters written by :meth:`save`."""
        return cls.from_json_dict(json.loads(Path(path).read_text()))


def load_default_params() -> RiskParams:
    """The parameters shipped with the package (fitted on SUMO rollouts, see docs/risk.md)."""
    text = resources.files("rarl_safe.risk").joinpath("data", DEFAULT_PARAMS_FILE)
    if not text.is_file():
        raise FileNotFoundError(
            f"no shipped risk parameters at rarl_safe/risk/data/{DEFAULT_PARAMS_FILE}: fit them "
            "with `python -m rarl_safe.risk.offline.evaluate --refit` (docs/risk.md)")
    return RiskParams.from_json_dict(json.loads(text.read_text()))

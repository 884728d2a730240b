"""Typed configuration of the risk estimator (docs/risk.md explains every model)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rarl_safe._config import check_field_types, config_from_dict

#: Statistics of the posterior that the shield and the learners may take.
STATISTICS: tuple[str, ...] = ("mean", "upper_quantile")


def _positive(owner: object, *names: str) -> None:
    for name in names:
        value = getattr(owner, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
            raise ValueError(f"{type(owner).__name__}.{name} must be a positive number, "
                             f"got {value!r}")


def _unit_interval(owner: object, name: str, *, open_low: bool = False) -> None:
    value = getattr(owner, name)
    low_ok = value > 0.0 if open_low else value >= 0.0
    if not (isinstance(value, int | float) and math.isfinite(value) and low_ok and value <= 1.0):
        raise ValueError(f"{type(owner).__name__}.{name} must lie in "
                         f"{'(0' if open_low else '[0'}, 1], got {value!r}")


def _grid(owner: object, name: str) -> None:
    grid = getattr(owner, name)
    if len(grid) < 2 or any(not (math.isfinite(g) and g > 0.0) for g in grid) or list(
            grid) != sorted(set(grid)):
        raise ValueError(f"{type(owner).__name__}.{name} must be >= 2 increasing positive "
                         f"numbers, got {grid!r}")


@dataclass(frozen=True)
class FeatureConfig:
    """How the per-vehicle features are computed and bounded."""

    neighbourhood_radius_m: float = 100.0
    """Radius around a vehicle's front bumper of the neighbourhood used by density, speed
    variance, occlusion and neighbour aggressiveness [m]."""
    sensor_range_m: float = 80.0
    """Range of the vehicle's own perception [m]; neighbours farther away are unobserved."""
    vehicle_half_width_m: float = 0.9
    """Half-width of a vehicle seen as an occluder [m] (the scene carries no widths)."""
    min_gap_m: float = 0.1
    """Gaps below this are floored before dividing by them [m], so a zero gap stays finite."""
    inverse_ttc_cap_per_s: float = 10.0
    """Upper bound of the inverse time-to-collision [1/s] (TTC below 0.1 s is all the same)."""
    time_headway_cap_s: float = 10.0
    """Upper bound of the time headway [s]; also its value without a leader or at standstill."""
    drac_cap_mps2: float = 20.0
    """Upper bound of the deceleration rate to avoid a crash [m/s^2]."""
    barrier_cap_m: float = 100.0
    """The shield's barrier value is clipped to [-cap, cap] [m]; +cap without any relation."""
    barrier_reference_risk: float = 0.0
    """Risk at which the barrier feature evaluates the shield's margins (a fixed value: using
    the estimate itself would feed the output back into its own input)."""
    include_virtual_obstacles: bool = True
    """Whether stationary obstacles (leader -1: red lights, stop lines) count as leaders."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        _positive(self, "neighbourhood_radius_m", "sensor_range_m", "vehicle_half_width_m",
                  "min_gap_m", "inverse_ttc_cap_per_s", "time_headway_cap_s", "drac_cap_mps2",
                  "barrier_cap_m")
        _unit_interval(self, "barrier_reference_risk")


@dataclass(frozen=True)
class AggressivenessConfig:
    """Grid posterior over each human neighbour's IDM parameters (docs/risk.md)."""

    time_headway_grid_s: tuple[float, ...] = (0.6, 0.9, 1.2, 1.6, 2.0, 2.5)
    """Candidate desired time headways T [s]."""
    max_accel_grid_mps2: tuple[float, ...] = (0.8, 1.2, 1.7, 2.2, 2.8, 3.5)
    """Candidate maximum accelerations a_max [m/s^2]."""
    desired_speed_grid_mps: tuple[float, ...] = (10.0, 15.0, 20.0, 26.0, 33.0, 40.0)
    """Candidate desired speeds v0 [m/s] (a nuisance parameter: unknown, marginalised out)."""
    comfortable_decel_mps2: float = 3.0
    """IDM comfortable deceleration b [m/s^2], fixed."""
    standstill_gap_m: float = 2.0
    """IDM standstill gap s0 [m], fixed."""
    accel_noise_mps2: float = 0.6
    """Standard deviation of observed accelerations around the IDM prediction [m/s^2]."""
    forgetting: float = 0.02
    """Per-step shrinkage of the log-posterior towards the uniform prior, so a driver whose
    behaviour changes is tracked and the posterior never collapses on one cell."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        for name in ("time_headway_grid_s", "max_accel_grid_mps2", "desired_speed_grid_mps"):
            _grid(self, name)
        _positive(self, "comfortable_decel_mps2", "standstill_gap_m", "accel_noise_mps2")
        _unit_interval(self, "forgetting")


@dataclass(frozen=True)
class ParticleFilterConfig:
    """Particle filter over the latent risk in logit space."""

    n_particles: int = 64
    """K, particles per vehicle (64: docs/risk.md compares it with 256 on held-out data)."""
    walk_std: float = 0.25
    """Standard deviation of the logit random walk per step."""
    mean_reversion: float = 0.02
    """Per-step pull of the logit towards the prior's logit (0 = pure random walk, which has no
    stationary distribution and drifts to 0 or 1 in the long run)."""
    logit_bound: float = 8.0
    """Logits are clipped to [-bound, bound] so that risk never reaches exactly 0 or 1."""
    ess_fraction: float = 0.5
    """Systematic resampling of a vehicle's particles when ESS < ess_fraction * K."""
    log_likelihood_ratio_bound: float = 30.0
    """One step's log likelihood ratio is clipped to [-bound, bound] (keeps weights finite)."""
    prior_logit_std: float | None = None
    """Spread of a new vehicle's particles in logit space around the base rate's logit; None =
    the walk's stationary spread ``walk_std / sqrt(1 - (1 - mean_reversion)^2)``."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        if self.prior_logit_std is None and self.mean_reversion == 0.0:
            raise ValueError("ParticleFilterConfig.prior_logit_std must be set when "
                             "mean_reversion is 0 (a pure random walk has no stationary spread)")
        if self.prior_logit_std is not None:
            _positive(self, "prior_logit_std")
        if not (isinstance(self.n_particles, int) and self.n_particles >= 2):
            raise ValueError(f"ParticleFilterConfig.n_particles must be an int >= 2, "
                             f"got {self.n_particles!r}")
        _positive(self, "walk_std", "logit_bound", "log_likelihood_ratio_bound")
        _unit_interval(self, "mean_reversion")
        _unit_interval(self, "ess_fraction", open_low=True)


@dataclass(frozen=True)
class KalmanConfig:
    """Scalar Kalman update of the risk with the standardised features as measurement."""

    process_var: float = 0.002
    """Variance added to the risk per step (prediction step)."""
    mean_reversion: float = 0.02
    """Per-step pull of the risk towards the base rate."""
    initial_var: float = 0.05
    """Variance of a newly seen vehicle's risk."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        _positive(self, "process_var", "initial_var")
        _unit_interval(self, "mean_reversion")


@dataclass(frozen=True)
class EnsembleConfig:
    """How the member models' posteriors are combined."""

    weights: tuple[float, float, float] | None = None
    """Weights of (particle filter, Kalman update, logistic model), normalised to sum 1;
    None = the stacking weights fitted with the parameters (``RiskParams.ensemble_weights``)."""
    quantile: float = 0.9
    """Level of the reported upper quantile."""
    update_unweighted_members: bool = False
    """False (default): members whose ensemble weight is 0 are not run, and absent from
    ``RiskEstimate.members`` (which lists exactly the members the ensemble was computed
    from; with the shipped weights the particle filter, docs/risk.md "What each member
    contributes"); True: every member runs and is reported, the ensemble unchanged."""
    shield_statistic: str = "upper_quantile"
    """What ``RiskEstimate.for_shield`` hands the shield: "upper_quantile" (default:
    uncertainty widens the margins) or "mean"."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        w_ok = self.weights is None or (len(self.weights) == 3 and all(
            math.isfinite(w) and w >= 0.0 for w in self.weights) and sum(self.weights) > 0.0)
        if not w_ok:
            raise ValueError(f"EnsembleConfig.weights must be 3 non-negative numbers with a "
                             f"positive sum, got {self.weights!r}")
        if not 0.5 <= self.quantile < 1.0:
            raise ValueError(f"EnsembleConfig.quantile must lie in [0.5, 1), got {self.quantile}")
        if self.shield_statistic not in STATISTICS:
            raise ValueError(f"EnsembleConfig.shield_statistic must be one of {STATISTICS}, "
                             f"got {self.shield_statistic!r}")


@dataclass(frozen=True)
class LabelConfig:
    """Definition of the future-conflict label (docs/risk.md)."""

    ttc_threshold_s: float = 1.5
    """A time-to-collision below this counts as a conflict [s]."""
    horizon_s: float = 3.0
    """A conflict within (t, t + horizon] labels step t positive [s]."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        _positive(self, "ttc_threshold_s", "horizon_s")


@dataclass(frozen=True)
class RiskConfig:
    """Everything the risk estimator needs besides its fitted parameters."""

    dt_s: float = 0.1
    """Step between two updates [s]."""
    features: FeatureConfig = field(default_factory=FeatureConfig)
    """Feature extraction."""
    aggressiveness: AggressivenessConfig = field(default_factory=AggressivenessConfig)
    """Online inference of human neighbours' IDM parameters."""
    particle: ParticleFilterConfig = field(default_factory=ParticleFilterConfig)
    """Particle filter."""
    kalman: KalmanConfig = field(default_factory=KalmanConfig)
    """Kalman update."""
    ensemble: EnsembleConfig = field(default_factory=EnsembleConfig)
    """Ensemble and output statistic."""
    labels: LabelConfig = field(default_factory=LabelConfig)
    """Future-conflict label."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        _positive(self, "dt_s")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> RiskConfig:
        """Build from plain data (e.g. a TOML table); unknown keys are rejected."""
        return config_from_dict(cls, values)

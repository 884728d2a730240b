"""The risk posterior's compiled numba kernels: what runs every step inside
:meth:`rarl_safe.risk.RiskEstimator.update` (docs/risk.md, "How a step runs now").

``features`` (per-relation features, the humans' IDM posteriors (``idm``), the dense
neighbourhood), ``normal`` (the particle filter's ziggurat normals), ``particle`` (the filter's
transition, weights, summary and resampling), ``estimator`` (the whole estimator step:
projection, particle filter, Kalman, logistic, calibration maps, ensemble), with the shared
``sum`` (numpy's pairwise sum) and ``blas`` (a fused multiply-add).
"""

# first: importing the package removes stale compiled kernels before any is loaded
from rarl_safe.risk.kernels import _cache_guard  # noqa: F401

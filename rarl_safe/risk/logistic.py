"""Logistic regression on the standardised features: fitting (IRLS) and calibrated prediction.

The fit is L2-regularised Newton/IRLS; the inverse Hessian at the optimum is the Laplace
approximation of the coefficients' posterior covariance. Prediction applies the Platt
recalibration fitted on held-out data, ``a * logit + b``; the spread of the logit from the
coefficients' covariance gives the variance (delta method) and the upper quantile.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.estimate import ModelEstimate, normal_quantile
from rarl_safe.risk.params import RiskParams

FloatArray = NDArray[np.float64]


def with_intercept(x: FloatArray) -> FloatArray:
    """(N, F + 1) design matrix with a leading column of ones."""
    design = np.empty((x.shape[0], x.shape[1] + 1))
    design[:, 0] = 1.0
    design[:, 1:] = x
    return design


def fit_logistic(design: FloatArray, labels: FloatArray, l2: float = 1e-3,
                 max_iter: int = 50, tol: float = 1e-9) -> tuple[FloatArray, FloatArray]:
    """Maximum a posteriori logistic coefficients and their Laplace covariance.

    ``design`` is (N, P) (include the intercept column yourself); the intercept (column 0) is
    not penalised. Newton steps are halved until the penalised log-likelihood improves.
    """
    n, p = design.shape
    penalty = np.full(p, l2 * n)
    penalty[0] = 0.0
    coef = np.zeros(p)

    def objective(c: FloatArray) -> float:
        eta = design @ c
        return float(np.sum(labels * eta - np.logaddexp(0.0, eta)) - 0.5 * penalty @ c**2)

    value = objective(coef)
    hessian = np.eye(p)
    for _ in range(max_iter):
        prob = 0.5 * (1.0 + np.tanh(0.5 * (design @ coef)))
        grad = design.T @ (labels - prob) - penalty * coef
        hessian = (design * (prob * (1.0 - prob))[:, None]).T @ design + np.diag(penalty)
        hessian += 1e-9 * n * np.eye(p)  # separable data must not make the step singular
        step = np.linalg.solve(hessian, grad)
        scale = 1.0
        while scale > 1e-6:
            trial = coef + scale * step
            trial_value = objective(trial)
            if trial_value >= value:
                break
            scale *= 0.5
        coef, improvement = trial, trial_value - value
        value = trial_value
        if abs(improvement) <= tol * max(1.0, abs(value)):
            break
    return coef, np.asarray(np.linalg.inv(hessian), dtype=float)


def logistic_logit(params: RiskParams, standardised: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(N,) calibrated logit and (N,) its variance from the coefficients' uncertainty."""
    design = with_intercept(standardised)
    a = params.platt_scale
    logit = a * (design @ params.logistic_coef) + params.platt_bias
    var = a * a * np.einsum("np,pq,nq->n", design, params.logistic_covariance, design)
    return logit, np.maximum(var, 0.0)


def logistic_estimate(params: RiskParams, standardised: FloatArray,
                      quantile: float, z_quantile: float | None = None) -> ModelEstimate:
    """The calibrated logistic model's risk per vehicle (memoryless: no per-vehicle state);
    ``z_quantile``, when given, is ``normal_quantile(quantile)`` computed once by the caller."""
    logit, var = logistic_logit(params, standardised)
    z_q = normal_quantile(quantile) if z_quantile is None else z_quantile
    both = np.empty((2, logit.shape[0]))  # mean and upper quantile through one sigmoid
    both[0] = logit
    np.multiply(z_q, np.sqrt(var), out=both[1])
    both[1] += logit
    both *= 0.5
    np.tanh(both, out=both)
    both += 1.0
    both *= 0.5
    mean, upper = both[0], both[1]
    return ModelEstimate(mean=mean, variance=(mean * (1.0 - mean)) ** 2 * var,
                         upper_quantile=np.maximum(upper, mean))

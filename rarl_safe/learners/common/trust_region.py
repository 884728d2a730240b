"""Trust-region pieces: flat parameters, Fisher-vector products, conjugate gradient, the CPO
step (Achiam et al. 2017) and the backtracking line search on KL.

Conventions (one place, used by MACPO):

* ``g`` is the gradient of the *reward* surrogate (to be increased), ``b`` the gradient of
  the *cost* surrogate (to be kept below the limit), ``c = J_C(pi_old) - d`` the constraint
  value at the current policy (positive: the constraint is violated), ``delta`` the KL bound.
* The step ``x`` is *added* to the parameters.
* The local problem (CPO eq. 10, linearised objective and constraint, quadratic KL):
  ``max_x g^T x  s.t.  c + b^T x <= 0,  0.5 x^T H x <= delta``.
  With ``q = g^T H^-1 g``, ``r = g^T H^-1 b``, ``s = b^T H^-1 b`` its dual (CPO Theorem 1,
  written here for a reward gradient) is
  ``min_{lam, nu >= 0} (q - 2 nu r + nu^2 s) / (2 lam) - nu c + lam delta``, whose minimiser
  over ``nu`` is ``nu* = max(0, (lam c + r) / s)`` and whose primal solution is
  ``x* = (H^-1 g - nu* H^-1 b) / lam*``. (The paper prints ``(lam c - r)``: its ``r`` is
  taken with the loss gradient, as in the authors' code, which flips the sign.)
  ``tests/learners/test_trust_region.py`` checks every case against a numerical solution of
  the primal problem.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from torch import Tensor

EPS = 1e-8

#: case labels of :func:`cpo_dual` (same numbering as the CPO authors' code)
CASE_INFEASIBLE_RECOVERY = 0  # x = 0 infeasible and no point of the trust region is feasible
CASE_INFEASIBLE_RECOVERABLE = 1  # x = 0 infeasible, the feasible half-space cuts the region
CASE_FEASIBLE_ACTIVE = 2  # x = 0 feasible, the constraint boundary cuts the trust region
CASE_FEASIBLE_INACTIVE = 3  # the whole trust region is feasible: plain TRPO step
CASE_NO_COST_GRADIENT = 4  # b ~ 0: the constraint cannot be moved to first order: TRPO step


# ------------------------------------------------------------------ flat parameters
def flat_params(params: Sequence[Tensor]) -> Tensor:
    """All parameters concatenated into one detached 1-D tensor."""
    return torch.cat([p.detach().reshape(-1) for p in params])


def set_flat_params(params: Sequence[Tensor], flat: Tensor) -> None:
    """Copy ``flat`` (as produced by :func:`flat_params`) back into ``params`` in place."""
    n = sum(p.numel() for p in params)
    if flat.numel() != n:
        raise ValueError(f"flat vector has {flat.numel()} elements, the parameters {n}")
    offset = 0
    with torch.no_grad():
        for p in params:
            k = p.numel()
            p.copy_(flat[offset:offset + k].view_as(p))
            offset += k


def flat_grad(y: Tensor, params: Sequence[Tensor], *, retain_graph: bool = False,
              create_graph: bool = False) -> Tensor:
    """d y / d params as one flat vector; parameters ``y`` does not depend on get zeros."""
    grads = torch.autograd.grad(y, list(params), retain_graph=retain_graph or create_graph,
                                create_graph=create_graph, allow_unused=True)
    return torch.cat([(torch.zeros_like(p) if g is None else g).reshape(-1)
                      for g, p in zip(grads, params, strict=True)])


def fisher_vector_product(kl: Tensor, params: Sequence[Tensor], *, damping: float,
                          ) -> Callable[[Tensor], Tensor]:
    """``v -> (H + damping I) v`` with ``H`` the Hessian of ``kl`` (mean KL between the
    old, detached, distribution and the current one) at the current parameters.

    At ``theta = theta_old`` that Hessian is the Fisher information matrix. It is never
    formed: the product is the gradient of ``grad(kl) . v`` (double backward, Pearlmutter's
    trick), one extra backward pass per product.
    """
    if damping < 0:
        raise ValueError(f"damping must be >= 0, got {damping}")
    grad_kl = flat_grad(kl, params, create_graph=True)

    def product(v: Tensor) -> Tensor:
        hv = flat_grad(grad_kl @ v.detach(), params, retain_graph=True)
        return hv + damping * v

    return product


def conjugate_gradient(avp: Callable[[Tensor], Tensor], b: Tensor, *, iters: int = 10,
                       residual_tol: float = 1e-10) -> Tensor:
    """Approximate ``A^-1 b`` for symmetric positive definite ``A`` given only ``v -> A v``.

    Stops after ``iters`` iterations or once the squared residual is below
    ``residual_tol``; for an n-dimensional problem ``iters >= n`` is exact up to rounding.
    """
    if iters < 1:
        raise ValueError(f"iters must be >= 1, got {iters}")
    x = torch.zeros_like(b)
    r = b.clone()
    p = b.clone()
    rr = r @ r
    for _ in range(iters):
        if rr <= residual_tol:
            break
        ap = avp(p)
        pap = p @ ap
        if pap <= 0:  # A is not positive definite along p (numerical): stop with what we have
            break
        alpha = rr / pap
        x = x + alpha * p
        r = r - alpha * ap
        rr_new = r @ r
        p = r + (rr_new / rr) * p
        rr = rr_new
    return x


# ------------------------------------------------------------------ the CPO step
@dataclass(frozen=True)
class CPODual:
    """Solution of the CPO dual for scalars ``q, r, s, c, delta`` (module docstring)."""

    case: int
    """one of the ``CASE_*`` constants."""
    lam: float
    """KL multiplier (0 in the infeasible recovery case)."""
    nu: float
    """cost multiplier; in the recovery case the length factor of ``-H^-1 b``."""


def cpo_dual(q: float, r: float, s: float, c: float, delta: float) -> CPODual:
    """The CPO case analysis (Achiam et al. 2017, Theorem 1 and appendix 10.2)."""
    if delta <= 0:
        raise ValueError(f"the KL bound delta must be positive, got {delta}")
    if q < 0 or s < 0:
        raise ValueError(f"q = g'H^-1 g and s = b'H^-1 b must be >= 0, got q={q}, s={s}")
    if s <= EPS:
        # no first-order handle on the cost: the constraint term is constant in x. The
        # authors' code takes the TRPO step when feasible; infeasible with b ~ 0 has no
        # recovery direction either, so the reward step is the only informative one.
        return CPODual(CASE_NO_COST_GRADIENT, math.sqrt(q / (2 * delta)), 0.0)
    a_coef = q - r * r / s  # >= 0 by Cauchy-Schwarz in the H^-1 inner product
    b_coef = 2 * delta - c * c / s  # > 0: the constraint boundary meets the trust region
    if c < 0 and b_coef < 0:
        return CPODual(CASE_FEASIBLE_INACTIVE, math.sqrt(q / (2 * delta)), 0.0)
    if b_coef >= 0:
        case = CASE_FEASIBLE_ACTIVE if c < 0 else CASE_INFEASIBLE_RECOVERABLE
        # nu > 0 exactly when lam c + r > 0. There the dual is A/(2 lam) + B lam/2 - r c/s
        # (interval ia), elsewhere (nu = 0) it is q/(2 lam) + lam delta (interval ib); the
        # two intervals split [0, inf) at lam = -r/c and the two formulas agree there
        if abs(c) <= EPS:  # the split does not depend on lam: nu > 0 iff r > 0
            ia, ib = ((0.0, math.inf), (0.0, 0.0)) if r > 0 else ((0.0, 0.0), (0.0, math.inf))
        else:
            split = max(-r / c, 0.0)
            ia, ib = ((0.0, split), (split, math.inf)) if c < 0 else (
                (split, math.inf), (0.0, split))
        # B ~ 0: the boundary only touches the trust region; a tiny B keeps lam finite and
        # x tends to the touching point -(c/s) H^-1 b
        b_safe = max(b_coef, EPS)
        candidates: list[tuple[float, float]] = []  # (dual value, lam)
        if ia[1] > ia[0]:
            lam_a = _clip(math.sqrt(max(a_coef, 0.0) / b_safe), ia)
            candidates.append((a_coef / (2 * (lam_a + EPS)) + b_safe * lam_a / 2 - r * c / s,
                               lam_a))
        if ib[1] > ib[0]:
            lam_b = _clip(math.sqrt(q / (2 * delta)), ib)
            candidates.append((q / (2 * (lam_b + EPS)) + lam_b * delta, lam_b))
        lam = min(candidates)[1]
        nu = max(0.0, lam * c + r) / s
        return CPODual(case, lam, nu)
    # c >= 0 and the feasible half-space lies outside the trust region: recovery step
    # x = -sqrt(2 delta / s) H^-1 b, the largest cost decrease the trust region allows
    return CPODual(CASE_INFEASIBLE_RECOVERY, 0.0, math.sqrt(2 * delta / s))


def _clip(x: float, lo_hi: tuple[float, float]) -> float:
    return max(lo_hi[0], min(lo_hi[1], x))


@dataclass(frozen=True)
class CPOStep:
    """A CPO search direction with its diagnostics."""

    direction: Tensor
    """the full step ``x`` to add to the parameters (before the line search scales it)."""
    dual: CPODual
    q: float
    r: float
    s: float
    expected_reward_gain: float
    """``g^T x``: the linearised reward surrogate improvement of the full step."""
    expected_cost_change: float
    """``b^T x``: the linearised cost surrogate change of the full step."""


def cpo_step(g: Tensor, b: Tensor, c: float, delta: float,
             solve: Callable[[Tensor], Tensor]) -> CPOStep:
    """The CPO search direction, with ``solve(v) ~ H^-1 v`` (conjugate gradient on the
    Fisher-vector product, or an exact solve in tests)."""
    v = solve(g)
    q = float(g @ v)
    if float(b @ b) <= EPS and c < 0:
        w = torch.zeros_like(b)
        r = s = 0.0
    else:
        w = solve(b)
        r, s = float(g @ w), float(b @ w)
    dual = cpo_dual(max(q, 0.0), r, max(s, 0.0), c, delta)
    if dual.case == CASE_INFEASIBLE_RECOVERY:
        x = -dual.nu * w
    else:
        x = (v - dual.nu * w) / (dual.lam + EPS)
    return CPOStep(x, dual, q, r, s, float(g @ x), float(b @ x))


# ------------------------------------------------------------------ line search
@dataclass(frozen=True)
class LineSearchResult:
    accepted: bool
    """False: no fraction passed; the caller keeps the old parameters."""
    fraction: float
    """the accepted step fraction (0.0 when rejected)."""
    tries: int
    kl: float
    reward_gain: float
    cost_change: float


def backtracking_line_search(
        evaluate: Callable[[float], tuple[float, float, float]], *, max_kl: float, c: float,
        require_reward_gain: bool, backtrack_coeff: float = 0.8, max_backtracks: int = 10,
) -> LineSearchResult:
    """Shrink the step until it is acceptable (CPO, Achiam et al. 2017, section 6.3).

    ``evaluate(fraction)`` puts the parameters at ``theta_old + fraction x`` and returns the
    measured ``(mean KL, reward surrogate gain, cost surrogate change)``. A fraction is
    accepted when the KL is within ``max_kl``, the cost surrogate change is at most
    ``max(-c, 0)`` (it keeps a satisfied constraint satisfied and does not increase a
    violated one) and, when ``require_reward_gain`` (the feasible cases), the reward
    surrogate did not decrease. Fractions tried: ``backtrack_coeff ** j``, j = 0, 1, ...
    """
    if not 0 < backtrack_coeff < 1:
        raise ValueError(f"backtrack_coeff must be in (0, 1), got {backtrack_coeff}")
    if max_backtracks < 1:
        raise ValueError(f"max_backtracks must be >= 1, got {max_backtracks}")
    kl = gain = change = math.nan
    for j in range(max_backtracks):
        frac = backtrack_coeff ** j
        kl, gain, change = evaluate(frac)
        finite = all(math.isfinite(v) for v in (kl, gain, change))
        if (finite and kl <= max_kl and change <= max(-c, 0.0)
                and (gain >= 0.0 or not require_reward_gain)):
            return LineSearchResult(True, frac, j + 1, kl, gain, change)
    return LineSearchResult(False, 0.0, max_backtracks, kl, gain, change)

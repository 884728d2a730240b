"""Trust-region maths: conjugate gradient, Fisher-vector products, the CPO case analysis
(checked against a numerical solution of the primal problem) and the line search."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.optimize import minimize

from rarl_safe.learners.common.trust_region import (
    CASE_FEASIBLE_ACTIVE,
    CASE_FEASIBLE_INACTIVE,
    CASE_INFEASIBLE_RECOVERABLE,
    CASE_INFEASIBLE_RECOVERY,
    CASE_NO_COST_GRADIENT,
    CPOStep,
    backtracking_line_search,
    conjugate_gradient,
    cpo_dual,
    cpo_step,
    fisher_vector_product,
    flat_grad,
    flat_params,
    set_flat_params,
)


def _spd(rng: np.random.Generator, n: int, cond: float = 20.0) -> np.ndarray:
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return q @ np.diag(np.geomspace(1.0, cond, n)) @ q.T


def test_conjugate_gradient_matches_direct_solve() -> None:
    rng = np.random.default_rng(0)
    a = _spd(rng, 12)
    b = rng.standard_normal(12)
    at, bt = torch.tensor(a), torch.tensor(b)
    x = conjugate_gradient(lambda v: at @ v, bt, iters=12, residual_tol=0.0)
    np.testing.assert_allclose(x.numpy(), np.linalg.solve(a, b), rtol=1e-8, atol=1e-10)
    # fewer iterations: an approximation whose residual is smaller than that of x = 0
    x3 = conjugate_gradient(lambda v: at @ v, bt, iters=3)
    assert np.linalg.norm(a @ x3.numpy() - b) < 0.9 * np.linalg.norm(b)
    assert np.linalg.norm(a @ x3.numpy() - b) > 1e-6


def test_flat_params_round_trip_and_flat_grad() -> None:
    gen = torch.Generator().manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.Tanh(),
                              torch.nn.Linear(4, 2)).double()
    params = list(net.parameters())
    flat = flat_params(params)
    assert flat.shape == (sum(p.numel() for p in params),)
    new = torch.randn(flat.shape, generator=gen, dtype=torch.float64)
    set_flat_params(params, new)
    torch.testing.assert_close(flat_params(params), new)
    with pytest.raises(ValueError, match="elements"):
        set_flat_params(params, new[:-1])
    unused = torch.nn.Parameter(torch.ones(5, dtype=torch.float64))
    y = net(torch.ones(1, 3, dtype=torch.float64)).sum()
    g = flat_grad(y, [*params, unused])
    assert g.shape == (flat.numel() + 5,)
    assert torch.all(g[-5:] == 0)


def test_fisher_vector_product_matches_explicit_hessian_of_kl() -> None:
    gen = torch.Generator().manual_seed(1)
    net = torch.nn.Sequential(torch.nn.Linear(3, 5), torch.nn.Tanh(),
                              torch.nn.Linear(5, 4)).double()
    params = list(net.parameters())
    obs = torch.randn(16, 3, generator=gen, dtype=torch.float64)
    old_logits = net(obs).detach()

    def kl_of(flat: torch.Tensor) -> torch.Tensor:
        set_flat_params(params, flat.detach())
        # functional form for the explicit Hessian: rebuild the forward pass from flat
        w1, b1, w2, b2 = torch.split(flat, [15, 5, 20, 4])
        logits = torch.tanh(obs @ w1.view(5, 3).T + b1) @ w2.view(4, 5).T + b2
        old = torch.distributions.Categorical(logits=old_logits)
        return torch.distributions.kl_divergence(
            old, torch.distributions.Categorical(logits=logits)).mean()

    theta = flat_params(params)
    hess = torch.autograd.functional.hessian(kl_of, theta)
    set_flat_params(params, theta)
    kl = torch.distributions.kl_divergence(
        torch.distributions.Categorical(logits=old_logits),
        torch.distributions.Categorical(logits=net(obs))).mean()
    fvp = fisher_vector_product(kl, params, damping=0.1)
    for _ in range(3):
        v = torch.randn(theta.shape, generator=gen, dtype=torch.float64)
        torch.testing.assert_close(fvp(v), hess @ v + 0.1 * v, rtol=1e-6, atol=1e-9)


# ------------------------------------------------------------------ CPO case analysis
def _primal(h: np.ndarray, g: np.ndarray, b: np.ndarray, c: float, delta: float) -> np.ndarray:
    """max g'x s.t. c + b'x <= 0, x'Hx/2 <= delta, solved numerically (SLSQP)."""
    cons = [{"type": "ineq", "fun": lambda x: -(c + b @ x), "jac": lambda x: -b},
            {"type": "ineq", "fun": lambda x: delta - 0.5 * x @ h @ x, "jac": lambda x: -h @ x}]
    best = None
    for x0 in (np.zeros_like(g), -np.linalg.solve(h, b) * 0.1):
        res = minimize(lambda x: -(g @ x), x0, jac=lambda x: -g, constraints=cons,
                       method="SLSQP", options={"ftol": 1e-13, "maxiter": 500})
        feasible = c + b @ res.x <= 1e-6 and 0.5 * res.x @ h @ res.x <= delta + 1e-6
        if feasible and (best is None or g @ res.x > g @ best):
            best = res.x
    assert best is not None, "constructed case has no feasible point"
    return best


def _step(h: np.ndarray, g: np.ndarray, b: np.ndarray, c: float, delta: float) -> CPOStep:
    ht = torch.tensor(h)
    return cpo_step(torch.tensor(g), torch.tensor(b), c, delta,
                    lambda v: torch.linalg.solve(ht, v))


def _case_instance(case: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    rng = np.random.default_rng(case)
    h = _spd(rng, 5, cond=5.0)
    g = rng.standard_normal(5)
    # reward and cost gradients partly aligned: the reward step raises the cost (the regime
    # where the constraint matters)
    b = 0.5 * rng.standard_normal(5) + g
    delta = 0.01
    s = float(b @ np.linalg.solve(h, b))
    reach = math.sqrt(2 * delta * s)  # largest |b'x| inside the trust region
    c = {CASE_FEASIBLE_INACTIVE: -2.0 * reach, CASE_FEASIBLE_ACTIVE: -0.2 * reach,
         CASE_INFEASIBLE_RECOVERABLE: 0.5 * reach, CASE_INFEASIBLE_RECOVERY: 2.0 * reach}[case]
    return h, g, b, c, delta


@pytest.mark.parametrize("case", [CASE_FEASIBLE_INACTIVE, CASE_FEASIBLE_ACTIVE,
                                  CASE_INFEASIBLE_RECOVERABLE])
def test_cpo_solvable_cases_match_numerical_primal(case: int) -> None:
    h, g, b, c, delta = _case_instance(case)
    step = _step(h, g, b, c, delta)
    assert step.dual.case == case
    x = step.direction.numpy()
    np.testing.assert_allclose(x, _primal(h, g, b, c, delta), rtol=1e-4, atol=1e-6)
    # the step lies on the trust-region boundary and satisfies the linear constraint
    assert 0.5 * x @ h @ x == pytest.approx(delta, rel=1e-6)
    assert c + b @ x <= 1e-9
    if case == CASE_FEASIBLE_INACTIVE:
        # plain TRPO step: sqrt(2 delta / q) H^-1 g
        v = np.linalg.solve(h, g)
        np.testing.assert_allclose(x, math.sqrt(2 * delta / (g @ v)) * v, rtol=1e-6)
    else:
        assert step.dual.nu > 0  # the constraint is active
        assert c + b @ x == pytest.approx(0.0, abs=1e-8)


def test_cpo_infeasible_recovery_step() -> None:
    h, g, b, c, delta = _case_instance(CASE_INFEASIBLE_RECOVERY)
    step = _step(h, g, b, c, delta)
    assert step.dual.case == CASE_INFEASIBLE_RECOVERY
    w = np.linalg.solve(h, b)
    expected = -math.sqrt(2 * delta / (b @ w)) * w
    np.testing.assert_allclose(step.direction.numpy(), expected, rtol=1e-8)
    # it is the point of the trust region with the smallest cost, and still infeasible
    res = minimize(lambda x: b @ x, np.zeros(5), jac=lambda x: b, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda x: delta - 0.5 * x @ h @ x}],
                   options={"ftol": 1e-14})
    np.testing.assert_allclose(step.direction.numpy(), res.x, rtol=1e-4, atol=1e-7)
    assert c + b @ expected > 0


def test_cpo_no_cost_gradient_is_trpo() -> None:
    h, g, _, _, delta = _case_instance(CASE_FEASIBLE_ACTIVE)
    step = _step(h, g, np.zeros(5), -1.0, delta)
    assert step.dual.case == CASE_NO_COST_GRADIENT
    v = np.linalg.solve(h, g)
    np.testing.assert_allclose(step.direction.numpy(), math.sqrt(2 * delta / (g @ v)) * v,
                               rtol=1e-6)


def test_cpo_random_instances_match_numerical_primal() -> None:
    rng = np.random.default_rng(7)
    seen = set()
    for _ in range(60):
        n = int(rng.integers(2, 6))
        h = _spd(rng, n, cond=float(rng.uniform(1.5, 30)))
        g, b = rng.standard_normal(n), rng.standard_normal(n)
        delta = float(rng.uniform(0.005, 0.05))
        reach = math.sqrt(2 * delta * float(b @ np.linalg.solve(h, b)))
        c = float(rng.uniform(-2.0, 0.95)) * reach
        step = _step(h, g, b, c, delta)
        seen.add(step.dual.case)
        np.testing.assert_allclose(step.direction.numpy(), _primal(h, g, b, c, delta),
                                   rtol=2e-4, atol=2e-6)
    assert seen >= {CASE_FEASIBLE_INACTIVE, CASE_FEASIBLE_ACTIVE, CASE_INFEASIBLE_RECOVERABLE}


def test_cpo_dual_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="delta"):
        cpo_dual(1.0, 0.0, 1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="q="):
        cpo_dual(-1.0, 0.0, 1.0, 0.0, 0.01)


# ------------------------------------------------------------------ line search
def test_line_search_accepts_first_fraction_within_kl() -> None:
    tried: list[float] = []

    def evaluate(frac: float) -> tuple[float, float, float]:
        tried.append(frac)
        return 0.04 * frac**2, frac, -frac  # KL quadratic in the step length

    res = backtracking_line_search(evaluate, max_kl=0.01, c=-1.0, require_reward_gain=True,
                                   backtrack_coeff=0.5, max_backtracks=10)
    assert res.accepted and res.fraction == 0.5 and res.tries == 2
    assert tried == [1.0, 0.5]
    assert res.kl == pytest.approx(0.01)


def test_line_search_cost_and_reward_conditions() -> None:
    # the cost surrogate rises by 0.3 per unit step: with slack -c = 0.1 only short steps pass
    def rising_cost(frac: float) -> tuple[float, float, float]:
        return 0.0, 1.0, 0.3 * frac

    res = backtracking_line_search(rising_cost, max_kl=0.01, c=-0.1, require_reward_gain=True,
                                   backtrack_coeff=0.5)
    assert res.accepted and res.fraction == 0.25
    # violated constraint (c > 0): any cost increase is refused
    res = backtracking_line_search(rising_cost, max_kl=0.01, c=0.2, require_reward_gain=False,
                                   max_backtracks=5)
    assert not res.accepted and res.fraction == 0.0 and res.tries == 5

    # reward loss: refused in the feasible cases, allowed in recovery
    def losing(frac: float) -> tuple[float, float, float]:
        return 0.0, -frac, -frac

    assert not backtracking_line_search(losing, max_kl=0.01, c=-1.0,
                                        require_reward_gain=True).accepted
    assert backtracking_line_search(losing, max_kl=0.01, c=1.0,
                                    require_reward_gain=False).fraction == 1.0
    # non-finite measurements never pass
    assert not backtracking_line_search(lambda f: (math.nan, 1.0, 0.0), max_kl=1.0, c=-1.0,
                                        require_reward_gain=False).accepted

"""Estimator maps against independent computations: finite differences of the MLE objective, and
the explicit Bayes posterior of a linear-Gaussian likelihood."""

import casadi as ca
import numpy as np
import pytest

from intentdemo import GaussianBelief, GradientMLE, ScenarioError


def affine_prediction(rng, m, d):
    a, K = rng.normal(size=m), rng.normal(size=(m, d))
    return a, K, (lambda th: ca.DM(a) + ca.DM(K) @ th)


def evaluate(est, d, m, predict, b0, u1):
    b, x, u = ca.SX.sym("b", est.size(d)), ca.SX.sym("x", 2), ca.SX.sym("u", m)
    f = ca.Function("g", [b, x, u], [est.update(b, x, u, predict, d)])
    return np.asarray(f(b0, np.zeros(2), u1)).ravel()


@pytest.mark.parametrize("m,d", [(1, 1), (2, 3)])
def test_gradient_mle_matches_finite_differences(m, d):
    rng = np.random.default_rng(m + d)
    a, K, predict = affine_prediction(rng, m, d)
    est = GradientMLE(step=0.07, initial=np.zeros(d))
    th, u1 = rng.normal(size=d), rng.normal(size=m)
    objective = lambda t: np.sum((u1 - a - K @ t) ** 2)  # noqa: E731
    h = 1e-6
    grad = np.array([(objective(th + h * e) - objective(th - h * e)) / (2 * h) for e in np.eye(d)])
    assert np.allclose(evaluate(est, d, m, predict, th, u1), th - 0.07 * grad, atol=1e-8)


@pytest.mark.parametrize("m,d", [(1, 1), (2, 2), (3, 2)])
def test_gaussian_update_is_the_bayes_posterior(m, d):
    rng = np.random.default_rng(10 * m + d)
    a, G, predict = affine_prediction(rng, m, d)
    L = rng.normal(size=(d, d))
    Sigma = L @ L.T + 0.3 * np.eye(d)
    Rn = np.diag(rng.uniform(0.5, 2.0, m))
    mu, u1 = rng.normal(size=d), rng.normal(size=m)
    est = GaussianBelief(mu, Sigma, noise_cov=Rn)
    out = evaluate(est, d, m, predict, est.initial_state(d), u1)
    # posterior of θ ~ N(μ, Σ), u¹ | θ ~ N(a + Gθ, R): information form
    precision = np.linalg.inv(Sigma) + G.T @ np.linalg.inv(Rn) @ G
    cov = np.linalg.inv(precision)
    mean = cov @ (np.linalg.inv(Sigma) @ mu + G.T @ np.linalg.inv(Rn) @ (u1 - a))
    assert np.allclose(out[:d], mean, atol=1e-10)
    assert np.allclose(out[d:].reshape(d, d, order="F"), cov, atol=1e-10)


def test_gaussian_default_likelihood_is_identity():
    rng = np.random.default_rng(3)
    a, G, predict = affine_prediction(rng, 2, 1)
    est = GaussianBelief([0.1], [[0.4]])
    out = evaluate(est, 1, 2, predict, est.initial_state(1), np.array([1.0, -1.0]))
    expected_cov = 1.0 / (1 / 0.4 + G[:, 0] @ G[:, 0])
    assert np.isclose(out[1], expected_cov, atol=1e-12)


def test_estimator_validation_names_the_problem():
    with pytest.raises(ScenarioError, match="prior covariance"):
        GaussianBelief([0.0], [[-1.0]]).validate(1, 1, "scenario 'x', player 'p'")
    with pytest.raises(ScenarioError, match="initial estimate .* 2 entries, expected 1"):
        GradientMLE(0.1, [0.0, 0.0]).validate(1, 1, "scenario 'x', player 'p'")
    with pytest.raises(ScenarioError, match="step α must be positive"):
        GradientMLE(-0.1, [0.0]).validate(1, 1, "scenario 'x', player 'p'")

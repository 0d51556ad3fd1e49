"""Noisy test losses: minima, noise statistics, reproducibility, validation."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from vco_cosim.errors import ConfigError
from vco_cosim.tuning.testfunctions import NoisyLoss, rosenbrock, skewed_quartic


@pytest.mark.parametrize(
    ("name", "p"), [("quadratic", 3), ("skewed_quartic", 10), ("rosenbrock", 4)]
)
def test_known_minimum(name: str, p: int) -> None:
    f = NoisyLoss(name, p)  # type: ignore[arg-type]
    assert f.exact(f.theta_star) == 0.0
    rng = np.random.default_rng(0)
    others = f.theta_star + rng.normal(scale=2.0, size=(200, p))
    assert min(f.exact(t) for t in others) > 0.0


def test_formulas() -> None:
    theta = np.array([1.0, -2.0, 0.5])
    t = (np.triu(np.ones((3, 3))) / 3) @ theta
    assert skewed_quartic(theta) == pytest.approx(t @ t + 0.1 * np.sum(t**3) + 0.01 * np.sum(t**4))
    assert rosenbrock(np.array([-1.2, 1.0])) == pytest.approx(24.2)


def test_noise_is_seeded_and_has_the_stated_variance() -> None:
    f = NoisyLoss("quadratic", 2, sigma=0.3)
    theta = np.array([0.5, -0.5])
    assert f(theta, 11) == f(theta, 11) and f(theta, 11) != f(theta, 12)
    n = 4000
    eps = np.array([f(theta, s) - f.exact(theta) for s in range(n)])
    assert abs(eps.mean()) < 4 * 0.3 / np.sqrt(n)
    assert abs(eps.var(ddof=1) / 0.09 - 1) < 4 * np.sqrt(2 / (n - 1))


def test_state_noise_variance_grows_with_theta() -> None:
    f = NoisyLoss("quadratic", 3, sigma=0.2, noise="state")
    theta = np.array([1.0, 2.0, -2.0])
    n = 4000
    eps = np.array([f(theta, s) - f.exact(theta) for s in range(n)])
    var = 0.04 * (theta @ theta + 1.0)  # ε = [θᵀ 1] z
    assert abs(eps.var(ddof=1) / var - 1) < 4 * np.sqrt(2 / (n - 1))


def test_noiseless_and_picklable() -> None:
    f = NoisyLoss("skewed_quartic", 4)
    assert f(np.ones(4), 3) == f.exact(np.ones(4))
    assert pickle.loads(pickle.dumps(f)) == f


@pytest.mark.parametrize(
    "kwargs",
    [
        {"name": "sphere", "p": 2},
        {"name": "rosenbrock", "p": 1},
        {"name": "quadratic", "p": 2, "sigma": -1.0},
        {"name": "quadratic", "p": 2, "noise": "pink"},
    ],
)
def test_bad_test_function(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        NoisyLoss(**kwargs)

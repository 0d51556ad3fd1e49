"""Noisy test losses for the optimizers, with the ``loss(theta, seed)`` signature of `spsa`.

Functions (noise-free part L(θ), known minimiser θ*):

- `quadratic`:       L = ½ θᵀ H θ,                                     θ* = 0, L* = 0.
- `skewed_quartic`:  t = Bθ, L = tᵀt + 0.1 Σ t_i³ + 0.01 Σ t_i⁴, p·B the upper-triangular
  matrix of ones: the p-dimensional loss of Spall's SPSA studies. Each term
  t²(1 + 0.1 t + 0.01 t²) is > 0 for t ≠ 0 (the quadratic factor has no real root) and B is
  invertible, so θ* = 0 is the unique global minimiser, L* = 0.
- `rosenbrock`:      Σ 100 (θ_{i+1} - θ_i²)² + (1 - θ_i)²,               θ* = 1, L* = 0.

Measurement noise L̂ = L + ε, drawn from ``np.random.default_rng(seed)``:
``"additive"``: ε ~ N(0, σ²), independent of θ; ``"state"``: ε = [θᵀ 1] z, z ~ N(0, σ² I),
a θ-dependent noise (Spall's form) that common random numbers reduce but do not cancel.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from vco_cosim.errors import ConfigError, plain


def quadratic(theta: np.ndarray, hessian: np.ndarray | None = None) -> float:
    """½ θᵀ H θ (H = I by default)."""
    theta = np.asarray(theta, dtype=float)
    h = np.eye(theta.size) if hessian is None else np.asarray(hessian, dtype=float)
    return 0.5 * float(theta @ h @ theta)


def skewed_quartic_matrix(p: int) -> np.ndarray:
    """B with p·B the upper-triangular matrix of ones."""
    return np.triu(np.ones((p, p))) / p


def skewed_quartic(theta: np.ndarray) -> float:
    """tᵀt + 0.1 Σ t³ + 0.01 Σ t⁴ with t = Bθ."""
    theta = np.asarray(theta, dtype=float)
    t = skewed_quartic_matrix(theta.size) @ theta
    return float(t @ t + 0.1 * np.sum(t**3) + 0.01 * np.sum(t**4))


def rosenbrock(theta: np.ndarray) -> float:
    """Σ 100 (θ_{i+1} - θ_i²)² + (1 - θ_i)² (p ≥ 2)."""
    x = np.asarray(theta, dtype=float)
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


_FUNCTIONS: dict[str, tuple[Callable[[np.ndarray], float], float]] = {
    "quadratic": (quadratic, 0.0),
    "skewed_quartic": (skewed_quartic, 0.0),
    "rosenbrock": (rosenbrock, 1.0),
}


@dataclass(frozen=True)
class NoisyLoss:
    """L̂(θ, seed) = L(θ) + ε for a named test function in p dimensions (picklable)."""

    name: Literal["quadratic", "skewed_quartic", "rosenbrock"]
    p: int
    sigma: float = 0.0
    noise: Literal["additive", "state"] = "additive"

    def __post_init__(self) -> None:
        if self.name not in _FUNCTIONS:
            raise ConfigError(f"unknown test function {self.name!r}; one of {sorted(_FUNCTIONS)}")
        if self.p < (2 if self.name == "rosenbrock" else 1):
            raise ConfigError(f"p = {self.p} is too small for {self.name}")
        if not np.isfinite(self.sigma) or self.sigma < 0:
            raise ConfigError(f"sigma must be finite and >= 0, got {plain(self.sigma)}")
        if self.noise not in ("additive", "state"):
            raise ConfigError(f"noise must be 'additive' or 'state', got {self.noise!r}")

    @property
    def theta_star(self) -> np.ndarray:
        return np.full(self.p, _FUNCTIONS[self.name][1])

    def exact(self, theta: np.ndarray) -> float:
        """The noise-free loss L(θ)."""
        return _FUNCTIONS[self.name][0](np.asarray(theta, dtype=float))

    def noise_sample(self, theta: np.ndarray, seed: int) -> float:
        if self.sigma == 0.0:
            return 0.0
        rng = np.random.default_rng(seed)
        if self.noise == "additive":
            return self.sigma * float(rng.standard_normal())
        z = self.sigma * rng.standard_normal(self.p + 1)
        return float(np.append(np.asarray(theta, dtype=float), 1.0) @ z)

    def __call__(self, theta: np.ndarray, seed: int) -> float:
        return self.exact(theta) + self.noise_sample(theta, seed)

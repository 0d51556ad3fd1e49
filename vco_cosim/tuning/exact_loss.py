"""Exact expected quadratic loss of a linear discrete-time loop driven by white noise.

The noise-free limit of the loss (4.18): for

    x_{n+1} = A x_n + B w_n,    z_n = C x_n + D w_n,    w_n white, E[w wᵀ] = Σ_w (σ² I),

with z stacking the weighted outputs (e.g. z = [y, u]), the stationary second moment is
E[z zᵀ] = C P Cᵀ + D Σ_w Dᵀ with P = A P Aᵀ + B Σ_w Bᵀ (discrete Lyapunov equation), and
E[Σ_i W_i z_i²] = Σ_i W_i E[z_i²].

For a run of N samples n = 1..N starting from x_1 = x0 (at rest: x0 = 0; the first sample is
taken at the initial state), P_n = E[x_n x_nᵀ] obeys P_{n+1} = A P_n Aᵀ + B Σ_w Bᵀ, so
P_n = P + A^{n-1} (P_1 - P) A^{(n-1)ᵀ} and Σ_n P_n = N P + X_N with
X_N - A X_N Aᵀ = E - A^N E A^{Nᵀ}, E = x0 x0ᵀ - P: the exact expectation of (4.18),
transient included, from two Lyapunov solves and one matrix power.

The state is scaled (exactly, by powers of 2) before the solves; the results do not depend on
the state basis.

Stability: every function requires spectral radius ρ(A) < 1. An unstable (or marginal) A
gives inf (``unstable="inf"``, the default, so an unstable SPSA candidate gets an infinite
loss) or raises `SimulationError` (``unstable="raise"``). For a finite N the exact value is
finite but grows like ρ^{2N}; it is reported as inf all the same.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy.linalg import matrix_balance, solve_discrete_lyapunov

from vco_cosim.errors import ConfigError, SimulationError, plain

UnstablePolicy = Literal["inf", "raise"]
ArrayLike = np.ndarray | list | float


def _matrix(name: str, value: ArrayLike) -> np.ndarray:
    arr = np.atleast_2d(np.asarray(value, dtype=float))
    if arr.ndim != 2 or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be a finite 2-D matrix, got shape {np.shape(value)}")
    return arr


def _system(A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike) -> tuple[np.ndarray, ...]:
    a, b, c, d = (_matrix(n, v) for n, v in zip("ABCD", (A, B, C, D), strict=True))
    n = a.shape[0]
    if a.shape != (n, n) or b.shape[0] != n or c.shape[1] != n:
        raise ConfigError(f"inconsistent shapes: A {a.shape}, B {b.shape}, C {c.shape}")
    if d.shape != (c.shape[0], b.shape[1]):
        raise ConfigError(f"D must be {c.shape[0]}x{b.shape[1]}, got {d.shape}")
    return a, b, c, d


def _noise_cov(noise_var: ArrayLike, m: int) -> np.ndarray:
    cov = np.asarray(noise_var, dtype=float)
    if cov.ndim == 0:
        cov = cov * np.eye(m)
    if cov.shape != (m, m) or not np.all(np.isfinite(cov)):
        raise ConfigError(f"noise_var must be a scalar or a {m}x{m} covariance")
    if not np.allclose(cov, cov.T) or np.min(np.linalg.eigvalsh(cov)) < 0.0:
        raise ConfigError("noise_var must be symmetric positive semi-definite")
    return cov


def _weights(W: ArrayLike | None, q: int) -> np.ndarray:
    w = np.ones(q) if W is None else np.atleast_1d(np.asarray(W, dtype=float))
    if w.shape != (q,) or not np.all(np.isfinite(w)) or np.any(w < 0.0):
        raise ConfigError(f"W must be {q} finite non-negative weights (one per output), got {W}")
    return w


def _balanced(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, ...]:
    """State scaling x = T x_b, T diagonal with powers of 2 (exact): (T⁻¹AT, T⁻¹B, CT, T⁻¹).

    Output moments do not depend on the state basis; the scaling tames badly scaled loops
    (the VCO's entries near 1e11) before the Lyapunov solve."""
    a_b, t = matrix_balance(a, permute=False, separate=True)
    scale = t[0]
    return a_b, b / scale[:, None], c * scale[None, :], 1.0 / scale


def spectral_radius(A: ArrayLike) -> float:
    """max |eig(A)|."""
    return float(np.max(np.abs(np.linalg.eigvals(_matrix("A", A)))))


def is_stable(A: ArrayLike) -> bool:
    """True when ρ(A) < 1 (asymptotically stable discrete-time system)."""
    return spectral_radius(A) < 1.0


def _stable_or_policy(a: np.ndarray, unstable: UnstablePolicy) -> bool:
    if unstable not in ("inf", "raise"):
        raise ConfigError(f"unstable must be 'inf' or 'raise', got {unstable!r}")
    rho = spectral_radius(a)
    if rho < 1.0:
        return True
    if unstable == "raise":
        raise SimulationError(f"closed loop is unstable: spectral radius {rho:.6g} >= 1")
    return False


def _symmetric(x: np.ndarray) -> np.ndarray:
    return 0.5 * (x + x.T)


def stationary_state_covariance(
    A: ArrayLike, B: ArrayLike, noise_var: ArrayLike = 1.0
) -> np.ndarray:
    """P = A P Aᵀ + B Σ_w Bᵀ (ρ(A) < 1 is the caller's responsibility)."""
    a, b = _matrix("A", A), _matrix("B", B)
    return _symmetric(solve_discrete_lyapunov(a, b @ _noise_cov(noise_var, b.shape[1]) @ b.T))


def stationary_output_variance(
    A: ArrayLike,
    B: ArrayLike,
    C: ArrayLike,
    D: ArrayLike,
    noise_var: ArrayLike = 1.0,
    *,
    unstable: UnstablePolicy = "inf",
) -> np.ndarray:
    """Stationary E[z_i²] per output (inf per output when unstable, see module doc)."""
    a, b, c, d = _system(A, B, C, D)
    if not _stable_or_policy(a, unstable):
        return np.full(c.shape[0], np.inf)
    cov = _noise_cov(noise_var, b.shape[1])
    a, b, c, _ = _balanced(a, b, c)
    p = _symmetric(solve_discrete_lyapunov(a, b @ cov @ b.T))
    return np.diag(c @ p @ c.T + d @ cov @ d.T).copy()


def expected_loss(
    A: ArrayLike,
    B: ArrayLike,
    C: ArrayLike,
    D: ArrayLike,
    W: ArrayLike | None = None,
    noise_var: ArrayLike = 1.0,
    *,
    unstable: UnstablePolicy = "inf",
) -> float:
    """Stationary Σ_i W_i E[z_i²], e.g. W_y E[y²] + W_u E[u²] (noise-free, long-run (4.18))."""
    var = stationary_output_variance(A, B, C, D, noise_var, unstable=unstable)
    w = _weights(W, var.size)
    return float(np.inf) if np.any(np.isinf(var)) else float(w @ var)


def finite_horizon_output_moments(
    A: ArrayLike,
    B: ArrayLike,
    C: ArrayLike,
    D: ArrayLike,
    N: int,
    x0: ArrayLike | None = None,
    noise_var: ArrayLike = 1.0,
    *,
    unstable: UnstablePolicy = "inf",
) -> np.ndarray:
    """(1/N) Σ_{n=1..N} E[z_{n,i}²] per output, x_1 = x0 (0: at rest)."""
    a, b, c, d = _system(A, B, C, D)
    if isinstance(N, bool) or not isinstance(N, int | np.integer) or N < 1:
        raise ConfigError(f"N must be a positive integer, got {plain(N)}")
    n = a.shape[0]
    x_init = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
    if x_init.shape != (n,) or not np.all(np.isfinite(x_init)):
        raise ConfigError(f"x0 must be a finite vector of length {n}")
    if not _stable_or_policy(a, unstable):
        return np.full(c.shape[0], np.inf)
    cov = _noise_cov(noise_var, b.shape[1])
    a, b, c, inv_scale = _balanced(a, b, c)
    x_init = x_init * inv_scale
    p = _symmetric(solve_discrete_lyapunov(a, b @ cov @ b.T))
    e0 = np.outer(x_init, x_init) - p
    an = np.linalg.matrix_power(a, int(N))
    x_sum = _symmetric(solve_discrete_lyapunov(a, e0 - an @ e0 @ an.T))
    s = int(N) * p + x_sum
    return np.diag(c @ s @ c.T) / int(N) + np.diag(d @ cov @ d.T)


def finite_horizon_expected_loss(
    A: ArrayLike,
    B: ArrayLike,
    C: ArrayLike,
    D: ArrayLike,
    N: int,
    x0: ArrayLike | None = None,
    *,
    W: ArrayLike | None = None,
    noise_var: ArrayLike = 1.0,
    unstable: UnstablePolicy = "inf",
) -> float:
    """E[J] of (4.18) for one run of N samples: (1/N) Σ_n Σ_i W_i E[z_{n,i}²]."""
    mom = finite_horizon_output_moments(A, B, C, D, N, x0, noise_var, unstable=unstable)
    w = _weights(W, mom.size)
    return float(np.inf) if np.any(np.isinf(mom)) else float(w @ mom)

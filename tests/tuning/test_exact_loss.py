"""Exact expected loss (noise-free (4.18)) against analytic results and Monte Carlo."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.signal import cont2discrete

from vco_cosim.errors import ConfigError, SimulationError
from vco_cosim.tuning.exact_loss import (
    expected_loss,
    finite_horizon_expected_loss,
    finite_horizon_output_moments,
    is_stable,
    spectral_radius,
    stationary_output_variance,
)

FS = 20_000.0
M_R, K_R, C_R = 1.2, 1.0e6, 10.95  # RCO, Table 4.1


def rco_closed_loop(g: float) -> tuple[np.ndarray, ...]:
    """RCO under ZOH white force w_k, velocity feedback u_k = -g v_k held over the sample.

    Outputs z = [acceleration at t_k, u_k]; the acceleration reflects the forces applied at t_k.
    """
    ac = np.array([[0.0, 1.0], [-K_R / M_R, -C_R / M_R]])
    bc = np.array([[0.0], [1.0 / M_R]])
    ad, bd, *_ = cont2discrete((ac, bc, np.eye(2), np.zeros((2, 1))), 1 / FS, method="zoh")
    kfb = np.array([[0.0, g]])
    a_cl = ad - bd @ kfb
    c = np.vstack([ac[1] - kfb[0] / M_R, -kfb])
    d = np.array([[1.0 / M_R], [0.0]])
    return a_cl, bd, c, d


def monte_carlo_losses(A, B, C, D, W, N: int, runs: int, seed: int, noise_std: float = 1.0):
    """Per-run losses (1/N) Σ_n Σ_i W_i z_{n,i}², runs from rest, vectorised over runs."""
    rng = np.random.default_rng(seed)
    x = np.zeros((A.shape[0], runs))
    acc = np.zeros(runs)
    w_col = np.asarray(W, dtype=float)[:, None]
    for _ in range(N):
        w = noise_std * rng.standard_normal((B.shape[1], runs))
        z = C @ x + D @ w
        acc += np.sum(w_col * z**2, axis=0)
        x = A @ x + B @ w
    return acc / N


def assert_within_4_standard_errors(samples: np.ndarray, exact: float, max_rel_se: float) -> None:
    se = samples.std(ddof=1) / math.sqrt(samples.size)
    assert se < max_rel_se * exact  # the test is sharp enough to mean something
    assert abs(samples.mean() - exact) < 4 * se


def test_ar1_stationary_and_finite_horizon_analytic() -> None:
    a, b, s2, x0, n = 0.95, 0.7, 2.0, 3.0, 60
    var = stationary_output_variance([[a]], [[b]], [[1.0]], [[0.0]], s2)
    assert var[0] == pytest.approx(b**2 * s2 / (1 - a**2), rel=1e-12)
    # E[x_n²] = a^{2(n-1)} x0² + b²σ² (1 - a^{2(n-1)}) / (1 - a²), averaged over n = 1..N
    geo = (1 - a ** (2 * n)) / (1 - a**2)
    exact = (x0**2 * geo + b**2 * s2 / (1 - a**2) * (n - geo)) / n
    got = finite_horizon_output_moments([[a]], [[b]], [[1.0]], [[0.0]], n, [x0], s2)
    assert got[0] == pytest.approx(exact, rel=1e-12)


def test_sdof_ar2_analytic_variance_at_20khz() -> None:
    # discrete SDOF y_{k+1} = φ1 y_k + φ2 y_{k-1} + b w_k with the RCO's poles at 20 kHz:
    # Var y = b² σ² (1 - φ2) / ((1 + φ2)((1 - φ2)² - φ1²))   (stationary AR(2))
    wn = math.sqrt(K_R / M_R)
    zeta = C_R / (2 * math.sqrt(K_R * M_R))
    r = math.exp(-zeta * wn / FS)
    phi1, phi2 = 2 * r * math.cos(wn * math.sqrt(1 - zeta**2) / FS), -(r**2)
    b, s2 = 1e-3, 1.0
    A = np.array([[phi1, phi2], [1.0, 0.0]])
    var = stationary_output_variance(A, [[b], [0.0]], [[1.0, 0.0]], [[0.0]], s2)
    exact = b**2 * s2 * (1 - phi2) / ((1 + phi2) * ((1 - phi2) ** 2 - phi1**2))
    assert 1 - spectral_radius(A) < 3e-4  # lightly damped: poles close to the unit circle
    assert var[0] == pytest.approx(exact, rel=1e-9)


def test_finite_horizon_closed_form_equals_recursion() -> None:
    rng = np.random.default_rng(4)
    A = rng.normal(size=(4, 4))
    A *= 0.9 / spectral_radius(A)
    B, C, D = rng.normal(size=(4, 2)), rng.normal(size=(3, 4)), rng.normal(size=(3, 2))
    cov = np.array([[2.0, 0.3], [0.3, 0.5]])
    x0 = rng.normal(size=4)
    p, acc = np.outer(x0, x0), np.zeros(3)
    for _ in range(37):  # P_{n+1} = A P_n Aᵀ + B Σ Bᵀ, E[z zᵀ] = C P_n Cᵀ + D Σ Dᵀ
        acc += np.diag(C @ p @ C.T + D @ cov @ D.T)
        p = A @ p @ A.T + B @ cov @ B.T
    got = finite_horizon_output_moments(A, B, C, D, 37, x0, cov)
    np.testing.assert_allclose(got, acc / 37, rtol=1e-10)
    W = np.array([1.0, 0.5, 2.0])
    assert finite_horizon_expected_loss(A, B, C, D, 37, x0, W=W, noise_var=cov) == pytest.approx(
        W @ acc / 37, rel=1e-10
    )


def test_badly_scaled_realisation_gives_the_same_moments() -> None:
    # the same loop in states scaled by 1e-6 .. 1e6 (VCO-like entries near 1e11 in A)
    rng = np.random.default_rng(5)
    A = rng.normal(size=(3, 3))
    A *= 0.97 / spectral_radius(A)
    B, C, D = rng.normal(size=(3, 1)), rng.normal(size=(2, 3)), rng.normal(size=(2, 1))
    x0 = rng.normal(size=3)
    t = np.diag([1e-6, 1.0, 1e6])
    ti = np.diag([1e6, 1.0, 1e-6])
    scaled = (ti @ A @ t, ti @ B, C @ t, D)
    assert np.abs(scaled[0]).max() > 1e11
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and no ill-conditioning warning from the solver
        var_scaled = stationary_output_variance(*scaled)
        mom_scaled = finite_horizon_output_moments(*scaled, 50, ti @ x0)
    np.testing.assert_allclose(var_scaled, stationary_output_variance(A, B, C, D), rtol=1e-9)
    np.testing.assert_allclose(
        mom_scaled, finite_horizon_output_moments(A, B, C, D, 50, x0), rtol=1e-9
    )


def test_finite_horizon_tends_to_stationary() -> None:
    A, B, C, D = rco_closed_loop(g=200.0)
    stat = expected_loss(A, B, C, D)
    gaps = [stat - finite_horizon_expected_loss(A, B, C, D, n) for n in (1_000, 10_000, 100_000)]
    assert all(g > 0 for g in gaps)  # starting at rest, the transient lowers the mean
    assert gaps[1] == pytest.approx(gaps[0] / 10, rel=1e-3)  # the transient sum is O(1)/N
    assert gaps[2] == pytest.approx(gaps[0] / 100, rel=1e-3)


def test_monte_carlo_rco_closed_loop_full_2_56_s_run() -> None:
    # the loss (4.18) of one 2.56 s run at 20 kHz, W_y = W_u = 1, unit-variance disturbance
    A, B, C, D = rco_closed_loop(g=200.0)
    n = int(2.56 * FS)
    exact = finite_horizon_expected_loss(A, B, C, D, n, W=[1.0, 1.0])
    samples = monte_carlo_losses(A, B, C, D, [1.0, 1.0], n, runs=100, seed=1)
    assert_within_4_standard_errors(samples, exact, max_rel_se=5e-3)


def test_monte_carlo_short_run_includes_the_transient() -> None:
    A, B, C, D = rco_closed_loop(g=200.0)
    W, n = [1.0, 3.0], 200
    exact = finite_horizon_expected_loss(A, B, C, D, n, W=W, noise_var=4.0)
    samples = monte_carlo_losses(A, B, C, D, W, n, runs=20_000, seed=2, noise_std=2.0)
    assert_within_4_standard_errors(samples, exact, max_rel_se=5e-3)
    stationary = expected_loss(A, B, C, D, W, noise_var=4.0)
    se = samples.std(ddof=1) / math.sqrt(samples.size)
    assert abs(samples.mean() - stationary) > 10 * se  # the stationary value would be wrong


def test_monte_carlo_stationary_variance_per_output() -> None:
    rng = np.random.default_rng(8)
    A = rng.normal(size=(3, 3))
    A *= 0.8 / spectral_radius(A)
    B, C, D = rng.normal(size=(3, 2)), rng.normal(size=(2, 3)), rng.normal(size=(2, 2))
    var = stationary_output_variance(A, B, C, D, 1.0)
    x = np.zeros((3, 20_000))
    for _ in range(200):  # burn-in: 0.8^200 ~ 4e-20 of the initial state remains
        x = A @ x + B @ rng.standard_normal((2, x.shape[1]))
    z = C @ x + D @ rng.standard_normal((2, x.shape[1]))
    for i in range(2):
        assert_within_4_standard_errors(z[i] ** 2, var[i], max_rel_se=2e-2)


def test_unstable_loop_gives_inf_or_raises() -> None:
    A = np.array([[1.01, 0.0], [0.0, 0.5]])
    B, C, D = np.ones((2, 1)), np.eye(2), np.zeros((2, 1))
    assert not is_stable(A) and not is_stable(np.eye(2))  # marginal counts as unstable
    assert np.all(np.isinf(stationary_output_variance(A, B, C, D)))
    assert expected_loss(A, B, C, D) == math.inf
    assert finite_horizon_expected_loss(A, B, C, D, 100) == math.inf
    with pytest.raises(SimulationError, match="spectral radius 1.01"):
        expected_loss(A, B, C, D, unstable="raise")
    with pytest.raises(SimulationError, match="unstable"):
        finite_horizon_expected_loss(np.eye(2), B, C, D, 10, unstable="raise")


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (([[0.5, 0.0]], [[1.0]], [[1.0]], [[0.0]]), "shapes"),
        (([[0.5]], [[1.0]], [[1.0]], [[0.0, 1.0]]), "D must be"),
        (([[math.nan]], [[1.0]], [[1.0]], [[0.0]]), "A must be"),
    ],
)
def test_bad_system(args, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        expected_loss(*args)


def test_bad_weights_noise_and_horizon() -> None:
    sys1 = ([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(ConfigError, match="^W "):
        expected_loss(*sys1, W=[-1.0])
    with pytest.raises(ConfigError, match="^W "):
        expected_loss(*sys1, W=[1.0, 1.0])
    with pytest.raises(ConfigError, match="noise_var"):
        expected_loss(*sys1, noise_var=-1.0)
    with pytest.raises(ConfigError, match="^N "):
        finite_horizon_expected_loss(*sys1, 0)
    with pytest.raises(ConfigError, match="x0"):
        finite_horizon_expected_loss(*sys1, 10, x0=[1.0, 2.0])
    with pytest.raises(ConfigError, match="unstable"):
        expected_loss(*sys1, unstable="nan")  # type: ignore[arg-type]

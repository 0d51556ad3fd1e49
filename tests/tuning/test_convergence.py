"""SPSA/NLSPSA/FDSA converge on Spall's noisy test losses (fixed seeds, averaged over seeds).

Figures of merit: the normalised loss L(θ_N)/L(θ_0) of the noise-free loss at the final
iterate, mean over 8 seeds. Tolerances are requirements stated before measuring, not fits:
1 % for the well-conditioned quadratic, 5 % for the ill-conditioned skewed quartic.
"""

from __future__ import annotations

import numpy as np

from vco_cosim.tuning.gains import TABLE_5_1, StandardAGain, StandardCGain
from vco_cosim.tuning.spsa import FDSA, NLSPSA, SPSA
from vco_cosim.tuning.testfunctions import NoisyLoss

SEEDS = range(8)


def normalised_losses(f: NoisyLoss, cls, theta0, n_iter: int, a, c, **kw) -> np.ndarray:
    out = []
    for seed in SEEDS:
        opt = cls(f, theta0, a, c, seed=seed, **kw)
        opt.run(n_iter)
        out.append(f.exact(opt.theta) / f.exact(theta0))
    return np.array(out)


def test_spsa_converges_on_noisy_quadratic() -> None:
    f = NoisyLoss("quadratic", 5, sigma=0.01)
    gains = StandardAGain(0.5, 10.0, 0.602), StandardCGain(0.1, 0.101)
    ratios = normalised_losses(f, SPSA, np.ones(5), 300, *gains)
    assert ratios.mean() < 1e-2
    assert ratios.max() < 5e-2


def test_spsa_beats_fdsa_on_skewed_quartic_at_equal_evaluations() -> None:
    # p = 10, θ_0 = 1, state-dependent noise σ = 0.1 (Spall's setting); 2000 evaluations each:
    # 1000 SPSA iterations vs 100 FDSA iterations (Theorem 4.1: SPSA needs ~1/p as many)
    f = NoisyLoss("skewed_quartic", 10, sigma=0.1, noise="state")
    gains = StandardAGain(0.2, 50.0, 0.602), StandardCGain(0.1, 0.101)
    spsa = normalised_losses(f, SPSA, np.ones(10), 1000, *gains)
    fdsa = normalised_losses(f, FDSA, np.ones(10), 100, *gains)
    assert spsa.mean() < 5e-2
    assert spsa.mean() < 0.5 * fdsa.mean()


def test_constant_gain_nlspsa_tracks_the_minimum_within_bounds() -> None:
    # Table 5.1 gains (a = 1e-3, c = 0.06, d = 0.05, θ in [-0.7, 0.7], θ_0 = 0) on a steep
    # quadratic with additive noise σ = 0.1: the iterate settles in a small ball around θ*.
    target = np.array([0.3, -0.2, 0.5, -0.4])
    sigma = 0.1

    def loss(theta: np.ndarray, seed: int) -> float:
        noise = sigma * np.random.default_rng(seed).standard_normal()
        return 50.0 * float(np.sum((theta - target) ** 2)) + noise

    a, c = TABLE_5_1.gains()
    for crn, tol in ((False, 0.05), (True, 1e-9)):  # with CRN additive noise cancels exactly
        for seed in range(4):
            opt = NLSPSA(loss, np.zeros(4), a, c, d=TABLE_5_1.d, lower=TABLE_5_1.lower,
                         upper=TABLE_5_1.upper, seed=seed, common_random_numbers=crn)  # fmt: skip
            tail = opt.run(400).thetas()[-100:]
            assert np.abs(tail - target).max() < tol


def test_nlspsa_reduces_rosenbrock_loss() -> None:
    # Rosenbrock p = 2 from (-1.2, 1), L = 24.2: the iterates reach the curved valley (loss
    # down by more than 4x) but travel along it slowly; reaching θ* = 1 takes far longer.
    f = NoisyLoss("rosenbrock", 2, sigma=0.01)
    theta0 = np.array([-1.2, 1.0])
    gains = StandardAGain(0.005, 100.0, 0.602), StandardCGain(0.05, 0.101)
    ratios = normalised_losses(f, NLSPSA, theta0, 1500, *gains, d=0.05)
    assert ratios.max() < 0.25

"""The exact expected loss as an SPSA loss: log-scaled gain, unstable candidates get inf."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from scipy.signal import cont2discrete

from vco_cosim.errors import SimulationError
from vco_cosim.tuning.exact_loss import expected_loss
from vco_cosim.tuning.gains import Parametrization, StandardAGain, StandardCGain, ThetaLoss
from vco_cosim.tuning.spsa import NLSPSA, SPSA

M_R, K_R, C_R, FS = 1.2, 1.0e6, 10.95, 20_000.0  # RCO (Table 4.1) at 20 kHz
AC = np.array([[0.0, 1.0], [-K_R / M_R, -C_R / M_R]])
BC = np.array([[0.0], [1.0 / M_R]])
AD, BD, *_ = cont2discrete((AC, BC, np.eye(2), np.zeros((2, 1))), 1 / FS, method="zoh")


def velocity_feedback_loss(psi: np.ndarray, seed: int) -> float:
    """Stationary E[a²] + 1e-3 E[u²] of the RCO with u_k = -g v_k, g = ψ_0 (noise-free)."""
    kfb = np.array([[0.0, psi[0]]])
    c = np.vstack([AC[1] - kfb[0] / M_R, -kfb])
    d = np.array([[1.0 / M_R], [0.0]])
    return expected_loss(AD - BD @ kfb, BD, c, d, W=[1.0, 1e-3])


LOSS = ThetaLoss(velocity_feedback_loss, Parametrization([100.0], "log10"))  # g = 100·10^θ
GAINS = StandardAGain(3.0, 10.0, 0.602), StandardCGain(0.1, 0.101)


def test_nlspsa_finds_the_optimal_gain_through_unstable_candidates() -> None:
    best = minimize_scalar(lambda t: LOSS(np.array([t]), 0), bounds=(-1, 3), method="bounded",
                           options={"xatol": 1e-9})  # fmt: skip
    assert LOSS(np.array([3.0]), 0) == np.inf  # g = 1e5 destabilises the sampled loop
    # start at g ≈ 4e4, next to the stability limit (g ≈ 5e4)
    opt = NLSPSA(LOSS, [2.6], *GAINS, d=0.2, lower=-1.0, upper=3.0, seed=0)
    hist = opt.run(200)
    assert np.isinf(hist.losses()).any()  # an unstable candidate was met and survived
    assert abs(opt.theta[0] - best.x) < 0.01  # within 2.3 % of the optimal gain
    with pytest.raises(SimulationError, match="non-finite update"):
        SPSA(LOSS, [2.6], *GAINS, lower=-1.0, upper=3.0, seed=0).run(200)

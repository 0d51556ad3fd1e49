"""Steady-state continuous Kalman filter for the design plant (2.8) measuring y (2.31).

Noise model: the disturbance w (white, intensity Qn) enters the state through B_va1 and
the measurement through D_w = 1/mv (2.36); the sensor adds white noise v (intensity Rn):

    x' = A x + B1 w + B2 u,    y = Cy x + Dw w + Du u + v.

The textbook correlated-noise form uses S = B1 Qn Dw, R_tot = Dw^2 Qn + Rn and
Q_bar = B1 Qn B1' - S R_tot^-1 S'; with Dw^2 = 1e10 the sum drops Rn and the difference
cancels catastrophically. Here B1 = e3 Dw and row 3 of A equals Cy, so with
rho = mv^2 Rn / Qn every term has a closed form (no subtraction of large numbers):

    S R_tot^-1 = e3 / (1 + rho),       Q_bar = e3 e3' Rn / (1 + rho),
    A_bar = A - S R_tot^-1 Cy          (rows 1, 2, 4 of A; row 3 = Cy rho / (1 + rho)),
    R_tot = (Qn / mv^2) (1 + rho),     L = P Cy' / R_tot + e3 / (1 + rho),

where P solves A_bar P + P A_bar' - P Cy' R_tot^-1 Cy P + Q_bar = 0. The estimator is
x_hat' = A x_hat + B2 u + L (y - Cy x_hat - Du u).

Identity (a check on L): Phi_y(0) = Rn (w reaches y through s^2), so the spectral
factorisation at s = 0 gives det(A - L Cy) / det(A) = sqrt(Rn / R_tot); by the determinant
lemma and Cy A^-1 = e3' this is 1 - L3, hence exactly

    1 - L3 = sqrt(rho / (1 + rho)) = mv sqrt(Rn / (Qn + mv^2 Rn))   (~ mv sqrt(Rn/Qn)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vco_cosim.control.riccati import solve_care_scaled
from vco_cosim.errors import DesignError, plain
from vco_cosim.vco.model import DesignPlant

#: Default Rn/Qn [(m/s^2)^2 / N^2]. The filter's two drift poles (it double-integrates the
#: measured acceleration) sit at |p| ~ 84 (Rn/Qn / 1e-4)^(1/4) rad/s: 1e-4 puts them near
#: 13 Hz, below the 50 Hz band edge and the 21 Hz actuator mode, and far from 0, where the
#: sampled loop loses stability (Rn/Qn <~ 1e-11). Read as a sensor SNR: w = kv x1, so at
#: omega^2 = kv (133 Hz, mid-band) Rn/Qn = 1e-4 is noise 40 dB below the signal.
DEFAULT_NOISE_RATIO = 1e-4


@dataclass(frozen=True)
class KalmanFilterDesign:
    """Continuous steady-state gain L (4x1), error covariance P and filter poles."""

    L: NDArray[np.float64]
    P: NDArray[np.float64]
    poles: NDArray[np.complex128]
    noise_ratio: float
    rho: float
    residual: float

    @property
    def one_minus_l3(self) -> float:
        """1 - L3 from the gain (compare with :meth:`identity_value`)."""
        return float(1.0 - self.L[2, 0])

    @property
    def identity_value(self) -> float:
        """sqrt(rho / (1 + rho)), the exact value of 1 - L3 (module docstring)."""
        return math.sqrt(self.rho / (1.0 + self.rho))


def kalman_gain(plant: DesignPlant, noise_ratio: float = DEFAULT_NOISE_RATIO) -> KalmanFilterDesign:
    """Steady-state Kalman gain for (2.8) with Rn/Qn = noise_ratio [kg^-2] (Qn = 1 N^2 s).

    Only the ratio matters: scaling Qn and Rn together leaves L unchanged.
    """
    if not (math.isfinite(noise_ratio) and noise_ratio > 0):
        raise DesignError(f"noise_ratio must be finite and > 0, got {plain(noise_ratio)}")
    mv = 1.0 / plant.Dw
    rn, qn = float(noise_ratio), 1.0
    rho = mv * mv * rn / qn
    e3 = np.zeros((4, 1))
    e3[2, 0] = 1.0
    a_bar = plant.A.copy()
    a_bar[2, :] = plant.Cy[0] * (rho / (1.0 + rho))
    q_bar = e3 @ e3.T * (rn / (1.0 + rho))
    r_tot = np.array([[qn / mv**2 * (1.0 + rho)]])
    sol = solve_care_scaled(a_bar.T, plant.Cy.T, q_bar, r_tot, what="Kalman filter Riccati")
    gain = -sol.K.T + e3 / (1.0 + rho)
    poles = np.linalg.eigvals(plant.A - gain @ plant.Cy)
    # A - L Cy is A_bar - P Cy' R_tot^-1 Cy, the loop solve_care_scaled has just certified
    # stable beyond rounding; this re-check in original units guards the assembly of L.
    if not np.all(poles.real < 0):
        raise DesignError("Kalman filter: estimator A - L Cy is not stable")
    return KalmanFilterDesign(gain, sol.P, poles, float(noise_ratio), rho, sol.residual)

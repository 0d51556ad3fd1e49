"""Discrete Kalman state estimator for x_va (2.9), for controllers built on a state estimate.

The continuous steady-state filter (kalman.py) is discretised exactly for the coil force u,
which the loop really holds over [t_k, t_{k+1}), with the sampled acceleration y_k held
over the same interval:

    x_hat_{k+1} = Phi x_hat_k + G_y y_k + G_u u_k,
    [Phi, G_y, G_u] = ZOH of (A - L Cy, [L, B2 - L Du]) at Ts.

The estimate x_hat_k uses samples up to y_{k-1}, so any law u_k = f(x_hat_k, y_k) has no
algebraic loop; the same u_k drives B2 u and cancels the fictitious feedthrough Du u (see
lqr.py). Used by the "observer" discretisation of the LQR, and meant for state-feedback
kinds whose gain changes online (adaptive LQR, chapter 5) or is nonlinear (SMC).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from vco_cosim.control.base import DiscreteStateSpaceController
from vco_cosim.errors import DesignError, SimulationError, plain
from vco_cosim.vco.model import DesignPlant


class DiscreteKalmanEstimator:
    """x_hat_{k+1} = Phi x_hat_k + G_y y_k + G_u u_k (exact ZOH in u of the continuous filter)."""

    def __init__(self, plant: DesignPlant, L: NDArray[np.float64], Ts: float) -> None:
        if not (math.isfinite(Ts) and Ts > 0):
            raise DesignError(f"sample_time must be finite and > 0, got {plain(Ts)}")
        a_obs = plant.A - L @ plant.Cy
        b_obs = np.hstack([L, plant.B2 - L * plant.Du])
        n = a_obs.shape[0]
        blk = np.zeros((n + 2, n + 2))
        blk[:n, :n], blk[:n, n:] = a_obs, b_obs
        e = sla.expm(blk * Ts)
        self.Phi = e[:n, :n]
        self.G_y = e[:n, n : n + 1]
        self.G_u = e[:n, n + 1 :]
        self.sample_time = float(Ts)
        self._x = np.zeros(n)

    @property
    def estimate(self) -> NDArray[np.float64]:
        """x_hat_k (a copy): the estimate to use for u_k."""
        return self._x.copy()

    def reset(self) -> None:
        self._x = np.zeros(self.Phi.shape[0])

    def update(self, y: float, u: float) -> None:
        """Advance with the sample y_k and the force u_k applied over [t_k, t_{k+1})."""
        if not (math.isfinite(y) and math.isfinite(u)):
            raise SimulationError(f"estimator inputs not finite (y={plain(y)}, u={plain(u)})")
        self._x = self.Phi @ self._x + self.G_y[:, 0] * y + self.G_u[:, 0] * u

    def with_state_feedback(
        self, K: NDArray[np.float64], meta: dict[str, Any] | None = None, kind: str = "lqr"
    ) -> DiscreteStateSpaceController:
        """The fixed-gain loop u_k = K x_hat_k as a linear block (xi = x_hat, D = 0)."""
        k = np.asarray(K, dtype=float).reshape(1, -1)
        a = self.Phi + self.G_u @ k
        return DiscreteStateSpaceController(
            a, self.G_y, k, np.zeros((1, 1)), self.sample_time, meta, kind
        )

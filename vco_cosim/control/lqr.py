"""VCO-based model-free LQR (4.13)-(4.17) with a Kalman filter on (2.8), and its discretisation.

Design in continuous time (the VCO mode, ~42 kHz, lies above the 10 kHz Nyquist frequency
of the 20 kHz loop, so a filter designed on the sampled VCO model sees an aliased plant):

    u = K x_hat,  K = -R^-1 B_va2' P  (4.16), P from (4.17);
    x_hat' = A x_hat + B2 u + L (y - Cy x_hat - Du u)          (kalman.py).

The observer-based compensator from y to u is then

    xi' = (A + B2 K - L (Cy + Du K)) xi + L y,    u = K xi,

and is discretised at Ts (Tustin by default: no added delay and its frequency response in
the 50-1000 Hz band is that of the continuous one up to <1 % frequency warping; "zoh"
is the step-invariant alternative with D = 0; "observer" discretises the filter exactly
for the held force and closes u_k = K x_hat_k, see estimator.py). The fictitious VCO
feedthrough Du = -1/mv must be cancelled by the same u that drives B2 u: the two nearly
cancel in the VCO row ((B2 - L Du)_3 = (L3 - 1)/mv), and cancelling it with u_{k-1}
instead (the physical one-sample delay) leaves a loop of gain ~ K3 Ts / mv ~ 600 per
sample inside the controller.

The discrete block is validated (tests/control) in the master's sampled loop: y_k reflects
the force held over [t_{k-1}, t_k), u_k = C xi_k + D y_k is held over [t_k, t_{k+1}), on
independent rig models (RCO, Structure#5). The VCO model itself is no test plant for that
loop: its 1/mv feedthrough and 42 kHz mode do not exist physically, and closing the
discrete controller around the sampled VCO model is unstable by design.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vco_cosim.control.discrete import tustin, zoh
from vco_cosim.control.riccati import CareSolution, solve_care_scaled
from vco_cosim.errors import DesignError
from vco_cosim.vco.model import DesignPlant

DISCRETIZATIONS = ("tustin", "zoh", "observer")


@dataclass(frozen=True)
class Compensator:
    """Continuous SISO state-space (A, B, C, D) from y to u."""

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]


def lqr_gain(
    plant: DesignPlant, q: NDArray[np.float64], r: float, max_refine: int = 8
) -> CareSolution:
    """Solve (4.17) for Q = diag(q), R = r (scaled, verified) and return K of (4.16)
    (``max_refine``: see :func:`~vco_cosim.control.riccati.solve_care_scaled`)."""
    qm = np.diag(np.asarray(q, dtype=float))
    rm = np.array([[float(r)]])
    return solve_care_scaled(plant.A, plant.B2, qm, rm, "LQR (4.17)", max_refine)


def lqg_compensator(
    plant: DesignPlant, K: NDArray[np.float64], L: NDArray[np.float64]
) -> Compensator:
    """Observer-based compensator y -> u (no direct feedthrough)."""
    a = plant.A + plant.B2 @ K - L @ (plant.Cy + plant.Du * K)
    return Compensator(a, L.copy(), K.copy(), np.zeros((1, 1)))


def discretize(comp: Compensator, Ts: float, method: str = "tustin") -> Compensator:
    """Discretise the compensator at Ts by Tustin (bilinear) or ZOH ("observer": estimator.py)."""
    if method not in DISCRETIZATIONS[:2]:
        raise DesignError(f"discretization must be one of {DISCRETIZATIONS}, got {method!r}")
    to_discrete = tustin if method == "tustin" else zoh
    ad, bd, cd, dd = to_discrete(comp.A, comp.B, comp.C, comp.D, Ts)
    return Compensator(*(np.asarray(m, dtype=float) for m in (ad, bd, cd, dd)))


def closed_loop_design_poles(
    plant: DesignPlant, K: NDArray[np.float64], L: NDArray[np.float64]
) -> NDArray[np.complex128]:
    """Continuous closed loop of (2.8) with the compensator: eig(A + B2 K) U eig(A - L Cy)."""
    comp = lqg_compensator(plant, K, L)
    top = np.hstack([plant.A, plant.B2 @ K])
    bottom = np.hstack([L @ plant.Cy, comp.A + L @ (plant.Du * K)])
    return np.linalg.eigvals(np.vstack([top, bottom]))

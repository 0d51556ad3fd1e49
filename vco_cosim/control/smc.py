"""VCO-based sliding mode controller (3.20)-(3.56), Table 3.4.

Surface (3.20)-(3.37): with B_va2 = [B21; B22] (3.23), T = [[I, -B21/B22], [0, 1]] (3.26),
[[A11, A12], [A21, A22]] = T A_vn T^-1 (3.27), [[Q11, Q12], [Q21, Q22]] = T' W T (3.30),
Q^11 = Q11 - Q12 Q22^-1 Q12' (3.32), A^11 = A11 - A12 Q22^-1 Q12' (3.34) and P (3x3; the
thesis writes 4x4) from (3.36), S_z = [A12' P + Q12', Q22] (3.37) acts on z = T x_va, so in
x_va coordinates (3.22) S = S_z T.  (3.36) is solved by C's scaled CARE (riccati.py) after
dividing W by its largest entry (P and S scale linearly with W; the law (3.56) does not:
|sigma|^alpha and tanh(sigma/delta) see the absolute scale of W, as in the thesis).

Law (3.55)-(3.56): u = -(S B2)^-1 S A_vn x - k'' (S B2)^-1 |sigma|^alpha ||x|| tanh(sigma/delta),
sigma = S x, on the state estimate of C's Kalman filter (kalman.py, discretised by
estimator.DiscreteKalmanEstimator, exact ZOH in the held force).  The estimate x_hat_k
uses y up to y_{k-1}, so u_k = f(x_hat_k) has no algebraic loop; then the filter takes
(y_k, u_k).  Reachability (3.49): ||S|| {sqrt(2 (1/mv^2 + 1/m0^2)(k_e^2 + c_e^2)) + kv/mv} < k''.
With Table 3.4 and k_e, c_e = 50 % of k0, c0: ||S|| = 8.25e-12, the bracket is
2.49e8 + 7.0e10 s^-2, so the left side is 0.580 < k'' = 10.

Why the estimator's noise ratio is not the LQR's (DEFAULT_NOISE_RATIO = 1e-4).  In the loop
the equivalent control (3.44) is u_l = kv xv - k0 (xv - x0) - c0 (dxv - dx0) on x_hat: it
cancels the nominal actuator suspension in the proof-mass equation (m0 x0'' = kv xv) and
puts the VCO stiffness kv = 7e5 N/m on the estimated displacement, i.e. on y integrated
twice through the filter's drift poles.  The reaching term (3.56) cannot take over: with W
of Table 3.4, sigma ~ 1e-14 << delta = 5e-5, so Tanh(sigma/delta) ~ 1e-10 (boundary layer
everywhere) and u_nl is a state-norm-scaled linear feedback on sigma, ~100 s^-1 at
unit-variance excitation, not a switching term.  With the LQR's ratio 1e-4 the drift poles
sit at 13 Hz, below the 21 Hz actuator mode; the kv x_hat_v loop then has gain and lead
there and, with the physical k0 50 % stiffer, turns the actuator mode unstable (sampled
loop of u_l alone: |z| = 1.00042 at 23 Hz, +8.5 s^-1; the 2-DOF of Table 3.5 grows to a
limit cycle, L 6x the passive one).  Rn/Qn = 1e-2 (SMC_NOISE_RATIO) puts the drift poles at
42 Hz, above the actuator mode and below the band (first 2-DOF mode 47-58 Hz): the linear
part keeps at most a slow drift (|z| - 1 <= 3.3e-4 at the corners, held by u_nl) and the law
attenuates at all corners ErK, ErC = +-50 %.  The one-sample estimate x_hat_{k|k-1} is not
the cause: a first-order-hold estimator that uses y_k (x_hat(t_k)) gives the same radii.
Nor is the continuous law the wrong one to sample: the discrete equivalent control that
holds S x_hat exactly (u from S x_hat_{k+1} = S x_hat_k on the estimator, S G_u = 2 S B2 Ts
since the filter cancels the VCO's 1/mv feedthrough) keeps the proof mass still on
sigma = 0 (S is ~ e4: sigma ~ 8.25e-12 dx0) and attenuates nothing (L ratio 1.01).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from vco_cosim.control.design import register, reject_unknown, take_band, take_float, take_floats
from vco_cosim.control.estimator import DiscreteKalmanEstimator
from vco_cosim.control.kalman import kalman_gain
from vco_cosim.control.riccati import state_scaling
from vco_cosim.errors import DesignError, SimulationError, plain
from vco_cosim.vco.model import DesignPlant, design_plant
from vco_cosim.vco.params import ActuatorParams, VCOParams

#: Accepted normwise residual of (3.36).  With W of Table 3.4 the reduced problem has an
#: almost undamped 60 kHz pair (eig(A^11) = +-3.7e5 j, 0) and R = Q22 ~ 4e8 Q11, so the
#: solution is conditioned ~1e10: double precision reaches ~4e-6 (Newton-refined).
SURFACE_TOL = 1e-5

#: Rn/Qn of the SMC's Kalman filter (module docstring): drift poles at 42 Hz.
SMC_NOISE_RATIO = 1e-2

#: Table 3.4.
TABLE_3_4: dict[str, Any] = {
    "W": [1e-20, 1e-20, 1e-20, 1e-30],
    "k2": 10.0,
    "alpha": 0.012,
    "delta": 5.0e-5,
}


@dataclass(frozen=True)
class SlidingSurface:
    """S (1x4, x_va coordinates), P of (3.36), and the (3.49) bound for given k_e, c_e."""

    S: NDArray[np.float64]
    P: NDArray[np.float64]
    T: NDArray[np.float64]
    reach_bound: float


def sliding_surface(plant: DesignPlant, w: list[float], ke: float, ce: float) -> SlidingSurface:
    """(3.23)-(3.37) and the left side of (3.49)."""
    a, b = plant.A, plant.B2
    b21, b22 = b[:3], float(b[3, 0])
    t = np.eye(4)
    t[:3, 3:] = -b21 / b22
    ti = np.linalg.inv(t)
    az = t @ a @ ti
    a11, a12 = az[:3, :3], az[:3, 3:]
    scale = max(w)
    qz = t.T @ np.diag(np.asarray(w) / scale) @ t
    q11, q12, q22 = qz[:3, :3], qz[:3, 3:], float(qz[3, 3])
    q11h = q11 - q12 @ q12.T / q22
    a11h = a11 - a12 @ q12.T / q22
    p = _care(a11h, a12, q11h, q22) * scale
    sz = np.hstack([a12.T @ p + q12.T * scale, [[q22 * scale]]])
    s = sz @ t
    mv, m0, kv = plant.vco.mv, plant.actuator.m0, plant.vco.kv
    k_unc = math.sqrt(2.0 * (1.0 / mv**2 + 1.0 / m0**2) * (ke**2 + ce**2))
    bound = float(np.linalg.norm(s, 2) * (k_unc + kv / mv))
    return SlidingSurface(s, p, t, bound)


def _care(a: NDArray, b: NDArray, q: NDArray, r: float) -> NDArray[np.float64]:
    """(3.36) time-scaled by |eig(a)|max, state-scaled as riccati.py, Newton-refined, checked."""
    om = float(np.max(np.abs(np.linalg.eigvals(a)))) or 1.0
    rr = np.array([[r / om]])
    a_o, b_o, q_o = a / om, b / om, q / om  # tau = om t: same cost, same P
    t = state_scaling(a_o, b_o, q_o, rr)
    ti = 1.0 / t
    a_s, b_s, q_s = ti[:, None] * a_o * t[None, :], ti[:, None] * b_o, t[:, None] * q_o * t[None, :]
    p_s = sla.solve_continuous_are(a_s, b_s, q_s, rr)
    for _ in range(4):  # Newton-Kleinman refinement
        k = b_s.T @ p_s / rr[0, 0]
        acl = a_s - b_s @ k
        p_s = sla.solve_continuous_lyapunov(acl.T, -(q_s + k.T @ k * rr[0, 0]))
        p_s = 0.5 * (p_s + p_s.T)
    p = ti[:, None] * p_s * ti[None, :]
    res = _residual(a, b, q, r, p)
    stable = np.all(np.linalg.eigvals(a - b @ b.T @ p / r).real < 0)
    if not (res < SURFACE_TOL and stable):
        raise DesignError(f"SMC surface (3.36): Riccati residual {res:.3g} (stable: {stable})")
    return p


def _residual(a: NDArray, b: NDArray, q: NDArray, r: float, p: NDArray) -> float:
    """Normwise relative residual ||res|| / (2 ||P A|| + ||P B B' P|| / r + ||Q||) of (3.36)."""
    pa, pbbp = p @ a, p @ b @ b.T @ p / r
    res = pa + pa.T - pbbp + q
    size = 2 * np.linalg.norm(pa) + np.linalg.norm(pbbp) + np.linalg.norm(q)
    return float(np.linalg.norm(res) / size)


class SMCController:
    """Discrete SMC block: sample_time, reset(), step(y) -> u, to_dict() (kind "smc").

    ``step`` runs the estimator update and the law (3.55)-(3.56) on Python floats (about 3x
    faster than the NumPy expressions in the master's per-sample loop); ``reference_step``
    is the same sample in NumPy (``control`` + ``estimator.update``), kept as the
    reference the fast path is tested against.
    """

    def __init__(
        self,
        plant: DesignPlant,
        surface: SlidingSurface,
        law: dict[str, float],
        estimator: DiscreteKalmanEstimator,
        meta: dict[str, Any],
    ) -> None:
        self.plant, self.surface, self.law = plant, surface, dict(law)
        self.estimator = estimator
        self.sample_time = estimator.sample_time
        self.kind = "smc"
        self.meta = dict(meta)
        self._s = surface.S[0].copy()
        self._sb = float((surface.S @ plant.B2)[0, 0])
        self._sa = (surface.S @ plant.A)[0] / self._sb
        self._fast = (
            tuple(tuple(float(v) for v in row) for row in estimator.Phi),
            tuple(float(v) for v in estimator.G_y[:, 0]),
            tuple(float(v) for v in estimator.G_u[:, 0]),
            tuple(float(v) for v in self._s),
            tuple(float(v) for v in self._sa),
            self.law["k2"] / self._sb,
        )
        self._x = [0.0, 0.0, 0.0, 0.0]

    def control(self, x: NDArray[np.float64]) -> float:
        """(3.55)-(3.56) at state x."""
        sigma = float(self._s @ x)
        k2, alpha, delta = self.law["k2"], self.law["alpha"], self.law["delta"]
        u_l = -float(self._sa @ x)
        u_nl = -k2 / self._sb * abs(sigma) ** alpha * float(np.linalg.norm(x))
        return u_l + u_nl * math.tanh(sigma / delta)

    @property
    def estimate(self) -> NDArray[np.float64]:
        """x_hat_k of the fast path (the state ``step`` uses for the next u)."""
        return np.array(self._x)

    def reset(self) -> None:
        self.estimator.reset()
        self._x = [0.0, 0.0, 0.0, 0.0]

    def step(self, y: float) -> float:
        if not math.isfinite(y):
            raise SimulationError(f"controller input y is not finite ({plain(y)})")
        phi, gy, gu, s, sa, gain = self._fast
        x0, x1, x2, x3 = self._x
        sigma = s[0] * x0 + s[1] * x1 + s[2] * x2 + s[3] * x3
        u_l = -(sa[0] * x0 + sa[1] * x1 + sa[2] * x2 + sa[3] * x3)
        norm = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3)
        law = self.law
        u = u_l - gain * abs(sigma) ** law["alpha"] * norm * math.tanh(sigma / law["delta"])
        if not math.isfinite(u):
            raise SimulationError(f"SMC output not finite ({plain(u)}) for y={plain(y)}")
        self._x = [
            r[0] * x0 + r[1] * x1 + r[2] * x2 + r[3] * x3 + gy[i] * y + gu[i] * u
            for i, r in enumerate(phi)
        ]
        return u

    def reference_step(self, y: float) -> float:
        """One sample in NumPy on ``self.estimator`` (its own state, reset by ``reset``)."""
        if not math.isfinite(y):
            raise SimulationError(f"controller input y is not finite ({plain(y)})")
        u = self.control(self.estimator.estimate)
        self.estimator.update(y, u)
        return u

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "sample_time": self.sample_time,
            "S": self.surface.S.tolist(),
            "law": self.law,
            "design": self.meta,
        }


@register("smc")
def design_smc(
    params: dict[str, Any], sample_time: float, actuator: ActuatorParams, vco: VCOParams
) -> SMCController:
    """Kind "smc": params W (4), k2 (k''), alpha (0..1), delta, uncertainty, noise_ratio."""
    p = dict(params)
    w = take_floats(p, "W", 4, TABLE_3_4["W"])
    law = {k: take_float(p, k, TABLE_3_4[k]) for k in ("k2", "alpha", "delta")}
    if law["alpha"] >= 1.0:
        raise DesignError(f"parameter 'alpha' must lie in (0, 1), got {plain(law['alpha'])}")
    unc = take_float(p, "uncertainty", 0.5)
    ratio = take_float(p, "noise_ratio", SMC_NOISE_RATIO)
    take_band(p)
    reject_unknown(p, "smc")
    plant = design_plant(actuator, vco)
    surf = sliding_surface(plant, w, unc * actuator.k0, unc * actuator.c0)
    if not surf.reach_bound < law["k2"]:
        raise DesignError(
            f"parameter 'k2' (k'') = {law['k2']:g} violates the reachability condition (3.49): "
            f"needs k'' > {surf.reach_bound:.6g}"
        )
    kf = kalman_gain(plant, ratio)
    est = DiscreteKalmanEstimator(plant, kf.L, sample_time)
    meta = {
        "method": "VCO-based SMC (3.20)-(3.56) on a discrete Kalman estimate",
        "W": w,
        "uncertainty": unc,
        "noise_ratio": ratio,
        "condition_3_49": {"lhs": surf.reach_bound, "k2": law["k2"]},
        "S_B2": float((surf.S @ plant.B2)[0, 0]),
        "actuator": actuator.to_dict(),
        "vco": vco.to_dict(),
    }
    return SMCController(plant, surf, law, est, meta)

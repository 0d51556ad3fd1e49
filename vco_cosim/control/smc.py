"""VCO-based sliding mode controller (3.20)-(3.56), Table 3.4.

Surface (3.20)-(3.37): with B_va2 = [B21; B22] (3.23), T = [[I, -B21/B22], [0, 1]] (3.26),
[[A11, A12], [A21, A22]] = T A_vn T^-1 (3.27), [[Q11, Q12], [Q21, Q22]] = T' W T (3.30),
Q^11 = Q11 - Q12 Q22^-1 Q12' (3.32), A^11 = A11 - A12 Q22^-1 Q12' (3.34) and P (3x3; the
thesis writes 4x4) from (3.36), S_z = [A12' P + Q12', Q22] (3.37) acts on z = T x_va, so in
x_va coordinates (3.22) S = S_z T.  The blocks are written in closed form
(:func:`reduced_problem`) and (3.36) is solved where it is well conditioned
(:func:`sliding_surface`).  Why: with W of Table 3.4 the reduced problem has an undamped
60 kHz pair (eig(A^11) = +-3.7e5 j, 0) and R = Q22 ~ 4e8 Q11, its sliding motion spans
|lambda| = 2.5e-5 ... 3.7e5 rad/s, and its unstructured condition number is ~1e10; a residual
in those coordinates (what was accepted before: normwise < 1e-5) is 4e-6 on one CPU and
1.6e-5 on another.  In the scaled coordinates the solver's backward error is ~2e-16, and S
agrees with a 60-digit solution to ~1e-12 of ||S|| (componentwise to ~1e-7, in the entries
S1 = -S0 of x0 - xv that the problem's conditioning leaves least determined).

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
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vco_cosim.control.design import register, reject_unknown, take_band, take_float, take_floats
from vco_cosim.control.estimator import DiscreteKalmanEstimator
from vco_cosim.control.kalman import kalman_gain
from vco_cosim.control.riccati import (
    BACKWARD_TOL,
    ScaledCare,
    certified_poles,
    pow2,
    scaled_care,
    solve_scaled,
)
from vco_cosim.errors import DesignError, SimulationError, plain
from vco_cosim.vco.model import DesignPlant, design_plant
from vco_cosim.vco.params import ActuatorParams, VCOParams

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
    """S (1x4, x_va coordinates), P of (3.36), T (3.26), the (3.49) bound for given k_e, c_e,
    the backward error of P and the certified poles of the sliding motion (3.33), (3.35)."""

    S: NDArray[np.float64]
    P: NDArray[np.float64]
    T: NDArray[np.float64]
    reach_bound: float
    backward_error: float = 0.0
    sliding_poles: NDArray[np.complex128] = field(default_factory=lambda: np.zeros(0, complex))


@dataclass(frozen=True)
class ReducedProblem:
    """(3.26)-(3.34) in closed form: A11, A12 (3.27), Q^11 (3.32), Q12, Q22 (3.30), A^11 (3.34)."""

    A11: NDArray[np.float64]
    A12: NDArray[np.float64]
    A11_hat: NDArray[np.float64]
    Q11_hat: NDArray[np.float64]
    Q12: NDArray[np.float64]
    Q22: float
    mu: float


def reduced_problem(plant: DesignPlant, w: list[float]) -> ReducedProblem:
    """The blocks of (3.27), (3.30), (3.32), (3.34) from m0, mv, kv, cv and diagonal W.

    With mu = m0/mv, (3.26) is T = [[I, t], [0, 1]], t = (0, 0, mu)': z1 = (xv, x0, p),
    p = dxv + mu dx0 (the momentum of proof mass and VCO over mv), z2 = dx0.  Then exactly
    xv' = p - mu z2, x0' = z2, p' = -(kv xv + cv dxv)/mv: the actuator's k0, c0 cancel from
    p' (internal forces).  Forming T A T^-1 numerically leaves that cancellation to rounding
    (entries ~1e-8 where 0 is exact, and an x0 -> p' coupling), so the blocks are written
    out; Q = T' W T (3.30) gives Q12 = (0, 0, w3 mu)', Q22 = w4 + w3 mu^2 and the third
    entry of Q^11 = w3 w4 / Q22 without the subtraction w3 - w3^2 mu^2 / Q22 (which loses it
    entirely: it is 2.4e-19 w3 with Table 3.4).
    """
    mu = plant.actuator.m0 / plant.vco.mv
    rate_kv, rate_cv = plant.vco.kv / plant.vco.mv, plant.vco.cv / plant.vco.mv
    w1, w2, w3, w4 = w
    q22 = w4 + w3 * mu * mu
    g = w3 * mu / q22  # Q12' / Q22 = (0, 0, g)
    a11 = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [-rate_kv, 0.0, -rate_cv]])
    a12 = np.array([[-mu], [1.0], [rate_cv * mu]])
    a11_hat = a11.copy()
    a11_hat[:, 2] = [1.0 + mu * g, -g, -rate_cv * (1.0 + mu * g)]
    q11_hat = np.diag([w1, w2, w3 * w4 / q22])
    q12 = np.array([[0.0], [0.0], [w3 * mu]])
    return ReducedProblem(a11, a12, a11_hat, q11_hat, q12, q22, mu)


def sliding_surface(plant: DesignPlant, w: list[float], ke: float, ce: float) -> SlidingSurface:
    """(3.23)-(3.37) and the left side of (3.49).

    (3.36) is solved in the coordinates of riccati.scaled_care (time scaled by the 60 kHz
    pair of A^11, input and states by powers of two, P~ of unit diagonal) after W is divided
    by the power of two nearest its largest entry (P and S scale linearly with W; the law
    (3.56) does not: |sigma|^alpha and tanh(sigma/delta) see the absolute scale of W, as in the
    thesis).  The solve is accepted by its backward error there (riccati.BACKWARD_TOL), and
    what matters is verified in original coordinates: S of (3.37) as used by the law, the
    sliding motion z1' = (A11 - A12 S_z1 / S_z2) z1 it implies, certified stable, and (3.49).
    """
    scale = float(pow2(max(w)))
    red = reduced_problem(plant, [x / scale for x in w])
    care = scaled_care(red.A11_hat, red.A12, red.Q11_hat, np.array([[red.Q22]]))
    care, p_s, eta = solve_scaled(care, "SMC surface (3.36)")
    if not eta < BACKWARD_TOL:
        raise DesignError(f"SMC surface (3.36): backward error {eta:.3g} exceeds {BACKWARD_TOL:g}")
    p = care.solution_to_original(p_s)
    t = np.eye(4)
    t[2, 3] = red.mu
    s_z1 = red.A12.T @ p + red.Q12.T
    s = np.hstack([s_z1, [[red.Q22]]]) @ t * scale
    poles = _sliding_poles(red, s / scale, care)
    mv, m0, kv = plant.vco.mv, plant.actuator.m0, plant.vco.kv
    k_unc = math.sqrt(2.0 * (1.0 / mv**2 + 1.0 / m0**2) * (ke**2 + ce**2))
    bound = float(np.linalg.norm(s, 2) * (k_unc + kv / mv))
    return SlidingSurface(s, p * scale, t, bound, eta, poles)


def _sliding_poles(red: ReducedProblem, s: NDArray, care: ScaledCare) -> NDArray[np.complex128]:
    """Poles of the sliding motion on sigma = S x_va = 0 for the S the law uses (x_va units),
    certified (riccati.certified_poles) after the exact power-of-two similarity of the solve."""
    s_z1 = s[:, :3]
    s_z2 = float(s[0, 3] - red.mu * s[0, 2])  # S = S_z T, T of (3.26)
    a_sliding = red.A11 - red.A12 @ s_z1 / s_z2
    ti = 1.0 / care.t
    a_cert = ti[:, None] * a_sliding * care.t[None, :] / care.omega
    return certified_poles(a_cert, "SMC sliding motion (3.33)", care.omega)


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
        """controller.json content: S, the law, and ``kernel`` (the C kernel's exact
        parameters, from which ``export`` builds the FMU or the C sources)."""
        from vco_cosim.control.cexport import kernel_entry

        return {
            "kind": self.kind,
            "sample_time": self.sample_time,
            "S": self.surface.S.tolist(),
            "law": self.law,
            "kernel": kernel_entry(self),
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
        "surface_backward_error_3_36": surf.backward_error,
        "sliding_poles": [[float(z.real), float(z.imag)] for z in surf.sliding_poles],
        "S_B2": float((surf.S @ plant.B2)[0, 0]),
        "actuator": actuator.to_dict(),
        "vco": vco.to_dict(),
    }
    return SMCController(plant, surf, law, est, meta)

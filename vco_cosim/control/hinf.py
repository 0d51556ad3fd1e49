"""VCO-based H-infinity controllers: nominal (Controller#3.1) and robust (Controller#3.2).

Both are designed on the nominal design plant (2.8) measuring y = xv'' (2.31), (2.36)-(2.37),
with the exogenous inputs w (VCO disturbance force, (2.7)) and a sensor noise n on y
(y = xv'' + sigma n) and the performance outputs z = [q_v xv'; R u (3.15); Q y_a (3.14)].

* kind "hinf" (#3.1): no uncertainty model.  Its weights are not in the thesis; chosen:
  q_v = 1e4 (cheap VCO-velocity performance: the result does not change for q_v >= 1e4),
  R = 1, sigma = 4 (the noise level sets the loop gain; 4 gives ~ -31 dB at the 146 Hz
  peak of the Table 3.1 SDOF, the thesis's figure).  Q = 0.
* kind "hinf-robust" (#3.2): Fig. 3.2.  In addition, y_a = y - w_e (3.11) is what the
  controller measures, and z_w = [W1 y_a; W2 y_a] (3.12)-(3.13) with W1, W2 of (3.5)-(3.8)
  at k_e = c_e = 50 % (3.1)-(3.2).  By (3.3), ||T_{z_w w_e}||_inf < 1/sqrt(2) would
  guarantee stability for all |Delta_k|, |Delta_c| <= 1 (small gain, ||Delta||_2 <= sqrt(2)).
  Defaults q_v = 1e4, R = 1, sigma = 0 (w_e itself is then the measurement noise), Q = 0.
  Known limits (see tests): ~-18 dB on the Table 3.1 SDOF, stable at all +-50 % corners,
  but ||T_{z_w w_e}|| ~ 16 (no small-gain certificate) and SB10AD's central controller
  does not attain its own gamma (1.62 claimed, 188 verified): meta["gamma_attained"].

Why not the thesis's Q = 0.32, R = 1.4e4 with w_d alone (Fig. 3.2 as printed)?  In (2.8)
the in-band response is quasi-static (xv ~ x1, y/u ~ -s^2/kv ~ 1 at 146 Hz) while y has the
1/mv = 1e5 feedthrough; with those weights the optimum is set above 10 kHz and the
controller is ~0 in band (|K(146 Hz)| ~ 5e-3, +3.6 dB on the SDOF: see tests).  The noise
input n is the missing ingredient: without it the optimum cancels w through the 1/mv
feedthrough instead of damping the VCO.

W(s) is realised on the nominal plant's own state matrix: from (2.3)-(2.4),
((m0 + mv) s^2 + kv) / W_den(s) = (X0 - Xv)/U, so W2 = k_e (x0 - xv)/u and
W1 = c_e (x0' - xv')/u: A_W = A_va, B_W = B_va2, C_W = [[0, 0, -c_e, c_e], [-k_e, k_e, 0, 0]],
driven by y_a.  This avoids the ill-conditioned companion form of the quartic (3.6).

Synthesis: python-control ``hinfsyn`` (slycot SB10AD, central controller) on the
time-scaled, state-balanced plant (lmi.scale_plant); Dyu = -1/mv is designed out
(y - Dyu u) and absorbed back.  The closed-loop H-infinity norm is then recomputed in the
original coordinates by a frequency sweep (lmi.hinf_norm).  Discretisation: ZOH (lmi.zoh).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np

from vco_cosim.control.base import DiscreteStateSpaceController
from vco_cosim.control.design import register, reject_unknown, take_band, take_float
from vco_cosim.control.h2hinf import OMEGA_SCALE, _poles, design_meta
from vco_cosim.control.lmi import (
    GeneralizedPlant,
    StateSpace,
    absorb_dyu,
    hinf_norm,
    lft_gains,
    scale_plant,
    unscale_controller,
    zoh,
)
from vco_cosim.errors import DesignError
from vco_cosim.vco.model import design_plant
from vco_cosim.vco.params import ActuatorParams, VCOParams

NOMINAL_DEFAULTS: dict[str, float] = {"q_v": 1.0e4, "R": 1.0, "sigma": 4.0, "Q": 0.0}
ROBUST_DEFAULTS: dict[str, float] = {
    "q_v": 1.0e4,
    "R": 1.0,
    "sigma": 0.0,
    "Q": 0.0,
    "uncertainty": 0.5,
}


@dataclass(frozen=True)
class HinfDesign:
    """Continuous controller, generalized plant, synthesis bound and verified norm."""

    K: StateSpace
    plant: GeneralizedPlant
    gamma: float
    hinf: float
    hinf_freq_hz: float
    poles: np.ndarray
    robust_channel_hinf: float | None = None


def hinf_plant(
    actuator: ActuatorParams,
    vco: VCOParams,
    weights: dict[str, float],
    uncertainty: float | None = None,
) -> GeneralizedPlant:
    """Inputs [w, n (, w_e)], outputs [q_v xv', R u, (W1 y_a, W2 y_a,) (Q y_a)], y_a."""
    p = design_plant(actuator, vco)
    sig, q, q_v, r = weights["sigma"], weights["Q"], weights["q_v"], weights["R"]
    unc = uncertainty is not None
    dsc = weights.get("d_scale", 1.0)
    cols = [p.Dw] + ([sig] if sig > 0 else []) + ([-dsc] if unc else [])
    dyw = np.array([cols])
    nw = dyw.shape[1]
    a, bw = p.A, np.hstack([p.B1, np.zeros((4, nw - 1))])
    bu, cy = p.B2, p.Cy
    cz = np.zeros((2, 4))
    cz[0, 2] = q_v
    dzu = np.array([[0.0], [r]])
    if unc:
        a = np.block([[p.A, np.zeros((4, 4))], [p.B2 @ p.Cy, p.A]])
        bw = np.vstack([bw, p.B2 @ dyw])
        bu = np.vstack([p.B2, p.B2 * p.Du])
        cy = np.hstack([p.Cy, np.zeros((1, 4))])
        ke, ce = uncertainty * actuator.k0, uncertainty * actuator.c0
        cw = np.array([[0.0, 0.0, -ce, ce], [-ke, ke, 0.0, 0.0]]) / dsc
        cz = np.vstack([np.hstack([cz, np.zeros((2, 4))]), np.hstack([np.zeros((2, 4)), cw])])
        dzu = np.vstack([dzu, np.zeros((2, 1))])
    dzw = np.zeros((cz.shape[0], nw))
    if q > 0:
        cz, dzw = np.vstack([cz, q * cy]), np.vstack([dzw, q * dyw])
        dzu = np.vstack([dzu, [[q * p.Du]]])
    return GeneralizedPlant(a, bw, bu, cz, dzw, dzu, cy, dyw, np.array([[p.Du]]))


def hinf_controller(g: GeneralizedPlant) -> tuple[StateSpace, float]:
    """Central H-infinity controller (hinfsyn on the scaled plant), in original units."""
    g0 = GeneralizedPlant(**{**g.__dict__, "Dyu": np.zeros((1, 1))})
    gs, sc = scale_plant(g0, OMEGA_SCALE, np.ones(g.Bw.shape[1]), np.ones(g.Cz.shape[0]))
    big = ct.ss(
        gs.A,
        np.hstack([gs.Bw, gs.Bu]),
        np.vstack([gs.Cz, gs.Cy]),
        np.block([[gs.Dzw, gs.Dzu], [gs.Dyw, gs.Dyu]]),
    )
    try:
        kc, _, gam, _ = ct.hinfsyn(big, 1, 1)
    except Exception as exc:  # slycot raises several error types on infeasibility
        raise DesignError(f"H-infinity synthesis failed: {exc}") from exc
    ks = StateSpace(*(np.atleast_2d(np.asarray(m, float)) for m in (kc.A, kc.B, kc.C, kc.D)))
    return absorb_dyu(unscale_controller(ks, sc), g.Dyu), float(gam)


def hinf_design(g: GeneralizedPlant, robust_rows: list[int] | None = None) -> HinfDesign:
    """Synthesise and verify: stable closed loop and its H-infinity norm in original units."""
    k, gam = hinf_controller(g)
    cl = g.closed_loop(k)
    if not np.all(cl.poles.real < 0):
        raise DesignError("H-infinity synthesis: the closed loop on (2.8) is not stable")
    hinf, w = hinf_norm(cl, gains=lft_gains(g, k))
    rob = None
    if robust_rows:
        rob = hinf_norm(cl, gains=lft_gains(g, k, slice(-1, None), robust_rows))[0]
    return HinfDesign(k, g, gam, hinf, w / (2 * math.pi), cl.poles, rob)


@register("hinf")
def design_hinf(
    params: dict[str, Any], sample_time: float, actuator: ActuatorParams, vco: VCOParams
) -> DiscreteStateSpaceController:
    """Kind "hinf" (Controller#3.1): params q_v, R, sigma (> 0), Q (>= 0), band_hz."""
    p = dict(params)
    w = _weights(p, NOMINAL_DEFAULTS)
    take_band(p)
    reject_unknown(p, "hinf")
    d = hinf_design(hinf_plant(actuator, vco, w))
    return _block(d, w, sample_time, actuator, vco, "hinf", None)


@register("hinf-robust")
def design_hinf_robust(
    params: dict[str, Any], sample_time: float, actuator: ActuatorParams, vco: VCOParams
) -> DiscreteStateSpaceController:
    """Kind "hinf-robust" (Controller#3.2, Fig. 3.2): as "hinf" plus uncertainty (k_e/k0)."""
    p = dict(params)
    w = _weights(p, ROBUST_DEFAULTS)
    unc = take_float(p, "uncertainty", ROBUST_DEFAULTS["uncertainty"])
    if unc >= 1.0:
        raise DesignError(f"parameter 'uncertainty' must be < 1 (k_e < k0), got {unc!r}")
    take_band(p)
    reject_unknown(p, "hinf-robust")
    g = hinf_plant(actuator, vco, w, unc)
    d = hinf_design(g, robust_rows=[2, 3])
    return _block(d, w, sample_time, actuator, vco, "hinf-robust", unc)


def _weights(p: dict[str, Any], defaults: dict[str, float]) -> dict[str, float]:
    w = {k: take_float(p, k, defaults[k]) for k in ("q_v", "R")}
    for key in ("sigma", "Q"):
        q = p.pop(key, defaults[key])
        if isinstance(q, bool) or not isinstance(q, int | float) or not math.isfinite(q) or q < 0:
            raise DesignError(f"parameter {key!r} must be a finite number >= 0, got {q!r}")
        w[key] = float(q)
    if w["sigma"] == 0 and "uncertainty" not in defaults:
        raise DesignError("parameter 'sigma' must be > 0 without an uncertainty channel")
    return w


def _block(
    d: HinfDesign,
    w: dict[str, float],
    ts: float,
    actuator: ActuatorParams,
    vco: VCOParams,
    kind: str,
    unc: float | None,
) -> DiscreteStateSpaceController:
    kd = zoh(d.K, ts)
    meta = design_meta(d.K, kd, d.plant, ts, actuator, vco)
    meta.update(
        method="H-infinity output feedback (central, hinfsyn/SB10AD) on the scaled plant",
        weights=w,
        uncertainty=unc,
        gamma_synthesis=d.gamma,
        gamma_attained=bool(d.hinf <= 1.02 * d.gamma),
        hinf_norm=d.hinf,
        hinf_peak_hz=d.hinf_freq_hz,
        robust_channel_hinf=d.robust_channel_hinf,
        closed_loop_poles=_poles(d.poles),
    )
    return DiscreteStateSpaceController(kd.A, kd.B, kd.C, kd.D, ts, meta, kind)

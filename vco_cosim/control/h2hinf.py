"""VCO-based mixed H2/H-infinity output feedback (2.21)-(2.38), Table 2.3 weights.

Generalized plant G (2.21)-(2.37) on x_G = x_va (2.9): z2 = sqrt(W2) xv' (2.30),
z_inf = sqrt(W_inf) u (2.33), y = xv'' with D_G1y = 1/mv, D_G2y = -1/mv (2.31), (2.36)-(2.37).
(2.38) is solved with the common-Lyapunov change-of-variables LMIs (Scherer, Gahinet,
Chilali 1997; vco_cosim.control.lmi) on a time-scaled, state-balanced copy of G;
D_G2y is handled by designing for y - D_G2y u and absorbing it afterwards. The result is
checked in original coordinates: closed-loop poles, ||T_z2w||_2 from the Gramian,
||T_zinf w||_inf by a frequency sweep of the LFT (lmi.h2_norm, lmi.hinf_norm).

What decides the design. Both channels live at the VCO mode (sqrt(kv/mv) ~ 42 kHz): the
open-loop ||T_z2w||_2 is that lightly damped mode (H2^2 = W2 / (2 mv (c0 + cv)) for a pure
damper), and for a controller acting as a damper c on the VCO, |T_zinf w| peaks there at
sqrt(W_inf) c / (c + c0 + cv). The optimum of (2.38) is such a damper, flat from ~100 Hz to
beyond 10 kHz, with c ~ (c0 + cv) g / (1 - g), g = gamma / sqrt(W_inf); the in-band damping
of the structure is that c. In exact arithmetic W2 only scales the objective and W_inf acts
through gamma / sqrt(W_inf) alone; numerically the LMI's bound on X, Y and its margins make
W2 = 2 or 0.05 move the controller by up to ~8 %, and W_inf = 4 with gamma = 1.94
degenerates where W_inf = 1, gamma = 0.97 does not: gamma is tuned at Table 2.3's weights.

gamma is not given by the thesis. Default 0.97: the largest round value with a clear margin
below the degeneration found at gamma ~ 0.983-0.985, where the optimum stops damping the VCO
and cancels w through the 1/mv feedthrough of y instead (a virtual mass; controller poles
beyond 1e10 rad/s, less in-band damping: c(210 Hz) falls from ~40 to ~27 N s/m). Such
solutions are refused (DesignError naming gamma, ``MAX_POLE_RAD_S``). 0.95 -> 0.97 raises
the in-band damping from ~24 to ~36-40 N s/m and improves every plate peak and the SDOF
(Table 3.1) peak (-9.4 -> -11.3 dB).

The continuous controller is discretised by ZOH (Tustin would put its fast poles near
z = -1), Ts = 5e-5 s by default.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from vco_cosim.control.base import DiscreteStateSpaceController
from vco_cosim.control.design import register, reject_unknown, take_band, take_float
from vco_cosim.control.lmi import (
    GeneralizedPlant,
    StateSpace,
    absorb_dyu,
    h2_norm,
    hinf_norm,
    lft_gains,
    mixed_synthesis,
    sampled_loop_radius,
    scale_plant,
    unscale_controller,
    zoh,
)
from vco_cosim.errors import DesignError
from vco_cosim.vco.model import design_plant
from vco_cosim.vco.params import ActuatorParams, VCOParams

DEFAULTS: dict[str, float] = {"W2": 0.5, "W_inf": 1.0, "gamma": 0.97}
#: Time scale of the synthesis (rad/s): geometric middle of the 21 Hz and 42 kHz modes.
OMEGA_SCALE = 2 * np.pi * 1000.0
#: A continuous controller pole beyond this (rad/s, ~400 x the VCO mode) marks the
#: degenerate feedthrough-cancelling optimum (healthy designs: ~1e6, degenerate: ~1e10).
MAX_POLE_RAD_S = 1e8


@dataclass(frozen=True)
class MixedDesign:
    """Continuous controller K (y -> u), its plant and the norms checked in original units."""

    K: StateSpace
    plant: GeneralizedPlant
    gamma: float
    h2_bound: float
    h2: float
    hinf: float
    hinf_freq_hz: float
    poles: np.ndarray


def h2hinf_plant(
    actuator: ActuatorParams, vco: VCOParams, w2: float, w_inf: float
) -> GeneralizedPlant:
    """(2.21)-(2.37): z = [z2; z_inf] = [sqrt(W2) xv'; sqrt(W_inf) u], y = xv''."""
    p = design_plant(actuator, vco)
    cz = np.zeros((2, 4))
    cz[0, 2] = np.sqrt(w2)
    return GeneralizedPlant(
        A=p.A,
        Bw=p.B1,
        Bu=p.B2,
        Cz=cz,
        Dzw=np.zeros((2, 1)),
        Dzu=np.array([[0.0], [np.sqrt(w_inf)]]),
        Cy=p.Cy,
        Dyw=np.array([[p.Dw]]),
        Dyu=np.array([[p.Du]]),
    )


def mixed_h2hinf(
    actuator: ActuatorParams, vco: VCOParams, w2: float, w_inf: float, gamma: float
) -> MixedDesign:
    """Solve (2.38) and verify ||T_z2w||_2 (Gramian) and ||T_zinf w||_inf (sweep) unscaled."""
    g = h2hinf_plant(actuator, vco, w2, w_inf)
    g0 = GeneralizedPlant(**{**g.__dict__, "Dyu": np.zeros((1, 1))})
    gs, sc = scale_plant(g0, OMEGA_SCALE, np.ones(1), np.ones(2))
    ks, nu = mixed_synthesis(gs, [0], [1], gamma)
    k = absorb_dyu(unscale_controller(ks, sc), g.Dyu)
    cl = g.closed_loop(k)
    h2 = h2_norm(StateSpace(cl.A, cl.B, cl.C[:1], cl.D[:1]))
    hinf, w_peak = hinf_norm(cl, gains=lft_gains(g, k, rows=[1]))
    if not (np.all(cl.poles.real < 0) and hinf < gamma * (1 + 1e-6)):
        raise DesignError(
            f"parameter 'gamma' = {gamma:g}: the LMI solution does not give a stable loop with "
            f"||T_zinf w||_inf < gamma (achieved {hinf:.4g})"
        )
    fastest = float(np.max(np.abs(k.poles))) if k.A.size else 0.0
    if fastest > MAX_POLE_RAD_S:
        w_vco = float(np.sqrt(vco.kv / vco.mv))
        raise DesignError(
            f"parameter 'gamma' = {gamma:g} is not reachable by a VCO damper: the optimum "
            f"degenerates into cancelling w through the 1/mv feedthrough of y (controller "
            f"pole at {fastest:.3g} rad/s, {fastest / w_vco:.3g} x the VCO mode); use a smaller "
            f"gamma (with Table 2.3's W2, W_inf: gamma <= 0.98)"
        )
    return MixedDesign(
        k, g, gamma, nu * np.sqrt(OMEGA_SCALE), h2, hinf, w_peak / (2 * np.pi), cl.poles
    )


@register("h2hinf")
def design_h2hinf(
    params: dict[str, Any], sample_time: float, actuator: ActuatorParams, vco: VCOParams
) -> DiscreteStateSpaceController:
    """Design kind "h2hinf": params W2, W_inf (Table 2.3), gamma (default 0.97), band_hz."""
    p = dict(params)
    w2 = take_float(p, "W2", DEFAULTS["W2"])
    w_inf = take_float(p, "W_inf", DEFAULTS["W_inf"])
    gamma = take_float(p, "gamma", DEFAULTS["gamma"])
    take_band(p)
    reject_unknown(p, "h2hinf")
    d = mixed_h2hinf(actuator, vco, w2, w_inf, gamma)
    kd = zoh(d.K, sample_time)
    meta = design_meta(d.K, kd, d.plant, sample_time, actuator, vco)
    meta.update(
        method="mixed H2/Hinf output feedback (2.38), LMI (Scherer-Gahinet-Chilali 1997)",
        W2=w2,
        W_inf=w_inf,
        gamma=gamma,
        gamma_requested=gamma,
        gamma_achieved=d.hinf,
        h2_bound_lmi=d.h2_bound,
        h2_norm=d.h2,
        hinf_norm=d.hinf,
        hinf_peak_hz=d.hinf_freq_hz,
        controller_fastest_pole_rad_s=float(np.max(np.abs(d.K.poles))),
        closed_loop_poles=_poles(d.poles),
    )
    return DiscreteStateSpaceController(kd.A, kd.B, kd.C, kd.D, sample_time, meta, "h2hinf")


def design_meta(
    k: StateSpace,
    kd: StateSpace,
    g: GeneralizedPlant,
    ts: float,
    actuator: ActuatorParams,
    vco: VCOParams,
) -> dict[str, Any]:
    """Common controller.json design fields, incl. the sampled design-plant loop check."""
    rho = sampled_loop_radius(g.A, g.Bu, g.Cy, float(g.Dyu[0, 0]), kd, ts)
    return {
        "discretization": "zoh",
        "continuous": {"A": k.A.tolist(), "B": k.B.tolist(), "C": k.C.tolist(), "D": k.D.tolist()},
        "sampled_design_plant_radius": rho,
        "actuator": actuator.to_dict(),
        "vco": vco.to_dict(),
    }


def _poles(p: np.ndarray) -> list[list[float]]:
    return [[float(z.real), float(z.imag)] for z in np.sort_complex(p)]

"""VCO-based mixed H2/H-infinity output feedback (2.21)-(2.38), Table 2.3 weights.

Generalized plant G (2.21)-(2.37) on x_G = x_va (2.9): z2 = sqrt(W2) xv' (2.30),
z_inf = sqrt(W_inf) u (2.33), y = xv'' with D_G1y = 1/mv, D_G2y = -1/mv (2.31), (2.36)-(2.37).
(2.38) is solved with the common-Lyapunov change-of-variables LMIs of lmi.py (Scherer,
Gahinet, Chilali 1997) on a time-scaled, state-balanced copy of G; D_G2y is handled by
designing for y - D_G2y u and absorbing it afterwards (lmi.absorb_dyu).

gamma is not given by the thesis. Default 0.95: ||T_zinf w||_inf = ||u / w||_inf < 0.95, the
coil force stays below the VCO coupling force w = kv x1 (2.7) at every frequency. For
gamma >= 1 the optimum drifts to cancelling w through the 1/mv feedthrough of y
(controller poles beyond 1e10 rad/s, a numerically degenerate controller); below 1 the
controller is well conditioned and ||T_z2w||_2 falls monotonically with gamma.

The continuous controller is discretised by ZOH (lmi.zoh: Tustin would put its fast
poles near z = -1), Ts = 5e-5 s by default.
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

DEFAULTS: dict[str, float] = {"W2": 0.5, "W_inf": 1.0, "gamma": 0.95}
#: Time scale of the synthesis (rad/s): geometric middle of the 21 Hz and 42 kHz modes.
OMEGA_SCALE = 2 * np.pi * 1000.0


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
    return MixedDesign(
        k, g, gamma, nu * np.sqrt(OMEGA_SCALE), h2, hinf, w_peak / (2 * np.pi), cl.poles
    )


@register("h2hinf")
def design_h2hinf(
    params: dict[str, Any], sample_time: float, actuator: ActuatorParams, vco: VCOParams
) -> DiscreteStateSpaceController:
    """Design kind "h2hinf": params W2, W_inf (Table 2.3), gamma (default 0.95), band_hz."""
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
        h2_bound_lmi=d.h2_bound,
        h2_norm=d.h2,
        hinf_norm=d.hinf,
        hinf_peak_hz=d.hinf_freq_hz,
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

"""VCO-based mixed H2/H-infinity output feedback (2.21)-(2.38), Table 2.3 weights.

Generalized plant G (2.21)-(2.37) on x_G = x_va (2.9): z2 = sqrt(W2) xv' (2.30),
z_inf = sqrt(W_inf) u (2.33), y = xv'' with D_G1y = 1/mv, D_G2y = -1/mv (2.31), (2.36)-(2.37).
(2.38) is solved with the common-Lyapunov change-of-variables LMIs (Scherer, Gahinet,
Chilali 1997; vco_cosim.control.synthesis) on a time-scaled, state-balanced copy of G with
z scaled by (sqrt W2, sqrt W_inf), so the scaled problem depends on gamma / sqrt(W_inf)
alone (W2 only scales the objective, as in exact arithmetic); D_G2y is handled by designing
for y - D_G2y u and absorbing it afterwards.  The result is checked in original
coordinates: closed-loop poles certified stable beyond rounding, ||T_z2w||_2 from the
Gramian, ||T_zinf w||_inf by a frequency sweep of the LFT (lmi.h2_norm, lmi.hinf_norm).

What decides the design, and what does not.  Both channels live at the VCO mode
(sqrt(kv/mv) ~ 42 kHz): the open-loop ||T_z2w||_2 is that lightly damped mode (H2^2 =
W2 / (2 mv (c0 + cv)) for a pure damper), and for a controller acting as a damper c on the
VCO, |T_zinf w| peaks there at sqrt(W_inf) c / (c + c0 + cv), so the active H-infinity
constraint sets c ~ (c0 + cv) g / (1 - g), g = gamma / sqrt(W_inf) (37.8 N s/m at 0.97).
Nothing in (2.38) sees the controller far below the VCO mode: the LMI's optimal face holds
dampers whose high-pass corner lies anywhere from ~100 Hz to ~1 kHz at the same bound, so
an interior-point optimum is whichever the solver's last iterations happen to reach (on the
RCO of Table 4.1 -10.9 ... -11.3 dB for 1e-13 relative changes of the inputs, -3.4 dB at
the face's centre, -13 dB with a looser bound on X, Y).  The design is therefore made
unique in two steps:

1. synthesis.mixed_synthesis returns the analytic centre of the LMI's (1 + 1e-3)-optimal
   set: a unique, well-conditioned point, the same whichever solver found the optimum;
2. :func:`extend_damper` carries the damper it describes down below the band: the centre
   puts the damper's corner (a real controller pole) at ~614 Hz, inside the band, where
   (2.38) does not ask for it; it is moved to f_leak = half the band's lower edge (25 Hz),
   M(s) = (s + w_c)/(s + w_L), which leaves K at the VCO mode unchanged to (w_c - w_L)/w
   (~1.4 %: ||T_zinf w||_inf 0.96955 -> 0.96963) and is verified like the rest.

Result with the defaults: ||T_zinf w||_inf = 0.9696, the SDOF/RCO peak -13.2 dB, plates
#1-#4 -20.1/-14.9, -18.7/-17.5, -17.4/-18.8, -12.3/-8.7 dB (exact sampled-data FRF).

gamma is not given by the thesis. Default 0.97, as before (c ~ 38 N s/m; 0.99 gives -17.5 dB
on the RCO with controller poles up to 40 x the VCO mode).  From gamma ~ 1.1 the optimum
degenerates into cancelling w through the 1/mv feedthrough of y (a virtual mass; controller
poles beyond 100 x the VCO mode, ``MAX_POLE_FACTOR``): refused with a DesignError naming
gamma.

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
    HINF_RTOL,
    GeneralizedPlant,
    StateSpace,
    absorb_dyu,
    certified_stable_poles,
    h2_norm,
    hinf_norm,
    lft_gains,
    sampled_loop_radius,
    scale_plant,
    unscale_controller,
    zoh,
)
from vco_cosim.control.synthesis import mixed_synthesis
from vco_cosim.errors import DesignError
from vco_cosim.vco.model import design_plant
from vco_cosim.vco.params import ActuatorParams, VCOParams

DEFAULTS: dict[str, float] = {"W2": 0.5, "W_inf": 1.0, "gamma": 0.97}
#: Time scale of the synthesis (rad/s): geometric middle of the 21 Hz and 42 kHz modes.
OMEGA_SCALE = 2 * np.pi * 1000.0
#: A controller pole beyond this multiple of the design plant's fastest mode (the VCO
#: mode) marks the degenerate optimum that cancels w through the 1/mv feedthrough of y:
#: two decades past the last time scale the plant has, a pole shapes no plant dynamics and
#: serves the algebraic feedthrough alone (centres: 0.1 x at gamma = 0.97, 42 x at 0.99;
#: degenerate: 1200 x at 1.1, 7400 x at 1.5).
MAX_POLE_FACTOR = 100.0
#: Default corner of the damper below the band, as a fraction of the band's lower edge.
LEAK_FRACTION = 0.5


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
    h2_optimum: float = 0.0
    moved_poles: tuple[float, ...] = ()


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


def extend_damper(k: StateSpace, f_leak_hz: float, f_upper_hz: float) -> tuple[StateSpace, tuple]:
    """K times M(s) = (s + w_c) / (s + w_L) for every real pole -w_c of K with
    w_L < w_c < 2 pi f_upper: a damper whose high-pass corner lies in the band is carried
    down to f_leak.  M(inf) = 1 and |M - 1| <= (w_c - w_L) / w, so K is unchanged at the VCO
    mode up to that fraction (module docstring).  Returns (K M, the moved corners [rad/s])."""
    w_l, w_hi = 2 * np.pi * f_leak_hz, 2 * np.pi * f_upper_hz
    poles = np.linalg.eigvals(k.A) if k.A.size else np.zeros(0, complex)
    real = poles[np.abs(poles.imag) <= 1e-12 * np.abs(poles)].real
    corners = tuple(sorted(float(-p) for p in real if w_l < -p < w_hi))
    out = k
    for w_c in corners:
        n = out.A.shape[0]
        a = np.zeros((n + 1, n + 1))
        a[:n, :n], a[n, :n], a[n, n] = out.A, out.C[0], -w_l
        b = np.vstack([out.B, out.D])
        c = np.hstack([out.C, [[w_c - w_l]]])
        out = StateSpace(a, b, c, out.D.copy())
    return out, corners


def mixed_h2hinf(
    actuator: ActuatorParams,
    vco: VCOParams,
    w2: float,
    w_inf: float,
    gamma: float,
    band_hz: tuple[float, float] = (50.0, 1000.0),
    f_leak_hz: float | None = None,
) -> MixedDesign:
    """Solve (2.38) (synthesis.mixed_synthesis: the analytic centre of its LMI's near-optimal
    set), carry its damper down to f_leak, verify ||T_z2w||_2 (Gramian) and ||T_zinf w||_inf
    (sweep) in original units."""
    f_leak = LEAK_FRACTION * band_hz[0] if f_leak_hz is None else f_leak_hz
    g = h2hinf_plant(actuator, vco, w2, w_inf)
    g0 = GeneralizedPlant(**{**g.__dict__, "Dyu": np.zeros((1, 1))})
    # z scaled by (sqrt W2, sqrt W_inf): the scaled problem depends on gamma / sqrt(W_inf) only
    sz = np.sqrt([w2, w_inf])
    gs, sc = scale_plant(g0, OMEGA_SCALE, np.ones(1), sz)
    ks, nu_star, nu = mixed_synthesis(gs, [0], [1], gamma / sz[1])
    k, moved = extend_damper(absorb_dyu(unscale_controller(ks, sc), g.Dyu), f_leak, band_hz[1])
    _refuse_degenerate(k, g, gamma)
    cl = g.closed_loop(k)
    poles = certified_stable_poles(cl.A, f"parameter 'gamma' = {gamma:g}: closed loop on (2.8)")
    h2 = h2_norm(StateSpace(cl.A, cl.B, cl.C[:1], cl.D[:1]))
    hinf, w_peak = hinf_norm(cl, gains=lft_gains(g, k, rows=[1]))
    if not hinf <= gamma * (1 + HINF_RTOL):
        raise DesignError(
            f"parameter 'gamma' = {gamma:g}: the controller does not give "
            f"||T_zinf w||_inf < gamma (achieved {hinf:.4g})"
        )
    scale = np.sqrt(OMEGA_SCALE) * sz[0]
    return MixedDesign(
        k, g, gamma, nu * scale, h2, hinf, w_peak / (2 * np.pi), poles, nu_star * scale, moved
    )


def _refuse_degenerate(k: StateSpace, g: GeneralizedPlant, gamma: float) -> None:
    fastest = float(np.max(np.abs(k.poles))) if k.A.size else 0.0
    plant_fastest = float(np.max(np.abs(np.linalg.eigvals(g.A))))
    if fastest > MAX_POLE_FACTOR * plant_fastest:
        raise DesignError(
            f"parameter 'gamma' = {gamma:g} is not reachable by a VCO damper: the optimum "
            f"degenerates into cancelling w through the 1/mv feedthrough of y (controller "
            f"pole at {fastest:.3g} rad/s, {fastest / plant_fastest:.3g} x the VCO mode); use "
            f"a smaller gamma"
        )


@register("h2hinf")
def design_h2hinf(
    params: dict[str, Any], sample_time: float, actuator: ActuatorParams, vco: VCOParams
) -> DiscreteStateSpaceController:
    """Design kind "h2hinf": params W2, W_inf (Table 2.3), gamma (default 0.97), band_hz,
    f_leak (Hz, below the band; default half its lower edge)."""
    p = dict(params)
    w2 = take_float(p, "W2", DEFAULTS["W2"])
    w_inf = take_float(p, "W_inf", DEFAULTS["W_inf"])
    gamma = take_float(p, "gamma", DEFAULTS["gamma"])
    band = take_band(p)
    f_leak = take_float(p, "f_leak", LEAK_FRACTION * band[0])
    if not f_leak < band[0]:
        raise DesignError(
            f"parameter 'f_leak' must lie below the band ({band[0]:g} Hz), got {f_leak!r}"
        )
    reject_unknown(p, "h2hinf")
    d = mixed_h2hinf(actuator, vco, w2, w_inf, gamma, band, f_leak)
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
        h2_bound_lmi_optimum=d.h2_optimum,
        f_leak_hz=f_leak,
        damper_corners_moved_hz=[w / (2 * np.pi) for w in d.moved_poles],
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

"""VCO-based H-infinity controllers: nominal (Controller#3.1) and robust (Controller#3.2).

Both are designed on the nominal design plant (2.8) alone (actuator of Table 2.1 + VCO of
Table 2.2, never a structure), measuring the VCO acceleration y = xv'' (2.31), (2.36)-(2.37).

Generalized plant (our weights; the thesis's Q = 0.32, R = 1.4e4 are not used, see below):

* exogenous inputs  [w, n (, w_e)]: w the VCO disturbance force (2.7), n a sensor noise with
  y_meas = y_a + sigma n, and for #3.2 the uncertainty signal w_e of Fig. 3.2;
* performance outputs [q_v xv', R W_u(s) u (, W1 y_a, W2 y_a) (, Q y_a)];
* measurement y_meas; y_a = y - w_e (3.11) is the (noise-free) acceleration of the
  uncertain actuator + VCO, so n does not pass through W1, W2 (the uncertainty acts on the
  physical motion, the noise is added by the sensor).

kind "hinf" (#3.1): q_v = 1e4, R = 1, sigma = 3.8, W_u = 1, no uncertainty channel.  sigma
sets the loop gain; 3.8 gives the thesis's -31.3 dB at the 146 Hz peak of the Table 3.1 SDOF
(4.0 gives -31.1 dB).  This is the natural maximal-nominal-performance design: it notches
the nominal actuator resonance and is therefore fragile to k0/c0 errors.  On the SDOF rig
it is stable at the +-50 % corners but with no margin: unstable from ErC = -66 % at
ErK = +50 %, ErC = -52 % at ErK = -50 %, ErK = +67 % at ErC = -50 %; on its own design
plant (2.8) with k0, c0 +-50 % it has unstable members (see the tests).  The thesis's
"unstable at (50, -50)" is not reproduced by any weighting we tried at -31.3 +- 1 dB
nominal: ours (q_v, sigma, R), the thesis's own z = [R u; Q y_a] of (3.14)-(3.15) at its
Q/R = 2.3e-5 (sigma = 0.65: -31.5 dB, stable at all corners), ours + Q y_a (Q <= 2.5e-3;
from 2.6e-3 the nominal rig is unstable).  In every family the corner fails through the
physical actuator mode near 26 Hz, and only from about -35.5 dB nominal on.

kind "hinf-robust" (#3.2): Fig. 3.2.  As #3.1 plus the uncertainty channel w_e -> [W1 y_a;
W2 y_a] of (3.5)-(3.8) at k_e = c_e = 50 % (3.1)-(3.2), and a control-effort weight rising
below the band, W_u(s) = (s + w_u) / (s + w_u / M_u): the uncertain actuator's resonance
lies anywhere in sqrt(k0 (1 -+ k_e/k0) / m0) = 14.8 .. 25.6 Hz, so the controller must not
rely on it (low gain there); f_u = 2 x the upper edge = 51.3 Hz (~ the band's lower edge,
from the actuator model only), M_u = 100.  In our formulation this weight, not the W1/W2
channel, is what makes #3.2 robust: the uncertainty channel's closed-loop norm stays near
||W||_inf ~ 11.7 (the feedback-type representation has |W(j w_a)| ~ 11 at the nominal
actuator resonance even with K = 0), so the unstructured small-gain test (< 1/sqrt(2)) is
not met; with all other weights at 0.1, SB10AD's optimum for it is still ~1.6.  What is
certified instead is the real-parametric robust stability of the design-plant family
(Delta_k, Delta_c real in [-1, 1], Fig. 3.2 with real Delta), by the exact rank-one
zero-exclusion test (lmi.real_parametric_margin): margin 1.16, i.e. k0, c0 within +-58 %.

Synthesis: slycot SB10AD on the time-scaled, state-balanced plant (lmi.scale_plant) with
Dyu = -1/mv designed out (y - Dyu u) and absorbed back.  gamma_opt is the smallest gamma at
which SB10AD's central controller exists (job 4), bisected to 1e-9 (:func:`optimal_gamma`;
SB10AD's own estimate, job 3, jumps for 1e-13 changes of the inputs); the central controller
is then computed at gamma = 1.1 gamma_opt (job 4),
which is well conditioned, and accepted only if the closed loop is stable with its
H-infinity norm <= gamma, recomputed in the original coordinates by a frequency sweep of
the LFT of the plant and controller FRFs (lmi.hinf_norm); otherwise gamma is raised.
Discretisation: ZOH (lmi.zoh; Tustin maps the 1e5 rad/s controller poles near z = -1).

Why not the thesis's Q = 0.32, R = 1.4e4 with w_d alone?  In (2.8) the in-band response is
quasi-static (y/u ~ -s^2/kv) while y has the 1/mv = 1e5 feedthrough; with those weights the
optimum is set above 10 kHz and the controller is ~0 in band.  Without the sensor noise the
optimum cancels w through the 1/mv feedthrough instead of damping the VCO.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import slycot

from vco_cosim.control.base import DiscreteStateSpaceController
from vco_cosim.control.design import register, reject_unknown, take_band, take_float
from vco_cosim.control.h2hinf import OMEGA_SCALE, _poles, design_meta
from vco_cosim.control.lmi import (
    HINF_RTOL,
    GeneralizedPlant,
    StateSpace,
    absorb_dyu,
    certified_stable_poles,
    hinf_norm,
    lft_gains,
    real_parametric_margin,
    scale_plant,
    unscale_controller,
    zoh,
)
from vco_cosim.errors import DesignError, plain
from vco_cosim.vco.model import design_plant
from vco_cosim.vco.params import ActuatorParams, VCOParams

NOMINAL_DEFAULTS: dict[str, float] = {"q_v": 1.0e4, "R": 1.0, "sigma": 3.8, "Q": 0.0}
ROBUST_DEFAULTS: dict[str, float] = {
    "q_v": 1.0e4,
    "R": 1.0,
    "sigma": 3.8,
    "Q": 0.0,
    "M_u": 100.0,
    "uncertainty": 0.5,
}
#: f_u default: this factor times the highest resonance of the uncertain actuator [Hz].
F_U_FACTOR = 2.0
#: gamma requested from SB10AD's central formula, relative to its gamma_opt estimate.
BACKOFF = 1.1
#: Rows of z holding [W1 y_a, W2 y_a] and the column of w_e, when present.
ROBUST_ROWS = [2, 3]
WE_COL = 2


@dataclass(frozen=True)
class HinfDesign:
    """Continuous controller, generalized plant, gamma (estimate, requested), verified norms."""

    K: StateSpace
    plant: GeneralizedPlant
    gamma_opt: float
    gamma: float
    hinf: float
    hinf_freq_hz: float
    poles: np.ndarray
    robust: dict[str, float] | None = None


def default_f_u(actuator: ActuatorParams, uncertainty: float) -> float:
    """F_U_FACTOR x the uncertain actuator's highest resonance sqrt(k0 (1 + u) / m0) [Hz]."""
    return F_U_FACTOR * math.sqrt(actuator.k0 * (1 + uncertainty) / actuator.m0) / (2 * math.pi)


def hinf_plant(
    actuator: ActuatorParams,
    vco: VCOParams,
    weights: dict[str, float],
    uncertainty: float | None = None,
) -> GeneralizedPlant:
    """Inputs [w, n (, w_e)], outputs [q_v xv', R W_u u, (W1 y_a, W2 y_a,) (Q y_a)], y_meas.

    States [x_va (, x_W) (, x_u)].  W(s) (3.5) is realised on the nominal plant's own state
    matrix: from (2.3)-(2.4), ((m0 + mv) s^2 + kv) / W_den(s) = (X0 - Xv) / U, hence
    W2 = k_e (x0 - xv) / u and W1 = c_e (x0' - xv') / u with A_W = A_va, B_W = B_va2, driven
    by y_a (no ill-conditioned companion form of the quartic (3.6)).  W_u(s) = (s + w_u) /
    (s + w_u / M_u) if weights["f_u"] > 0, else 1.
    """
    p = design_plant(actuator, vco)
    sig, q, q_v, r = weights["sigma"], weights["Q"], weights["q_v"], weights["R"]
    f_u, m_u = weights.get("f_u", 0.0), weights.get("M_u", 1.0)
    unc = uncertainty is not None
    nw = 3 if unc else 2
    ya_w = np.zeros((1, nw))  # y_a = Cy x_va + ya_w [w, n, w_e] + Du u (noise-free)
    ya_w[0, 0] = p.Dw
    if unc:
        ya_w[0, WE_COL] = -1.0
    dyw = ya_w.copy()
    dyw[0, 1] = sig
    nx = 4 + (4 if unc else 0) + (1 if f_u > 0 else 0)
    a = np.zeros((nx, nx))
    bw, bu = np.zeros((nx, nw)), np.zeros((nx, 1))
    a[:4, :4], bw[:4, :1], bu[:4] = p.A, p.B1, p.B2
    cy = np.zeros((1, nx))
    cy[0, :4] = p.Cy[0]
    rows: list[tuple[np.ndarray, np.ndarray, float]] = []  # (Cz row, Dzw row, Dzu)
    cv = np.zeros(nx)
    cv[2] = q_v
    rows.append((cv, np.zeros(nw), 0.0))
    cu = np.zeros(nx)
    if f_u > 0:
        wu = 2 * math.pi * f_u
        a[-1, -1] = -wu / m_u
        bu[-1, 0] = 1.0
        cu[-1] = r * (wu - wu / m_u)
    rows.append((cu, np.zeros(nw), r))
    if unc:
        a[4:8, :4] = p.B2 @ p.Cy
        a[4:8, 4:8] = p.A
        bw[4:8] = p.B2 @ ya_w
        bu[4:8] = p.B2 * p.Du
        ke, ce = uncertainty * actuator.k0, uncertainty * actuator.c0
        for c4 in ([0.0, 0.0, -ce, ce], [-ke, ke, 0.0, 0.0]):
            cw = np.zeros(nx)
            cw[4:8] = c4
            rows.append((cw, np.zeros(nw), 0.0))
    if q > 0:
        rows.append((q * cy[0], q * ya_w[0], q * p.Du))
    cz = np.array([c for c, _, _ in rows])
    dzw = np.array([d for _, d, _ in rows])
    dzu = np.array([[u] for _, _, u in rows])
    return GeneralizedPlant(a, bw, bu, cz, dzw, dzu, cy, dyw, np.array([[p.Du]]))


def _sb10ad(gs: GeneralizedPlant, gamma: float, job: int) -> tuple[float, StateSpace]:
    b = np.hstack([gs.Bw, gs.Bu])
    c = np.vstack([gs.Cz, gs.Cy])
    d = np.block([[gs.Dzw, gs.Dzu], [gs.Dyw, gs.Dyu]])
    n, m, nz = gs.A.shape[0], b.shape[1], c.shape[0]
    out = slycot.sb10ad(n, m, nz, 1, 1, gamma, gs.A, b, c, d, job=job)
    return float(out[0]), StateSpace(*(np.atleast_2d(np.asarray(x, float)) for x in out[1:5]))


def hinf_controller(g: GeneralizedPlant) -> tuple[StateSpace, float, float, float, float]:
    """Central controller at gamma >= BACKOFF gamma_opt whose verified norm is <= gamma.

    Returns (K in original units, gamma_opt (:func:`optimal_gamma`), gamma requested,
    verified closed-loop H-infinity norm, its frequency [rad/s]).
    """
    g0 = GeneralizedPlant(**{**g.__dict__, "Dyu": np.zeros((1, 1))})
    gs, sc = scale_plant(g0, OMEGA_SCALE, np.ones(g.Bw.shape[1]), np.ones(g.Cz.shape[0]))
    gopt = optimal_gamma(gs)
    gam, last = BACKOFF * gopt, "no attempt"
    for _ in range(20):
        try:
            _, ks = _sb10ad(gs, gam, 4)
        except Exception as exc:
            last = f"SB10AD at gamma = {gam:.4g}: {exc}"
            gam *= 1.5
            continue
        k = absorb_dyu(unscale_controller(ks, sc), g.Dyu)
        cl = g.closed_loop(k)
        try:
            certified_stable_poles(cl.A, "closed loop on (2.8)")
        except DesignError as exc:
            last = f"gamma = {gam:.4g}: {exc}"
            gam *= 1.5
            continue
        hn, wpk = hinf_norm(cl, gains=lft_gains(g, k))
        if hn <= gam * (1 + HINF_RTOL):
            return k, gopt, gam, hn, wpk
        last = f"gamma = {gam:.4g} requested, {hn:.4g} verified"
        gam *= 1.5
    raise DesignError(f"H-infinity synthesis: no verified controller ({last})")


#: Relative width to which :func:`optimal_gamma` brackets gamma_opt.  The design sits at
#: BACKOFF gamma_opt, whose peak reduction moves by 6e-4 dB per 1e-4 of gamma; 1e-9 makes
#: the bracket's contribution < 1e-7 dB.
GAMMA_RTOL = 1e-9
#: Bracket of the bisection (scaled plant): gamma_opt of the VCO plants is ~25.
GAMMA_BRACKET = (1e-6, 1e6)


def optimal_gamma(gs: GeneralizedPlant) -> float:
    """gamma_opt: the smallest gamma at which SB10AD's central controller exists (job 4) and
    gives a stable loop on the scaled plant, bisected in log gamma.

    SB10AD's own estimate (job 3) is not used: for 1e-13 relative changes of the inputs it
    returned 0.076 or 0.18 instead of 24.68, and the designs that followed moved by up to
    1.2 dB.  Job 4's existence test (its Riccati conditions) is sharper than the loop's norm,
    which equals gamma to ~1e-6 near gamma_opt: to 1e-8 for #3.1, ~1e-5 for #3.2's larger
    plant, i.e. 5e-7 dB and 3e-4 dB on the RCO for 1e-13 input changes (tests/control/
    test_perturbation.py).
    """
    lo, hi = GAMMA_BRACKET
    if not _central_exists(gs, hi):
        raise DesignError(f"H-infinity synthesis failed: no controller attains gamma = {hi:g}")
    while hi / lo - 1.0 > GAMMA_RTOL:
        mid = float(np.sqrt(lo * hi))
        if _central_exists(gs, mid):
            hi = mid
        else:
            lo = mid
    return hi


def _central_exists(gs: GeneralizedPlant, gamma: float) -> bool:
    """SB10AD's central controller at gamma exists and its loop (scaled plant) is stable."""
    try:
        _, ks = _sb10ad(gs, gamma, 4)
    except Exception:  # SB10AD raises on the gamma it cannot reach (several error types)
        return False
    cl = gs.closed_loop(ks)
    return bool(np.all(np.isfinite(cl.A)) and np.max(np.linalg.eigvals(cl.A).real) < 0)


def hinf_design(g: GeneralizedPlant, robust: bool = False) -> HinfDesign:
    """Synthesise and verify: stable closed loop and its H-infinity norm in original units."""
    k, gopt, gam, hn, wpk = hinf_controller(g)
    cl = g.closed_loop(k)
    rob = None
    if robust:
        t_we = lft_gains(g, k, slice(WE_COL, WE_COL + 1), ROBUST_ROWS)
        rob = {"uncertainty_channel_hinf": hinf_norm(cl, gains=t_we)[0]}
        rob.update(real_parametric_margin(g, k, WE_COL, ROBUST_ROWS))
    return HinfDesign(k, g, gopt, gam, hn, wpk / (2 * math.pi), cl.poles, rob)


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
    """Kind "hinf-robust" (Controller#3.2, Fig. 3.2): as "hinf" plus uncertainty (k_e/k0,
    < 1), the effort weight's corner f_u [Hz] (default 1.5 x the uncertain actuator's
    highest resonance) and low-frequency gain M_u (> 1)."""
    p = dict(params)
    w = _weights(p, ROBUST_DEFAULTS)
    unc = take_float(p, "uncertainty", ROBUST_DEFAULTS["uncertainty"])
    if unc >= 1.0:
        raise DesignError(f"parameter 'uncertainty' must be < 1 (k_e < k0), got {plain(unc)}")
    w["f_u"] = take_float(p, "f_u", default_f_u(actuator, unc))
    w["M_u"] = take_float(p, "M_u", ROBUST_DEFAULTS["M_u"])
    if w["M_u"] < 1.0:
        raise DesignError(f"parameter 'M_u' must be >= 1, got {plain(w['M_u'])}")
    take_band(p)
    reject_unknown(p, "hinf-robust")
    d = hinf_design(hinf_plant(actuator, vco, w, unc), robust=True)
    return _block(d, w, sample_time, actuator, vco, "hinf-robust", unc)


def _weights(p: dict[str, Any], defaults: dict[str, float]) -> dict[str, float]:
    w = {k: take_float(p, k, defaults[k]) for k in ("q_v", "R", "sigma")}
    q = p.pop("Q", defaults["Q"])
    if isinstance(q, bool) or not isinstance(q, int | float) or not math.isfinite(q) or q < 0:
        raise DesignError(f"parameter 'Q' must be a finite number >= 0, got {plain(q)}")
    w["Q"] = float(q)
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
        method=(
            "H-infinity output feedback, SB10AD central controller at 1.1 gamma_opt on the "
            "scaled plant, norm verified in original coordinates"
        ),
        weights=w,
        uncertainty=unc,
        gamma_opt_estimate=d.gamma_opt,
        gamma_requested=d.gamma,
        gamma_attained=bool(d.hinf <= d.gamma * (1 + HINF_RTOL)),
        hinf_norm=d.hinf,
        hinf_peak_hz=d.hinf_freq_hz,
        robustness=d.robust,
        closed_loop_poles=_poles(d.poles),
    )
    return DiscreteStateSpaceController(kd.A, kd.B, kd.C, kd.D, ts, meta, kind)

"""Every design kind as another CPU would perturb it: inputs changed at 1e-13 relative.

For each kind, 20 random directions (fixed seeds) perturb the actuator (m0, k0, c0), the VCO
(mv, kv, cv) and every weight of the kind by 1e-13 relative; the design must still succeed
and the peak reduction of its exact sampled-data loop on the RCO (Table 4.1, rig_model) may
move by < 0.01 dB (measured: <= 3e-12 dB for lqr, adaptive-lqr, smc; 3e-7 hinf; 1e-6
h2hinf; 3e-4 hinf-robust, whose gamma_opt SB10AD decides only to ~1e-5).  Nonlinear SMC:
its linear part (the equivalent control (3.44) on the estimator) is the loop; S must agree
to 1e-9 normwise and, entry by entry, to the 100 KAPPA u that the (3.36) problem's
conditioning allows (test_smc.py).

hinf-robust's robustness certificate (hinf.hinf_design(robust=True): the w_e channel norm
and the real-parametric margin, two thirds of its design time) is computed from K after K is
fixed and never feeds back into the loop: the baseline and the first direction run it, the
other 19 directions design the same K without it (test_hinf.py checks the certificate).
"""

from __future__ import annotations

import numpy as np
import pytest
import rig_model as rm
from test_smc import KAPPA_3_36

from vco_cosim.control import hinf, synthesis
from vco_cosim.control.design import design_controller
from vco_cosim.control.hinf import ROBUST_DEFAULTS
from vco_cosim.control.riccati import UNIT_ROUNDOFF
from vco_cosim.control.smc import TABLE_3_4
from vco_cosim.errors import DesignError
from vco_cosim.vco import ActuatorParams, VCOParams

TS = 5e-5
BAND = (100.0, 200.0)
DIRECTIONS = 20
REL = 1e-13
TOL_DB = 0.01

#: Weights of each kind at their defaults (every one is perturbed).
WEIGHTS: dict[str, dict] = {
    "lqr": {"Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4, "noise_ratio": 1e-4},
    "adaptive-lqr": {"Q": [1.0, 1.0, 1.2, 1.0], "R": 1e-4, "noise_ratio": 1e-4},
    "h2hinf": {"W2": 0.5, "W_inf": 1.0, "gamma": 0.97},
    "hinf": {"q_v": 1e4, "R": 1.0, "sigma": 3.8},
    "hinf-robust": {k: ROBUST_DEFAULTS[k] for k in ("q_v", "R", "sigma", "M_u", "uncertainty")},
    "smc": {**{k: TABLE_3_4[k] for k in ("W", "k2", "alpha", "delta")}, "noise_ratio": 1e-2},
}
ACT = {"m0": 0.2031, "k0": 3518.0, "c0": 1.186}
VCO = {"mv": 1e-5, "kv": 7.0e5, "cv": 0.0}


def _flat(weights: dict) -> list[tuple[str, int | None]]:
    return [
        (k, i)
        for k, v in weights.items()
        for i in (range(len(v)) if isinstance(v, list) else [None])
    ]


def perturbed_inputs(kind: str, seed: int) -> tuple[dict, ActuatorParams, VCOParams]:
    """Weights, actuator and VCO of ``kind`` with every input scaled by 1 + 1e-13 d_i."""
    keys = _flat(WEIGHTS[kind])
    d = (
        np.random.default_rng(seed).standard_normal(len(keys) + 6) * REL
        if seed
        else np.zeros(len(keys) + 6)
    )
    params = {k: list(v) if isinstance(v, list) else v for k, v in WEIGHTS[kind].items()}
    for j, (k, i) in enumerate(keys):
        if i is None:
            params[k] = params[k] * (1 + d[j])
        else:
            params[k][i] = params[k][i] * (1 + d[j])
    n = len(keys)
    act = ActuatorParams(**{k: v * (1 + d[n + j]) for j, (k, v) in enumerate(ACT.items())})
    vco = VCOParams(**{k: v * (1 + d[n + 3 + j]) for j, (k, v) in enumerate(VCO.items())})
    return params, act, vco


def linear_loop(kind: str, ctrl) -> tuple:
    """(A, B, C, D) of the loop that decides the peak: the block itself, the adaptive block
    at theta_0, or the SMC's equivalent control on its estimator."""
    if kind == "adaptive-lqr":
        return ctrl.linear_matrices()
    if kind == "smc":
        est = ctrl.estimator
        k = -ctrl._sa.reshape(1, 4)
        return est.Phi + est.G_u @ k, est.G_y, k, np.zeros((1, 1))
    return ctrl.A, ctrl.B, ctrl.C, ctrl.D


def reduction_db(kind: str, ctrl) -> float:
    return rm.peak_reduction_db(rm.rco(), linear_loop(kind, ctrl), TS, BAND)["at_open_peak"]


KINDS = [
    "lqr",
    "adaptive-lqr",
    "smc",
    pytest.param("hinf", marks=pytest.mark.slow),
    pytest.param("hinf-robust", marks=pytest.mark.slow),
    pytest.param("h2hinf", marks=pytest.mark.slow),
]


def perturbed_design(monkeypatch, kind: str, seed: int):
    """The design at direction ``seed`` (must not raise); hinf-robust's certificate only
    for the first direction (K does not depend on it)."""
    params, act, vco = perturbed_inputs(kind, seed)
    if kind != "hinf-robust" or seed == 1:
        return design_controller(kind, params, TS, act, vco)
    full = hinf.hinf_design
    with monkeypatch.context() as m:
        m.setattr(hinf, "hinf_design", lambda g, robust=False: full(g, robust=False))
        ctrl = design_controller(kind, params, TS, act, vco)
    assert ctrl.meta["robustness"] is None  # the certificate was skipped, nothing else
    return ctrl


@pytest.mark.parametrize("kind", KINDS)
def test_design_is_a_function_of_its_inputs(kind, monkeypatch) -> None:
    params, act, vco = perturbed_inputs(kind, 0)
    base = design_controller(kind, params, TS, act, vco)
    ref = reduction_db(kind, base)
    moves = []
    for seed in range(1, DIRECTIONS + 1):
        ctrl = perturbed_design(monkeypatch, kind, seed)
        moves.append(abs(reduction_db(kind, ctrl) - ref))
        if kind == "smc":
            s, s0 = ctrl.surface.S, base.surface.S
            assert np.linalg.norm(s - s0) <= 1e-9 * np.linalg.norm(s0)
            np.testing.assert_allclose(s, s0, rtol=100 * KAPPA_3_36 * UNIT_ROUNDOFF, atol=0.0)
            assert np.linalg.norm(ctrl._sa - base._sa) <= 1e-9 * np.linalg.norm(base._sa)
    assert max(moves) < TOL_DB, f"{kind}: peak reduction moved by up to {max(moves):.3g} dB"


@pytest.mark.slow
def test_h2hinf_centre_does_not_depend_on_the_stage_1_solve(monkeypatch) -> None:
    """The centre is a function of the LMI data and nu* alone: a Clarabel run stopped at
    1e-6 instead of 1e-8 (another solver's accuracy, another start) gives the same loop."""
    ref = reduction_db("h2hinf", design_controller("h2hinf", {}, TS))
    solve = synthesis.cp.Problem.solve

    def loose(self, *args, **kwargs):
        kwargs.update(tol_gap_abs=1e-6, tol_gap_rel=1e-6, tol_feas=1e-6)
        return solve(self, *args, **kwargs)

    monkeypatch.setattr(synthesis.cp.Problem, "solve", loose)
    other = reduction_db("h2hinf", design_controller("h2hinf", {}, TS))
    assert abs(other - ref) < 1e-3


@pytest.mark.slow
def test_h2hinf_with_scs_alone_is_refused_not_wrong(monkeypatch) -> None:
    """SCS stops 'optimal_inaccurate' far from the optimum, at a point violating the LMIs:
    the design says so instead of returning a controller built on it."""
    monkeypatch.setattr(synthesis, "SOLVERS", ("SCS",))
    with pytest.raises(DesignError, match="gamma = 0.97: the LMI is infeasible"):
        design_controller("h2hinf", {}, TS)

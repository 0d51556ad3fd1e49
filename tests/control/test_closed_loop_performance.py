"""End-to-end check without FMUs: the discrete LQR-Manual controller on independent rig models.

Thesis Table 4.4 (LQR-Manual, Q = diag{1, 1, 1.5, 1}, R = 1e-4, fs = 20 kHz):
RCO 146 Hz peak -22.33 dB; Structure#5 156 Hz peak -18.21 dB, 407 Hz peak -3.02 dB.
"""

from __future__ import annotations

import numpy as np
import pytest
import rig_model as rm
import scipy.linalg as sla

from vco_cosim.control import LQR_MANUAL, design_controller
from vco_cosim.control.kalman import kalman_gain
from vco_cosim.control.lqr import closed_loop_design_poles, lqg_compensator, lqr_gain
from vco_cosim.vco import design_plant

TS = 1.0 / 20000.0
CASES = [  # (rig, band around the peak, thesis reduction, tolerance)
    ("rco", (100.0, 200.0), -22.33, 1.5),
    ("structure5", (120.0, 200.0), -18.21, 2.0),
    ("structure5", (350.0, 450.0), -3.02, 0.5),
]


def _matrices(ctrl):
    return ctrl.A, ctrl.B, ctrl.C, ctrl.D


@pytest.fixture(scope="module", params=["tustin", "zoh", "observer"])
def controller(request):
    return design_controller("lqr", dict(LQR_MANUAL, discretization=request.param), TS)


@pytest.mark.parametrize(("rig", "band", "thesis", "tol"), CASES)
def test_peak_reduction_matches_table_4_4(controller, rig, band, thesis, tol) -> None:
    red = rm.peak_reduction_db(getattr(rm, rig)(), _matrices(controller), TS, band)
    assert red["peak_to_peak"] == pytest.approx(thesis, abs=tol)
    assert red["at_open_peak"] == pytest.approx(thesis, abs=tol)


@pytest.mark.parametrize("rig", ["rco", "structure5"])
def test_discrete_closed_loop_is_stable(controller, rig) -> None:
    assert rm.spectral_radius(getattr(rm, rig)(), _matrices(controller), TS) < 1.0


def test_open_loop_peaks_are_the_thesis_ones() -> None:
    got = [
        rm.peak_reduction_db(getattr(rm, r)(), rm.OPEN_LOOP, TS, b)["f_peak"] for r, b, *_ in CASES
    ]
    np.testing.assert_allclose(got, [146.0, 156.0, 407.0], rtol=0.01)
    for r, b, *_ in CASES:
        assert rm.peak_reduction_db(getattr(rm, r)(), rm.OPEN_LOOP, TS, b)["peak_to_peak"] == 0.0


@pytest.mark.parametrize("ratio", [1e-9, 1e-6, 1e-2])
def test_reductions_hold_over_a_wide_range_of_noise_ratios(ratio) -> None:
    """The default Rn/Qn = 1e-4 is not a tuned value: 1e-9 <= Rn/Qn <= 1e-2 reproduces too."""
    ctrl = design_controller("lqr", dict(LQR_MANUAL, noise_ratio=ratio), TS)
    for rig, band, thesis, tol in CASES:
        red = rm.peak_reduction_db(getattr(rm, rig)(), _matrices(ctrl), TS, band)
        assert red["peak_to_peak"] == pytest.approx(thesis, abs=tol), (rig, band)
        assert rm.spectral_radius(getattr(rm, rig)(), _matrices(ctrl), TS) < 1.0


def test_tiny_noise_ratio_loses_discrete_stability() -> None:
    """Lower limit of Rn/Qn: the filter's drift poles (double integration of the measured
    acceleration, |p| ~ 84 (Rn/Qn / 1e-4)^(1/4) rad/s) approach 0 and the sampled loop drifts
    out of the unit circle although the continuous loop stays stable."""
    ctrl = design_controller("lqr", dict(LQR_MANUAL, noise_ratio=1e-12), TS)
    assert rm.spectral_radius(rm.rco(), _matrices(ctrl), TS) > 1.0
    kf = kalman_gain(design_plant(), 1e-12)
    assert np.min(np.abs(kf.poles)) < 1.0


def test_large_noise_ratio_misses_the_rco_target() -> None:
    """Rn/Qn = 1 kg^-2 (sensor trusted less) visibly degrades the RCO reduction."""
    ctrl = design_controller("lqr", dict(LQR_MANUAL, noise_ratio=1.0), TS)
    red = rm.peak_reduction_db(rm.rco(), _matrices(ctrl), TS, (100.0, 200.0))
    assert red["peak_to_peak"] > -22.33 + 1.5


def test_step_runs_the_same_loop_as_the_matrices(controller) -> None:
    """Time-domain loop through Controller.step (the master's contract) equals the
    augmented-matrix loop used for the FRFs."""
    rig = rm.structure5()
    phi, gam = rm.zoh(rig, TS)
    a_cl, b_cl, c_cl = rm.sampled_loop(rig, _matrices(controller), TS)
    w = np.random.default_rng(3).normal(size=400)
    controller.reset()
    x, u_prev, w_prev = np.zeros(phi.shape[0]), 0.0, 0.0
    big = np.zeros(a_cl.shape[0])
    for wk in w:
        a_meas = rig.C[0] @ x + rig.D[0, 0] * u_prev + rig.D[0, 1] * w_prev
        assert a_meas == pytest.approx((c_cl @ big)[0], rel=1e-9, abs=1e-12)
        u = controller.step(float(a_meas))
        x = phi @ x + gam[:, 0] * u + gam[:, 1] * wk
        big = a_cl @ big + b_cl[:, 0] * wk
        u_prev, w_prev = u, wk


def test_tustin_compensator_follows_the_continuous_one_in_band() -> None:
    plant = design_plant()
    comp = lqg_compensator(
        plant, lqr_gain(plant, np.array(LQR_MANUAL["Q"]), 1e-4).K, kalman_gain(plant).L
    )
    ctrl = design_controller("lqr", dict(LQR_MANUAL), TS)
    f = np.geomspace(50.0, 1000.0, 40)
    kd = ctrl.frequency_response(f)
    kc = [
        (comp.C @ np.linalg.solve(2j * np.pi * fi * np.eye(4) - comp.A, comp.B))[0, 0] for fi in f
    ]
    np.testing.assert_allclose(np.abs(kd), np.abs(kc), rtol=0.02)


def test_separation_in_the_design_loop() -> None:
    """Continuous design closed loop (2.8) + compensator: poles = LQR poles U filter poles."""
    plant = design_plant()
    lqr = lqr_gain(plant, np.array(LQR_MANUAL["Q"]), 1e-4)
    kf = kalman_gain(plant)
    got = np.sort_complex(closed_loop_design_poles(plant, lqr.K, kf.L))
    expected = np.sort_complex(np.concatenate([lqr.poles, kf.poles]))
    np.testing.assert_allclose(got, expected, rtol=1e-5)


@pytest.mark.parametrize(
    ("q", "r", "thesis"),
    [([1.0, 1.0, 1.0, 1.0], 1.0, 2.0176), ([3.0521, 4.0298, 13.8072, 4.1332], 0.0019, 0.8462)],
    ids=["J_0", "J_Cstop"],
)
def test_loss_on_the_rco_matches_table_4_3(q, r, thesis) -> None:
    """(4.18) on the RCO with unit-variance white noise at 20 kHz. The thesis values are means
    of 16 noisy 2.56 s runs (and J_Cstop is for the mean of 16 tuned weights): 5 %."""
    ctrl = design_controller("lqr", {"Q": q, "R": r}, TS)
    assert rm.loss_j(rm.rco(), _matrices(ctrl), TS) == pytest.approx(thesis, rel=0.05)


def test_lqr_manual_loss_is_close_to_lqr_spsa() -> None:
    """Step 1 of 4.7.1: LQR-Manual was set to perform on the RCO about as LQR-SPSA does."""
    manual = rm.loss_j(rm.rco(), _matrices(design_controller("lqr", dict(LQR_MANUAL), TS)), TS)
    spsa = design_controller("lqr", {"Q": [3.0521, 4.0298, 13.8072, 4.1332], "R": 0.0019}, TS)
    assert manual == pytest.approx(rm.loss_j(rm.rco(), _matrices(spsa), TS), rel=0.1)


def test_filter_designed_on_the_sampled_vco_model_does_nothing() -> None:
    """Pitfall: at 20 kHz the ~42 kHz VCO mode aliases; a discrete Kalman predictor designed
    on the ZOH model of (2.8) gets a gain ~1e-7 and the loop is practically open."""
    plant = design_plant()
    vrig = rm.Rig(
        plant.A, np.hstack([plant.B2, plant.B1]), plant.Cy, np.array([[plant.Du, plant.Dw]])
    )
    phi, gam = rm.zoh(vrig, TS)
    g_w = gam[:, 1:]
    s_cross, r_tot = g_w * plant.Dw, plant.Dw**2 + 1e-4
    p = sla.solve_discrete_are(phi.T, plant.Cy.T, g_w @ g_w.T, np.array([[r_tot]]), s=s_cross)
    gain = (phi @ p @ plant.Cy.T + s_cross) / ((plant.Cy @ p @ plant.Cy.T)[0, 0] + r_tot)
    k = lqr_gain(plant, np.array(LQR_MANUAL["Q"]), 1e-4).K
    naive = (phi + gam[:, :1] @ k - gain @ (plant.Cy + plant.Du * k), gain, k, np.zeros((1, 1)))
    red = rm.peak_reduction_db(rm.rco(), naive, TS, (100.0, 200.0))
    assert abs(red["peak_to_peak"]) < 0.1
    assert np.max(np.abs(gain)) < 1e-6


def test_rig_model_sanity() -> None:
    """Independent checks of the rig helper: Structure#5 modes without the actuator follow
    the 2-DOF closed form, and the sampled open-loop FRF is the continuous one below 1 kHz."""
    k, m = 5.0e6, 2.0
    expected = np.sqrt(k / m * (3 + np.array([-1, 1]) * np.sqrt(5)) / 2) / (2 * np.pi)
    np.testing.assert_allclose(expected, [155.6, 407.4], rtol=1e-3)
    rig = rm.rco()
    f = np.array([50.0, 145.5, 300.0, 1000.0])
    h_d = rm.frf(rm.sampled_loop(rig, rm.OPEN_LOOP, TS), f, TS)
    s = 2j * np.pi * f
    h_c = [
        (rig.C @ np.linalg.solve(si * np.eye(4) - rig.A, rig.B[:, 1:]))[0, 0] + rig.D[0, 1]
        for si in s
    ]
    np.testing.assert_allclose(np.abs(h_d), np.abs(h_c), rtol=0.02)


def test_cancelling_the_vco_feedthrough_with_the_previous_force_is_unstable() -> None:
    """Why the compensator cancels Du u with the force it outputs (lqr.py): an observer that
    subtracts Du u_{k-1} (the physical one-sample delay) while driving B2 with u_k has an
    inner loop of gain ~K3 Ts / mv per sample, and the sampled loop diverges."""
    plant = design_plant()
    k = lqr_gain(plant, np.array(LQR_MANUAL["Q"]), 1e-4).K
    gain = kalman_gain(plant).L
    phi, gam = rm.zoh(rm.Rig(plant.A - gain @ plant.Cy, np.hstack([plant.B2, gain]), k, k), TS)
    g_u, g_y = gam[:, :1], gam[:, 1:]
    # state [x_hat, u_{k-1}]: x_hat+ = Phi x_hat + G_u u_k + G_y (y_k - Du u_{k-1}), u_k = K x_hat
    a = np.block([[phi + g_u @ k, -g_y * plant.Du], [k, np.zeros((1, 1))]])
    ctrl = (a, np.vstack([g_y, [[0.0]]]), np.hstack([k, [[0.0]]]), np.zeros((1, 1)))
    assert rm.spectral_radius(rm.rco(), ctrl, TS) > 10.0


def test_the_sampled_vco_model_is_no_test_plant(controller) -> None:
    """Closing the discrete controller around the ZOH-sampled design model (with the
    one-sample structure) is unstable: its 1/mv feedthrough and 42 kHz mode are fictions
    that no physical rig has. Validation therefore uses physical rig models only."""
    p = design_plant()
    vco_rig = rm.Rig(p.A, np.hstack([p.B2, p.B1]), p.Cy, np.array([[p.Du, p.Dw]]))
    assert rm.spectral_radius(vco_rig, _matrices(controller), TS) > 1.0

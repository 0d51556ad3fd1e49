"""VCO-based SMC (3.20)-(3.56): surface, reachability (3.49), block contract, rig run."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rig_model as rm
import scipy.linalg as sla
import scipy.signal as ss
from surface_ref import surface_reference
from test_hinf import TS, sdof_rig

from vco_cosim.control.riccati import BACKWARD_TOL, UNIT_ROUNDOFF
from vco_cosim.control.smc import (
    SMC_NOISE_RATIO,
    TABLE_3_4,
    SMCController,
    design_smc,
    reduced_problem,
)
from vco_cosim.errors import DesignError
from vco_cosim.vco import ActuatorParams, VCOParams, design_plant

ACT, VCO = ActuatorParams(), VCOParams()


@pytest.fixture(scope="module")
def smc() -> SMCController:
    return design_smc({}, TS, ACT, VCO)


def test_surface_from_transformed_system(smc) -> None:
    """S = [A12' P + Q12', Q22] T with P solving (3.36), rebuilt here step by step."""
    p = design_plant(ACT, VCO)
    t = np.eye(4)
    t[:3, 3] = -p.B2[:3, 0] / p.B2[3, 0]
    az = t @ p.A @ np.linalg.inv(t)
    assert np.allclose((t @ p.B2)[:3], 0.0)  # (3.24): input only in z2
    qz = t.T @ np.diag(TABLE_3_4["W"]) @ t
    a12, q12, q22 = az[:3, 3:], qz[:3, 3:], qz[3, 3]
    sz = np.hstack([a12.T @ smc.surface.P + q12.T, [[q22]]])
    assert np.allclose(sz @ t, smc.surface.S, rtol=1e-12, atol=0.0)
    ah = az[:3, :3] - a12 @ q12.T / q22
    acl = ah - a12 @ a12.T @ smc.surface.P / q22
    assert np.all(np.linalg.eigvals(acl).real < 0)  # sliding dynamics (3.33), (3.35)


#: Unstructured condition number of (3.36) with Table 3.4 in the solver's coordinates
#: (slowest sliding pole 2.5e-5 rad/s against the 3.7e5 rad/s pair): entries of P may carry
#: up to ~KAPPA u of relative error from rounding alone.
KAPPA_3_36 = 1e10


def test_surface_matches_60_digit_reference(smc) -> None:
    """S of (3.37) against Newton-Kleinman in 60 digits on T A T^-1, T' W T formed in decimals.

    Normwise S is set by its well-determined entries (S3 = Q22 + mu S_z1[2], S2): measured
    3e-13, bound 1e3 u x ||S||-scale terms -> 1e-9.  S0 = -S1 (the x0 - xv coefficient) carry
    the conditioning of P: measured 1e-8, bound 100 KAPPA u = 1e-4.
    """
    plant = design_plant(ACT, VCO)
    red = reduced_problem(plant, TABLE_3_4["W"])
    k_start = (red.A12.T @ smc.surface.P / red.Q22)[0]
    ref = np.array(surface_reference(ACT, VCO, TABLE_3_4["W"], k_start))
    s = smc.surface.S[0]
    assert np.linalg.norm(s - ref) <= 1e-9 * np.linalg.norm(ref)
    np.testing.assert_allclose(s, ref, rtol=100 * KAPPA_3_36 * UNIT_ROUNDOFF, atol=0.0)


def test_surface_backward_error_and_sliding_poles(smc) -> None:
    """The solve is accepted by its backward error; the sliding motion of the S the law uses
    is the 60 kHz pair (damping 0.5 s^-1) and the slow x0 pole -2.46e-5 s^-1, all stable."""
    assert smc.surface.backward_error < BACKWARD_TOL
    assert smc.meta["surface_backward_error_3_36"] == smc.surface.backward_error
    poles = np.sort_complex(smc.surface.sliding_poles)
    assert np.all(poles.real < 0)
    fast, slow = poles[np.abs(poles.imag) > 0], poles[poles.imag == 0]
    np.testing.assert_allclose(np.abs(fast.imag), 3.7417e5, rtol=1e-4)
    np.testing.assert_allclose(fast.real, -0.5, rtol=1e-6)
    np.testing.assert_allclose(slow, -2.4618e-5, rtol=1e-4)


def test_reduced_blocks_are_the_similarity_without_its_rounding() -> None:
    """The closed-form blocks of (3.27)-(3.34) equal T A T^-1, T' W T up to the rounding that
    forming them numerically leaves (|entries| ~1e11: absolute 1e-4 here) -- where the
    exact value is 0 the closed form is 0."""
    plant = design_plant(ACT, VCO)
    t = np.eye(4)
    t[:3, 3] = -plant.B2[:3, 0] / plant.B2[3, 0]
    az = t @ plant.A @ np.linalg.inv(t)
    red = reduced_problem(plant, [1.0, 1.0, 1.0, 1e-10])
    scale = np.abs(plant.A).max() * np.abs(t).max() ** 2
    np.testing.assert_allclose(red.A11, az[:3, :3], rtol=0, atol=1e3 * UNIT_ROUNDOFF * scale)
    np.testing.assert_allclose(red.A12, az[:3, 3:], rtol=0, atol=1e3 * UNIT_ROUNDOFF * scale)
    assert red.A11[2, 1] == 0.0 and red.A11_hat[2, 2] == 0.0  # k0 cancels; cv = 0
    assert red.Q11_hat[2, 2] == pytest.approx(1e-10 / red.Q22, rel=1e-15)


def test_condition_3_49_evaluated(smc) -> None:
    s = smc.surface.S
    ke, ce = 0.5 * ACT.k0, 0.5 * ACT.c0
    lhs = np.linalg.norm(s, 2) * (
        math.sqrt(2 * (1 / VCO.mv**2 + 1 / ACT.m0**2) * (ke**2 + ce**2)) + VCO.kv / VCO.mv
    )
    assert smc.meta["condition_3_49"]["lhs"] == pytest.approx(lhs, rel=1e-12)
    assert lhs == pytest.approx(0.5795, rel=1e-3)  # ||S|| 8.25e-12 x (2.49e8 + 7.0e10)
    assert lhs < TABLE_3_4["k2"]


def test_gain_violating_3_49_raises(smc) -> None:
    low = 0.5 * smc.meta["condition_3_49"]["lhs"]
    with pytest.raises(DesignError, match="k2"):
        design_smc({"k2": low}, TS, ACT, VCO)


@pytest.mark.parametrize(("key", "value"), [("alpha", 1.5), ("delta", 0.0), ("W", [1, 1, 1])])
def test_bad_parameters_raise(key, value) -> None:
    with pytest.raises(DesignError, match=key):
        design_smc({key: value}, TS, ACT, VCO)


def test_to_dict_and_law(smc) -> None:
    d = smc.to_dict()
    assert d["kind"] == "smc" and d["sample_time"] == TS
    assert np.allclose(d["S"], smc.surface.S)
    assert d["law"] == {"k2": 10.0, "alpha": 0.012, "delta": 5e-5}
    x = np.array([1e-6, -2e-6, 3e-4, 1e-3])
    s, b2 = smc.surface.S[0], design_plant(ACT, VCO).B2[:, 0]
    sb, sigma = float(s @ b2), float(s @ x)
    expect = -float(s @ design_plant(ACT, VCO).A @ x) / sb - 10.0 / sb * abs(
        sigma
    ) ** 0.012 * np.linalg.norm(x) * math.tanh(sigma / 5e-5)
    assert smc.control(x) == pytest.approx(expect, rel=1e-12)


def _simulate(ctrl, rig, n: int = 6000, seed: int = 1) -> np.ndarray:
    """Sampled rig loop (one-sample structure) with held white-noise disturbance."""
    phi, gam = rm.zoh(rig, TS)
    d = np.random.default_rng(seed).standard_normal(n)
    x, u_prev, d_prev, ys = np.zeros(rig.A.shape[0]), 0.0, 0.0, np.empty(n)
    if ctrl is not None:
        ctrl.reset()
    for k in range(n):
        y = float(rig.C[0] @ x + rig.D[0, 0] * u_prev + rig.D[0, 1] * d_prev)
        u = ctrl.step(y) if ctrl is not None else 0.0
        x = phi @ x + gam[:, 0] * u + gam[:, 1] * d[k]
        u_prev, d_prev, ys[k] = u, d[k], y
    return ys


def tv2dof_rig(m1: float, m2: float, erk: float = 0.0, erc: float = 0.0) -> rm.Rig:
    """Table 3.5 2-DOF frozen at masses m1, m2: ground-k2-m2-k1-m1, actuator on m1
    (k0 (1 + erk), c0 (1 + erc)), disturbance on m2. States [x1, x2, x0, v1, v2, v0]."""
    k, c = 1.0e6, 19.0
    k0, c0 = rm.K0 * (1 + erk), rm.C0 * (1 + erc)
    kmat = np.array([[k + k0, -k, -k0], [-k, 2 * k, 0.0], [-k0, 0.0, k0]])
    cmat = np.array([[c + c0, -c, -c0], [-c, 2 * c, 0.0], [-c0, 0.0, c0]])
    minv = np.diag(1.0 / np.array([m1, m2, rm.M0]))
    force = np.array([[-1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    a = np.block([[np.zeros((3, 3)), np.eye(3)], [-minv @ kmat, -minv @ cmat]])
    b = np.vstack([np.zeros((3, 2)), minv @ force])
    return rm.Rig(a, b, a[3:4].copy(), b[3:4].copy())


CORNERS = [(0.0, 0.0), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5)]


def _rms(y) -> float:
    return float(np.sqrt(np.mean(np.asarray(y) ** 2)))


def test_fast_step_equals_numpy_reference(smc) -> None:
    """The float path of step() is the NumPy law (3.55)-(3.56) + estimator, sample by
    sample, in a closed loop on the 2-DOF rig at ErK = 50 %, ErC = -50 %."""
    rig = tv2dof_rig(3.6, 3.6, 0.5, -0.5)
    phi, gam = rm.zoh(rig, TS)
    d = np.random.default_rng(3).standard_normal(20000)
    x, u_prev, d_prev = np.zeros(6), 0.0, 0.0
    smc.reset()
    for k in range(20000):
        y = float(rig.C[0] @ x + rig.D[0, 0] * u_prev + rig.D[0, 1] * d_prev)
        x_ref = smc.estimator.estimate
        assert np.linalg.norm(smc.estimate - x_ref) <= 1e-11 * np.linalg.norm(x_ref)
        scale = float(np.abs(smc._sa) @ np.abs(x_ref))  # size of the terms summed in u_l
        u_ref = smc.reference_step(y)
        u = smc.step(y)
        assert abs(u - u_ref) <= 1e-11 * scale
        x = phi @ x + gam[:, 0] * u + gam[:, 1] * d[k]
        u_prev, d_prev = u, d[k]


@pytest.mark.parametrize(("erk", "erc"), CORNERS)
def test_sdof_rig_stable_and_peak_reduced(smc, erk, erc) -> None:
    """SDOF of Table 3.1, 1.5 s: the 145 Hz peak of the acceleration PSD drops by > 20 dB
    (about -26 dB at every corner), the band's highest peak by > 12 dB, no growth."""
    rig = sdof_rig(erk, erc)
    closed, open_ = _simulate(smc, rig, 30000)[4000:], _simulate(None, rig, 30000)[4000:]
    assert np.all(np.isfinite(closed))
    f, p_c = ss.welch(closed, 1.0 / TS, nperseg=4000)
    _, p_o = ss.welch(open_, 1.0 / TS, nperseg=4000)
    band = (f > 50.0) & (f < 400.0)
    i = int(np.argmax(np.where(band, p_o, 0.0)))
    assert 140.0 < f[i] < 150.0
    assert 10 * np.log10(p_c[i] / p_o[i]) < -20.0
    assert 10 * np.log10(p_c[band].max() / p_o[i]) < -12.0
    assert _rms(closed[13000:]) < 1.2 * _rms(closed[:13000])


@pytest.mark.parametrize(("erk", "erc"), CORNERS)
@pytest.mark.parametrize(("m1", "m2"), [(2.88, 4.32), (4.32, 2.88)])
def test_tv2dof_frozen_bounded_and_quieter(smc, erk, erc, m1, m2) -> None:
    """Table 3.5 at the mass extremes, 1.5 s: the SMC attenuates at every corner and does
    not grow (the ratio-1e-4 estimator grew to a 23 Hz limit cycle at ErK = +50 %)."""
    rig = tv2dof_rig(m1, m2, erk, erc)
    closed, open_ = _simulate(smc, rig, 30000), _simulate(None, rig, 30000)
    assert np.all(np.isfinite(closed))
    assert _rms(closed[10000:]) < 0.6 * _rms(open_[10000:])
    assert _rms(closed[20000:]) < 1.2 * _rms(closed[10000:20000])


def _linear_part_radius(ctrl, rig) -> tuple[float, float]:
    """Sampled loop with the equivalent control (3.44) alone: spectral radius, frequency."""
    est = ctrl.estimator
    k = -ctrl._sa.reshape(1, 4)
    lin = (est.Phi + est.G_u @ k, est.G_y, k, np.zeros((1, 1)))
    ev = np.linalg.eigvals(rm.sampled_loop(rig, lin, TS)[0])
    i = int(np.argmax(np.abs(ev)))
    return float(np.abs(ev[i])), float(abs(np.angle(ev[i])) / TS / (2 * np.pi))


def test_linear_part_and_the_estimator_noise_ratio(smc) -> None:
    """The cause of the old failure: with the LQR's Rn/Qn = 1e-4 (drift poles at 13 Hz) the
    equivalent control makes the actuator mode unstable at ErK = +50 %; with 1e-2 what is
    left of u_l alone is a slow drift (held by the reaching term)."""
    old = design_smc({"noise_ratio": 1e-4}, TS, ACT, VCO)
    rho, f = _linear_part_radius(old, tv2dof_rig(3.6, 3.6, 0.5, -0.5))
    assert rho > 1.0004 and 20.0 < f < 27.0
    for erk, erc in CORNERS:
        for m1, m2 in [(3.6, 3.6), (2.88, 4.32), (4.32, 2.88)]:
            rho, _ = _linear_part_radius(smc, tv2dof_rig(m1, m2, erk, erc))
            assert rho < 1.0 + 3.5e-4


def test_reset_reproduces(smc) -> None:
    a, b = _simulate(smc, sdof_rig(), 500), _simulate(smc, sdof_rig(), 500)
    assert np.array_equal(a, b)


def test_estimator_is_cs_discrete_kalman(smc) -> None:
    from vco_cosim.control.kalman import kalman_gain

    p = design_plant(ACT, VCO)
    kf = kalman_gain(p, SMC_NOISE_RATIO)
    assert smc.meta["noise_ratio"] == SMC_NOISE_RATIO
    blk = np.zeros((6, 6))
    blk[:4, :4] = p.A - kf.L @ p.Cy
    blk[:4, 4:5] = kf.L
    assert np.allclose(smc.estimator.G_y, sla.expm(blk * TS)[:4, 4:5], rtol=1e-9, atol=0.0)

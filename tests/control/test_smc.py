"""VCO-based SMC (3.20)-(3.56): surface, reachability (3.49), block contract, rig run."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rig_model as rm
import scipy.linalg as sla
from test_hinf import TS, sdof_rig

from vco_cosim.control.smc import TABLE_3_4, SMCController, design_smc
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


def test_condition_3_49_evaluated(smc) -> None:
    s = smc.surface.S
    ke, ce = 0.5 * ACT.k0, 0.5 * ACT.c0
    lhs = np.linalg.norm(s, 2) * (
        math.sqrt(2 * (1 / VCO.mv**2 + 1 / ACT.m0**2) * (ke**2 + ce**2)) + VCO.kv / VCO.mv
    )
    assert smc.meta["condition_3_49"]["lhs"] == pytest.approx(lhs, rel=1e-12)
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


def _simulate(ctrl, erk: float, erc: float, n: int = 6000) -> np.ndarray:
    """Sampled rig loop (one-sample structure) with held white-noise disturbance."""
    rig = sdof_rig(erk, erc)
    phi, gam = rm.zoh(rig, TS)
    d = np.random.default_rng(1).standard_normal(n)
    x, u_prev, d_prev, ys = np.zeros(4), 0.0, 0.0, np.empty(n)
    if ctrl is not None:
        ctrl.reset()
    for k in range(n):
        y = float(rig.C[0] @ x + rig.D[0, 0] * u_prev + rig.D[0, 1] * d_prev)
        u = ctrl.step(y) if ctrl is not None else 0.0
        x = phi @ x + gam[:, 0] * u + gam[:, 1] * d[k]
        u_prev, d_prev, ys[k] = u, d[k], y
    return ys


@pytest.mark.parametrize(("erk", "erc"), [(0.0, 0.0), (0.5, -0.5), (-0.5, -0.5)])
def test_rig_run_bounded_and_quieter(smc, erk, erc) -> None:
    rms = lambda y: float(np.sqrt(np.mean(y[2000:] ** 2)))  # noqa: E731
    closed = _simulate(smc, erk, erc)
    assert np.all(np.isfinite(closed))
    assert rms(closed) < rms(_simulate(None, erk, erc))


def test_reset_reproduces(smc) -> None:
    a, b = _simulate(smc, 0.0, 0.0, 500), _simulate(smc, 0.0, 0.0, 500)
    assert np.array_equal(a, b)


def test_estimator_is_cs_discrete_kalman(smc) -> None:
    from vco_cosim.control.kalman import kalman_gain

    p = design_plant(ACT, VCO)
    kf = kalman_gain(p)
    blk = np.zeros((6, 6))
    blk[:4, :4] = p.A - kf.L @ p.Cy
    blk[:4, 4:5] = kf.L
    assert np.allclose(smc.estimator.G_y, sla.expm(blk * TS)[:4, 4:5])

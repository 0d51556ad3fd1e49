"""Discrete Kalman estimator (exact ZOH in the held force) and its fixed-gain LQR block."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rig_model as rm

from vco_cosim.control import LQR_MANUAL, design_controller
from vco_cosim.control.estimator import DiscreteKalmanEstimator
from vco_cosim.control.kalman import kalman_gain
from vco_cosim.control.lqr import lqr_gain
from vco_cosim.errors import SimulationError
from vco_cosim.vco import design_plant

TS = 5e-5


def _estimator() -> tuple[DiscreteKalmanEstimator, np.ndarray]:
    plant = design_plant()
    k = lqr_gain(plant, np.array(LQR_MANUAL["Q"]), LQR_MANUAL["R"]).K
    return DiscreteKalmanEstimator(plant, kalman_gain(plant).L, TS), k


def test_fixed_gain_block_is_the_estimator_loop() -> None:
    est, k = _estimator()
    block = est.with_state_feedback(k)
    ys = np.random.default_rng(4).normal(size=300)
    for y in ys:
        u = float(k[0] @ est.estimate)
        assert block.step(float(y)) == pytest.approx(u, rel=1e-12, abs=1e-18)
        est.update(float(y), u)


def test_observer_design_is_that_block() -> None:
    est, k = _estimator()
    ctrl = design_controller("lqr", dict(LQR_MANUAL, discretization="observer"), TS)
    block = est.with_state_feedback(k)
    np.testing.assert_allclose(ctrl.A, block.A, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ctrl.B, block.B, rtol=1e-9, atol=1e-18)
    assert ctrl.D[0, 0] == 0.0


@pytest.mark.parametrize("rig", ["rco", "structure5"])
def test_estimate_follows_the_real_damping_point(rig: str) -> None:
    """(2.6) seen through the filter: in the band the estimated VCO displacement and velocity
    are the host's x1, v1 and the estimated proof-mass velocity is v0 (Fig. 2.16). Near the
    lower band edge the filter's ~13 Hz drift poles add phase lead, so phase is checked
    from 146 Hz on (one-sample prediction: ~7 deg lag at 407 Hz)."""
    ctrl = design_controller("lqr", dict(LQR_MANUAL, discretization="observer"), TS)
    model = getattr(rm, rig)()
    a, b, _ = rm.sampled_loop(model, (ctrl.A, ctrl.B, ctrl.C, ctrl.D), TS)
    n = model.A.shape[0]
    real = [0, n // 2, n - 1]  # x1, v1, v0 of the rig
    est = [n + 2, n + 4, n + 5]  # x_hat_v, dx_hat_v, dx_hat_0 (controller state = x_hat)
    for f in (60.0, 146.0, 156.0, 407.0):
        z = np.exp(2j * np.pi * f * TS)
        x = np.linalg.solve(z * np.eye(a.shape[0]) - a, b)[:, 0]
        ratio = x[est] / x[real]
        np.testing.assert_allclose(np.abs(ratio), 1.0, atol=0.05)
        if f > 100.0:
            assert np.max(np.abs(np.angle(ratio, deg=True))) < 10.0


def test_bad_inputs() -> None:
    est, _ = _estimator()
    with pytest.raises(SimulationError, match="not finite"):
        est.update(math.nan, 0.0)
    est.update(1.0, 0.0)
    est.reset()
    assert not est.estimate.any()

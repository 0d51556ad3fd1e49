"""The tuning's loss kernel gives what simulate_linear gives (issue 12 item 4)."""

from __future__ import annotations

import numpy as np
import pytest

from vco_cosim.control.design import design_controller
from vco_cosim.cosim.config import RigConfig
from vco_cosim.tuning import fast_loss
from vco_cosim.tuning.linear_rig import LinearRig, simulate_linear

LQR_MANUAL = design_controller("lqr", {"Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4}, 5e-5)
#: the kernel adds the same products in the same order as dss.c; a compiler that fuses
#: multiply-adds differently may change the last bits of a sum, no more
ULPS = 1e-12


def linear_rig(
    noise_std: float = 0.0, bound: float | None = None, preset: str = "rco"
) -> LinearRig:
    sim = {"step": 5e-5, "duration": 0.2, "seed": 7}
    if bound is not None:
        sim["divergence_bound"] = bound
    return LinearRig.from_config(
        RigConfig.from_dict(
            {
                "simulation": sim,
                "structure": {"preset": preset},
                "actuator": {"preset": "proof-mass"},
                "disturbance": {"kind": "white-noise", "variance": 1.0, "interpolation": "hold"},
                "sensor": {"noise_std": noise_std},
            }
        )
    )


@pytest.mark.parametrize("noise_std", [0.0, 0.3])
def test_the_loss_rows_are_simulate_linears(noise_std) -> None:
    lin = linear_rig(noise_std)
    y = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=3)
    ref = simulate_linear(lin, LQR_MANUAL, 0.2, seed=3)
    for i, column in enumerate(("acceleration_true", "acceleration", "control")):
        scale = np.max(np.abs(ref[column]))
        assert np.max(np.abs(y[:, i] - ref[column])) <= ULPS * scale, column


def test_other_loop_sizes_take_the_general_loop_with_the_same_rows() -> None:
    """Structure#5 closes a loop of another size than the RCO's 10 states (the kernel's
    constant-size copy): the general copy gives simulate_linear's rows too."""
    lin = linear_rig(preset="structure5")
    assert lin.model.close(LQR_MANUAL)[0].shape[0] != 10
    y = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=5)
    ref = simulate_linear(lin, LQR_MANUAL, 0.2, seed=5)
    for i, column in enumerate(("acceleration_true", "acceleration", "control")):
        scale = np.max(np.abs(ref[column]))
        assert np.max(np.abs(y[:, i] - ref[column])) <= ULPS * scale, column


def test_the_signals_of_a_seed_are_drawn_once_and_a_new_seed_draws_anew(monkeypatch) -> None:
    lin = linear_rig()
    draws = []
    real = LinearRig.signals
    monkeypatch.setattr(LinearRig, "signals", lambda self, *a: draws.append(a) or real(self, *a))
    first = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=21)
    again = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=21)
    other = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=22)
    assert draws == [(4000, 21), (4000, 22)]
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


def test_a_diverging_loop_leaves_nan_after_the_stop() -> None:
    """A bound below the response trips the divergence check: both stop at the same step."""
    lin = linear_rig(bound=1e-3)
    y = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=3)
    ref = simulate_linear(lin, LQR_MANUAL, 0.2, seed=3)
    assert np.isnan(y[:, 1]).any()
    np.testing.assert_array_equal(np.isnan(y[:, 1]), np.isnan(ref["acceleration"]))

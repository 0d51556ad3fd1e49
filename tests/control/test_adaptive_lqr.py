"""VCO-LQR-A's run-length rule: one NLSPSA iteration (5.5)-(5.8) takes 2 m samples.

A run shorter than that never changes the gain; before the rule, adaptive-lqr with m
longer than the run ran silently with θ = θ_0 throughout.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vco_cosim.control.adaptive_lqr import (
    run_length_problem,
    samples_per_iteration,
    sequential_sums,
)
from vco_cosim.control.design import design_controller
from vco_cosim.errors import DesignError

TS = 5e-5


@pytest.mark.parametrize("m", [1, 7, 50])
def test_the_rule_is_where_the_block_first_adapts(m: int) -> None:
    """With 2 m - 1 samples the block has no iteration, with 2 m it has one."""
    y = np.random.default_rng(m).standard_normal(samples_per_iteration(m))
    for n, iterations in ((y.size - 1, 0), (y.size, 1)):
        ctrl = design_controller("adaptive-lqr", {"m": m, "a": 0.05}, TS)
        for v in y[:n]:
            ctrl.step(float(v))
        assert len(ctrl.history) == iterations
        assert bool(run_length_problem(m, n)) == (iterations == 0)


def test_message_names_m_the_need_and_the_run() -> None:
    text = run_length_problem(1000, 400, "duration 0.02 s")
    for needle in ("m = 1000", "2 m = 2000 samples", "the run has 400", "duration 0.02 s"):
        assert needle in text
    assert "at most 200" in text
    assert run_length_problem(1000, 2000) == ""


def test_require_samples_refuses_a_run_too_short_to_adapt() -> None:
    ctrl = design_controller("adaptive-lqr", {"m": 1000}, TS)
    ctrl.require_samples(2000)
    with pytest.raises(DesignError, match="the run has 1999"):
        ctrl.require_samples(1999)


def test_sequential_sums_add_in_sample_order():
    """The window sums of AdaptiveLQRController.replay: Σ y² from 0.0 in sample order,
    the C kernel's order (float sums depend on it)."""
    y = np.random.default_rng(4).standard_normal(2 * 7 + 3) * np.logspace(0, 8, 17)
    got = sequential_sums(y, 7)
    assert got.shape == (2,)
    for w in range(2):
        acc = 0.0
        for v in y[7 * w : 7 * (w + 1)]:
            acc += float(v) * float(v)
        assert got[w] == acc
        assert math.isclose(got[w], math.fsum(y[7 * w : 7 * (w + 1)] ** 2), rel_tol=1e-14)

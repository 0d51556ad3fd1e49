"""SPSA (4.1)-(4.2), NLSPSA (5.5)-(5.6) and FDSA (4.9)-(4.10): update rules and mechanics."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pandas as pd
import pytest

from vco_cosim.errors import ConfigError, SimulationError
from vco_cosim.tuning.gains import TABLE_4_2, TABLE_5_1, StandardAGain, StandardCGain
from vco_cosim.tuning.spsa import FDSA, NLSPSA, SPSA, executor_evaluator, saturate
from vco_cosim.tuning.testfunctions import NoisyLoss

G = np.array([1.0, -2.0, 0.5, 3.0])


def linear(theta: np.ndarray, seed: int) -> float:
    return float(G @ theta)


class Counting:
    """Counts the loss evaluations."""

    def __init__(self, inner) -> None:
        self.inner, self.calls = inner, 0

    def __call__(self, theta: np.ndarray, seed: int) -> float:
        self.calls += 1
        return self.inner(theta, seed)


def test_spsa_gradient_and_update_follow_4_1_4_2() -> None:
    opt = SPSA(linear, np.zeros(4), *TABLE_4_2.gains(), seed=1)
    hist = opt.run(20)
    for r in hist.records:
        assert set(np.unique(r.delta)) <= {-1.0, 1.0}
        np.testing.assert_array_equal(r.points[0], r.theta + r.c_k * r.delta)
        np.testing.assert_array_equal(r.points[1], r.theta - r.c_k * r.delta)
        # linear loss: (L+ - L-) / 2c_k = gᵀΔ, so ĝ_i = gᵀΔ / Δ_i
        np.testing.assert_allclose(r.gradient, (G @ r.delta) / r.delta, rtol=1e-12)
        np.testing.assert_array_equal(r.theta_next, r.theta - r.a_k * r.gradient)
    np.testing.assert_array_equal(opt.theta, hist.records[-1].theta_next)


def test_spsa_gradient_is_unbiased_for_a_linear_loss() -> None:
    # E[ĝ] = g because E[Δ_j / Δ_i] = δ_ij for independent Bernoulli ±1 components
    opt = SPSA(linear, np.zeros(4), a=1e-12, c=0.1, seed=3)
    grads = np.array([r.gradient for r in opt.run(4000).records])
    # per component ĝ_i - g_i = Σ_{j≠i} g_j Δ_j Δ_i has variance Σ_{j≠i} g_j²
    se = np.sqrt((np.sum(G**2) - G**2) / len(grads))
    assert np.all(np.abs(grads.mean(axis=0) - G) < 4 * se)


def test_fdsa_gradient_is_the_central_difference_4_10() -> None:
    f = NoisyLoss("skewed_quartic", 4)
    opt = FDSA(f, np.full(4, 0.8), a=0.05, c=1e-3, seed=0)
    r = opt.step()
    expected = [
        (f.exact(r.theta + 1e-3 * e) - f.exact(r.theta - 1e-3 * e)) / 2e-3 for e in np.eye(4)
    ]
    np.testing.assert_allclose(r.gradient, expected, rtol=1e-12)
    np.testing.assert_array_equal(r.theta_next, r.theta - 0.05 * r.gradient)
    assert r.delta is None


@pytest.mark.parametrize("p", [1, 3, 7])
def test_evaluations_per_iteration_2_for_spsa_2p_for_fdsa(p: int) -> None:
    for cls, per_iter in ((SPSA, 2), (FDSA, 2 * p)):
        loss = Counting(NoisyLoss("quadratic", p, sigma=0.1))
        opt = cls(loss, np.ones(p), *TABLE_4_2.gains(), seed=0)
        hist = opt.run(6)
        assert opt.evaluations_per_iteration == per_iter
        assert loss.calls == hist.n_evaluations == 6 * per_iter
        assert hist.losses().shape == (6, per_iter)


def _run(seed: int, **kwargs) -> pd.DataFrame:
    opt = SPSA(NoisyLoss("skewed_quartic", 5, 0.1, "state"), np.ones(5), 0.1, 0.1, seed=seed,
               **kwargs)  # fmt: skip
    return opt.run(50).to_dataframe()


def test_same_seed_gives_bit_identical_history() -> None:
    pd.testing.assert_frame_equal(_run(7), _run(7), check_exact=True)
    assert not _run(7).equals(_run(8))


def test_parallel_evaluator_gives_the_same_history() -> None:
    with ThreadPoolExecutor(max_workers=4) as pool:
        parallel = _run(7, evaluator=executor_evaluator(pool))
    pd.testing.assert_frame_equal(parallel, _run(7), check_exact=True)


def test_history_dataframe_columns() -> None:
    df = _run(0)
    assert len(df) == 50 and list(df["k"]) == list(range(50))
    assert {"a_k", "c_k", "theta_4", "delta_4", "loss_plus", "loss_minus", "grad_0"} <= set(df)
    np.testing.assert_array_equal(df["loss_mean"], (df["loss_plus"] + df["loss_minus"]) / 2)
    # θ_{k+1} of one row is θ_k of the next
    np.testing.assert_array_equal(df["theta_next_2"].to_numpy()[:-1], df["theta_2"].to_numpy()[1:])


def test_empty_history() -> None:
    hist = FDSA(linear, np.zeros(4), 0.1, 0.1).history
    assert hist.losses().shape == (0, 8) and hist.thetas().shape == (0, 4)
    assert len(hist.to_dataframe()) == 0 and "loss_minus_3" in hist.to_dataframe()


def test_seed_none_is_reproducible_from_recorded_entropy() -> None:
    f = NoisyLoss("quadratic", 3, sigma=0.5)
    first = SPSA(f, np.ones(3), 0.1, 0.1)
    again = SPSA(f, np.ones(3), 0.1, 0.1, seed=first.seed_sequence.entropy)
    np.testing.assert_array_equal(first.run(10).thetas(), again.run(10).thetas())


def test_common_random_numbers_share_one_seed_and_cancel_additive_noise() -> None:
    noisy = NoisyLoss("quadratic", 4, sigma=1.0)
    clean = NoisyLoss("quadratic", 4, sigma=0.0)
    crn = SPSA(noisy, np.ones(4), 0.1, 0.1, seed=5, common_random_numbers=True).run(30)
    ref = SPSA(clean, np.ones(4), 0.1, 0.1, seed=5).run(30)
    assert all(len(set(r.seeds)) == 1 for r in crn.records)
    # the perturbation stream is the same, and the common noise cancels in (4.2)
    np.testing.assert_allclose(crn.thetas(), ref.thetas(), rtol=0, atol=1e-12)
    fdsa = FDSA(noisy, np.ones(4), 0.1, 0.1, seed=5, common_random_numbers=True).run(3)
    assert all(len(set(r.seeds)) == 1 for r in fdsa.records)


def test_common_random_numbers_reduce_gradient_variance_for_state_noise() -> None:
    # ε = [θᵀ 1] z, z ~ N(0, σ² I). The noise part of ĝ_i (ĝ minus its noise-free value) is
    # Gaussian: with CRN (ε+ - ε-)/(2c Δ_i) = Δᵀ z_{1:p} / Δ_i, variance p σ²; without CRN,
    # variance σ² (|θ+|² + |θ-|² + 2) / (4c²) with |θ+|² + |θ-|² = 2|θ|² + 2pc² for any Δ.
    p, sigma, c, n = 4, 0.1, 0.1, 1000
    theta0 = np.full(p, 0.3)
    f = NoisyLoss("quadratic", p, sigma=sigma, noise="state")
    expected = {
        True: p * sigma**2,
        False: sigma**2 * (2 * theta0 @ theta0 + 2 * p * c**2 + 2) / (4 * c**2),
    }
    tol = 4 * np.sqrt(2 / (n - 1))  # 4 standard errors of a Gaussian sample variance

    for crn, var in expected.items():
        opt = SPSA(f, theta0, a=1e-300, c=c, seed=2, common_random_numbers=crn)
        noise = [
            r.gradient[0] - (f.exact(r.points[0]) - f.exact(r.points[1])) / (2 * c * r.delta[0])
            for r in opt.run(n).records
        ]
        assert abs(np.var(noise, ddof=1) / var - 1) < tol
    assert expected[True] < 0.1 * expected[False]


def test_nlspsa_limits_each_update_component_to_d() -> None:
    d = TABLE_5_1.d
    target = np.array([0.6, -0.6, 0.1, -0.1])

    def steep(theta: np.ndarray, seed: int) -> float:
        return 1e3 * float(np.sum((theta - target) ** 2))

    opt = NLSPSA(steep, np.zeros(4), *TABLE_5_1.gains(), d=d, seed=0)
    hist = opt.run(100)
    applied = np.abs([r.step for r in hist.records])
    assert applied.max() <= d
    assert np.any(applied == d)  # the limit is active: unsaturated steps are a_k|ĝ| ≫ d here
    assert np.abs(np.diff(hist.thetas(), axis=0)).max() <= d + 1e-15  # θ rounding only
    np.testing.assert_array_equal(saturate(np.array([0.2, -0.2, 0.01, -0.0]), 0.05),
                                  [0.05, -0.05, 0.01, 0.0])  # fmt: skip


def test_bounds_are_respected_and_reached() -> None:
    def push_out(theta: np.ndarray, seed: int) -> float:
        return -float(np.sum(theta * np.array([1.0, -1.0, 1.0, -1.0])))

    opt = SPSA(push_out, np.zeros(4), 0.05, 0.06, lower=-0.7, upper=0.7, seed=0)
    thetas = opt.run(200).thetas()
    assert thetas.min() >= -0.7 and thetas.max() <= 0.7
    for i, bound in enumerate([0.7, -0.7, 0.7, -0.7]):
        assert np.any(thetas[:, i] == bound)  # clipped onto the bound, not past it


def test_callback_stops_early_and_sees_the_record() -> None:
    seen = []

    def cb(record) -> bool:
        seen.append((record.k, record.theta.copy(), record.losses.copy(), record.gradient))
        return record.k == 4

    opt = SPSA(NoisyLoss("quadratic", 2, 0.1), np.ones(2), 0.1, 0.1, seed=0)
    hist = opt.run(1500, callback=cb)
    assert len(hist) == opt.k == 5 and [s[0] for s in seen] == list(range(5))
    np.testing.assert_array_equal(seen[3][1], hist.records[3].theta)
    opt.run(3)  # a run can be continued
    assert [r.k for r in hist.records] == list(range(8))


def test_keyboard_interrupt_leaves_history_consistent() -> None:
    inner = NoisyLoss("quadratic", 3, 0.1)
    calls = {"n": 0}

    def loss(theta: np.ndarray, seed: int) -> float:
        calls["n"] += 1
        if calls["n"] == 8:  # second evaluation of iteration k = 3
            raise KeyboardInterrupt
        return inner(theta, seed)

    opt = SPSA(loss, np.ones(3), 0.1, 0.1, seed=0)
    with pytest.raises(KeyboardInterrupt):
        opt.run(10)
    assert len(opt.history) == opt.k == 3
    np.testing.assert_array_equal(opt.theta, opt.history.records[-1].theta_next)
    assert len(opt.history.to_dataframe()) == 3


def test_resumed_run_equals_uninterrupted_run() -> None:
    inner = NoisyLoss("quadratic", 3, 0.1)
    calls = {"n": 0}

    def flaky(theta: np.ndarray, seed: int) -> float:
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt
        return inner(theta, seed)

    opt = SPSA(flaky, np.ones(3), 0.1, 0.1, seed=4)
    with pytest.raises(KeyboardInterrupt):
        opt.run(10)
    opt.run(10 - opt.k)
    ref = SPSA(inner, np.ones(3), 0.1, 0.1, seed=4).run(10)
    pd.testing.assert_frame_equal(opt.history.to_dataframe(), ref.to_dataframe(), check_exact=True)


def test_ask_tell_matches_run_and_checks_its_use() -> None:
    f = NoisyLoss("skewed_quartic", 3, 0.1)
    driven = FDSA(f, np.ones(3), 0.1, 0.1, seed=9)
    for _ in range(5):
        prop = driven.ask()
        assert driven.ask() is prop  # the same proposal until tell()
        driven.tell([f(pt, s) for pt, s in zip(prop.points, prop.seeds, strict=True)])
    ref = FDSA(f, np.ones(3), 0.1, 0.1, seed=9).run(5)
    np.testing.assert_array_equal(driven.history.thetas(), ref.thetas())
    with pytest.raises(SimulationError, match="without a pending ask"):
        driven.tell([0.0] * 6)
    driven.ask()
    with pytest.raises(SimulationError, match="got 2 losses for 6 points"):
        driven.tell([0.0, 1.0])
    with pytest.raises(ValueError):
        driven.ask().points[0, 0] = 1.0  # records and proposals are read-only


def test_nonfinite_update_raises_or_is_rejected() -> None:
    def unstable_above(theta: np.ndarray, seed: int) -> float:
        return math.inf if theta[0] > 0.0 else float(theta @ theta)

    with pytest.raises(SimulationError, match="k=0"):
        SPSA(unstable_above, np.zeros(2), 0.1, 0.1, seed=0).run(5)
    opt = SPSA(unstable_above, np.zeros(2), 0.1, 0.1, seed=0, on_nonfinite="reject")
    r = opt.step()
    assert r.rejected and np.array_equal(r.theta_next, r.theta)
    # NLSPSA: a one-sided inf still gives a bounded step of ±d away from the inf side
    nl = NLSPSA(unstable_above, np.zeros(2), 0.1, 0.1, d=0.05, seed=0)
    r = nl.step()
    assert not r.rejected and r.theta_next[0] == -0.05


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"a": 0.0}, "a"),
        ({"c": -0.1}, "c"),
        ({"a": math.nan}, "a"),
        ({"d": 0.0}, "d"),
        ({"d": math.inf}, "d"),
        ({"lower": 0.7, "upper": -0.7}, "bounds"),
        ({"lower": 0.5, "upper": 0.5}, "bounds"),
        ({"lower": math.nan}, "lower and upper"),
        ({"theta0": [0.0, 0.8]}, "theta0"),
        ({"theta0": [0.0, math.nan]}, "theta0"),
        ({"theta0": []}, "theta0"),
        ({"lower": [0.0, 0.0, 0.0]}, "lower"),
        ({"on_nonfinite": "ignore"}, "on_nonfinite"),
    ],
)
def test_bad_parameters_raise_config_error_naming_them(kwargs: dict, name: str) -> None:
    args = {"theta0": [0.0, 0.0], "a": 0.1, "c": 0.1, "lower": -0.7, "upper": 0.7} | kwargs
    with pytest.raises(ConfigError, match=rf"^{name}"):
        SPSA(linear, args.pop("theta0"), args.pop("a"), args.pop("c"), seed=0, **args)


@pytest.mark.parametrize("n", [-1, 2.5, True])
def test_bad_iteration_count(n) -> None:
    with pytest.raises(ConfigError, match="C_stop"):
        SPSA(linear, np.zeros(4), 0.1, 0.1).run(n)


def test_nlspsa_requires_d() -> None:
    with pytest.raises(ConfigError, match="^d "):
        NLSPSA(linear, np.zeros(4), 0.1, 0.1, d=None)  # type: ignore[arg-type]


def test_gain_objects_are_used_per_iteration() -> None:
    a, c = StandardAGain(0.5, 5.0, 0.602), StandardCGain(0.2, 0.101)
    hist = SPSA(linear, np.zeros(4), a, c, seed=0).run(4)
    assert [r.a_k for r in hist.records] == [a(k) for k in range(4)]
    assert [r.c_k for r in hist.records] == [c(k) for k in range(4)]

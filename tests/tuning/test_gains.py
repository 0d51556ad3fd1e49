"""Gain sequences (4.7)-(4.8), Tables 4.2/5.1, and the θ -> ψ parametrizations (4.12)/(5.8)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from vco_cosim.errors import ConfigError
from vco_cosim.tuning.gains import (
    TABLE_4_2,
    TABLE_5_1,
    ConstantGain,
    Parametrization,
    StandardAGain,
    StandardCGain,
    ThetaLoss,
    as_gain,
    checked_gain,
)


def test_standard_gains_use_the_thesis_one_based_index() -> None:
    a_k, c_k = TABLE_4_2.gains()
    for k in range(5):
        n = k + 1  # thesis index of the (k+1)-th update, sums (4.5)-(4.6) start at 1
        assert a_k(k) == pytest.approx(10.0 / (10.0 + n) ** 0.602, rel=1e-15)
        assert c_k(k) == pytest.approx(0.3 / n**0.101, rel=1e-15)
    assert c_k(0) == 0.3  # finite first perturbation (c/k^γ would be undefined at k = 0)


def test_standard_gains_satisfy_decay_conditions() -> None:
    a_k, c_k = TABLE_4_2.gains()
    ks = np.arange(0, 10_000)
    a = np.array([a_k(k) for k in ks])
    c = np.array([c_k(k) for k in ks])
    assert np.all(np.diff(a) < 0) and np.all(np.diff(c) < 0)  # towards (4.3)-(4.4)
    # (4.6): a_k/c_k ~ k^-(α-γ) = k^-0.501, squared k^-1.002: summable
    assert 2 * (TABLE_4_2.alpha - TABLE_4_2.gamma) > 1.0


def test_table_values() -> None:
    assert (TABLE_4_2.a, TABLE_4_2.c, TABLE_4_2.A) == (10.0, 0.3, 10.0)
    assert (TABLE_4_2.alpha, TABLE_4_2.gamma, TABLE_4_2.c_stop) == (0.602, 0.101, 1500)
    assert TABLE_4_2.theta0 == (1.0,) * 5
    a_k, c_k = TABLE_5_1.gains()
    assert [a_k(k) for k in (0, 7, 1000)] == [1e-3] * 3
    assert [c_k(k) for k in (0, 7, 1000)] == [0.06] * 3
    assert (TABLE_5_1.d, TABLE_5_1.m, TABLE_5_1.lower, TABLE_5_1.upper) == (0.05, 1000, -0.7, 0.7)


@pytest.mark.parametrize(
    ("factory", "name"),
    [
        (lambda: StandardAGain(0.0, 10, 0.602), "a"),
        (lambda: StandardAGain(-1.0, 10, 0.602), "a"),
        (lambda: StandardAGain(math.nan, 10, 0.602), "a"),
        (lambda: StandardAGain(1.0, -1e-9, 0.602), "A"),
        (lambda: StandardAGain(1.0, math.inf, 0.602), "A"),
        (lambda: StandardAGain(1.0, 10, 0.0), "alpha"),
        (lambda: StandardCGain(0.0, 0.101), "c"),
        (lambda: StandardCGain(0.1, -0.1), "gamma"),
        (lambda: StandardCGain(0.1, math.inf), "gamma"),
        (lambda: ConstantGain(0.0, "a"), "a"),
        (lambda: as_gain("big", "c"), "c"),
    ],
)
def test_bad_gain_parameters_name_the_parameter(factory, name: str) -> None:
    with pytest.raises(ConfigError, match=rf"^{name} "):
        factory()


def test_callable_gain_checked_at_runtime() -> None:
    gain = as_gain(lambda k: 1.0 - k, "a")
    assert checked_gain(gain, "a_k", 0) == 1.0
    with pytest.raises(ConfigError, match="a_k at iteration k=1"):
        checked_gain(gain, "a_k", 1)


@pytest.mark.parametrize("kind", ["abs", "log", "log10", "relative"])
def test_parametrization_round_trip(kind: str) -> None:
    psi0 = np.array([1.0, 2.0, 0.5, 1e-4, 3.0])
    par = Parametrization(psi0, kind)
    rng = np.random.default_rng(0)
    theta = rng.uniform(0.1, 2.0, size=5) if kind == "abs" else rng.uniform(-2.0, 2.0, size=5)
    np.testing.assert_allclose(par.to_theta(par.to_psi(theta)), theta, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(par.to_psi(par.theta_at_psi0), psi0, rtol=1e-14)


def test_parametrization_formulas() -> None:
    psi0 = np.diag([1.0, 1.0, 1.0, 1.0, 1.0])  # Ψ0 as in (4.15), Q0 = I, R0 = 1
    theta = np.array([1.0, -2.0, 0.5, 0.0, -0.01])
    np.testing.assert_array_equal(Parametrization(psi0, "abs").to_psi(theta), np.abs(theta))
    np.testing.assert_allclose(Parametrization(psi0, "log").to_psi(theta), np.exp(theta))
    np.testing.assert_allclose(Parametrization(psi0, "log10").to_psi(theta), 10.0**theta)
    k0 = np.array([-3.0, 2.0, 5.0, -1.0, 4.0])  # (5.8): K = (1 + θ) K_initial
    np.testing.assert_allclose(Parametrization(k0, "relative").to_psi(theta), (1 + theta) * k0)
    np.testing.assert_array_equal(Parametrization(psi0, "abs").theta_at_psi0, np.ones(5))
    np.testing.assert_array_equal(Parametrization(psi0, "log").theta_at_psi0, np.zeros(5))


def test_log_parametrization_keeps_weights_positive() -> None:
    par = Parametrization([1.0], "log")
    assert np.all(par.to_psi(np.array([-50.0, 0.0, 50.0])) > 0)
    # Table 4.3's R = 0.0019 from R0 = 1 is θ = ln 0.0019 ≈ -6.27 in the log form
    assert par.to_theta(np.array([0.0019]))[0] == pytest.approx(math.log(0.0019))


def test_parametrization_errors() -> None:
    with pytest.raises(ConfigError, match="psi0"):
        Parametrization([1.0, 0.0])
    with pytest.raises(ConfigError, match="psi0"):
        Parametrization(np.array([[1.0, 0.2], [0.0, 1.0]]))
    with pytest.raises(ConfigError, match="kind"):
        Parametrization([1.0], "sqrt")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="sign of psi0"):
        Parametrization([1.0], "log").to_theta(np.array([-1.0]))
    with pytest.raises(ConfigError, match="sign of psi0"):
        Parametrization([1.0], "abs").to_theta(np.array([-1.0]))


def _sum_of_psi(psi: np.ndarray, seed: int) -> float:
    return float(np.sum(psi)) + seed


def test_theta_loss_composes_the_parametrization() -> None:
    par = Parametrization([2.0, 4.0], "log10")
    loss = ThetaLoss(_sum_of_psi, par)
    assert loss(np.array([1.0, -1.0]), 3) == pytest.approx(20.0 + 0.4 + 3)
    assert pickle.loads(pickle.dumps(loss))(np.zeros(2), 0) == 6.0

"""Tustin and ZOH without scipy.signal: the same numbers as scipy.signal.cont2discrete."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from vco_cosim.control.discrete import tustin, zoh

METHODS = [(tustin, "bilinear"), (zoh, "zoh")]


def random_system(n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return (
        rng.normal(size=(n, n)) * 1e3,
        rng.normal(size=(n, 1)),
        rng.normal(size=(1, n)),
        rng.normal(size=(1, 1)),
    )


@pytest.mark.parametrize(("ours", "method"), METHODS)
@pytest.mark.parametrize("n", [1, 4, 8])
def test_bit_identical_to_scipy_signal(ours, method, n) -> None:
    """The same arithmetic in the same order, so equal to the last bit on any machine."""
    a, b, c, d = random_system(n, seed=n)
    expected = scipy.signal.cont2discrete((a, b, c, d), 5e-5, method)[:4]
    for got, want in zip(ours(a, b, c, d, 5e-5), expected, strict=True):
        np.testing.assert_array_equal(got, want)


def test_tustin_maps_a_pole_by_the_bilinear_rule() -> None:
    """s = -p goes to z = (1 - p ts / 2) / (1 + p ts / 2)."""
    p, ts = 300.0, 1e-3
    ad, *_ = tustin(np.array([[-p]]), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)), ts)
    assert ad[0, 0] == pytest.approx((1 - p * ts / 2) / (1 + p * ts / 2), rel=1e-12)

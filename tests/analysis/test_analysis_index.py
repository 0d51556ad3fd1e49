"""Performance index L (3.57), window means and RMS helpers."""

from __future__ import annotations

import numpy as np
import pytest

from vco_cosim.analysis.index import (
    index_times,
    performance_index,
    rms,
    rms_reduction_db,
    window_mean,
)


def test_index_matches_equation_357_by_loops() -> None:
    rng = np.random.default_rng(0)
    y, fs, n = rng.standard_normal(3500), 20_000.0, 1000
    expected = [
        sum(y[k - 1] ** 2 for k in range((i - 1) * n + 1, i * n + 1)) / fs for i in (1, 2, 3)
    ]
    assert np.allclose(performance_index(y, fs, n), expected, rtol=1e-12)


def test_index_of_sine_is_energy_per_interval() -> None:
    fs, n = 20_000.0, 1000
    t = np.arange(20 * n) / fs
    y = 3.0 * np.sin(2 * np.pi * 200.0 * t)  # 10 periods per interval
    L = performance_index(y, fs, n)
    assert L.shape == (20,)
    assert np.allclose(L, 9.0 / 2 * n / fs)


def test_window_means_and_times() -> None:
    L = np.arange(1.0, 10.0)
    assert window_mean(L, "first third") == 2.0
    assert window_mean(L, "last third") == 8.0
    assert window_mean(L, "all") == 5.0
    with pytest.raises(ValueError, match="which"):
        window_mean(L, "middle")  # type: ignore[arg-type]
    assert np.allclose(index_times(3, 20_000.0, 1000), [0.05, 0.1, 0.15])


def test_rms_helpers_and_bad_input() -> None:
    assert rms([3.0, -3.0, 3.0, -3.0]) == 3.0
    assert rms_reduction_db([0.1, -0.1], [1.0, -1.0]) == pytest.approx(-20.0)
    with pytest.raises(ValueError, match="NaN"):
        performance_index([1.0, np.nan], 1.0, 1)
    with pytest.raises(ValueError, match="n >= 1"):
        performance_index([1.0], 1.0, 0)

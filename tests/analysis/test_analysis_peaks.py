"""Peak finding and the peak-reduction table against analytic SDOF / 2-DOF FRFs."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize
from analysis_models import K1, M1, sdof_accelerance, two_dof_accelerance

from vco_cosim.analysis.frf import frf_db
from vco_cosim.analysis.peaks import find_peaks_db, interpolate_peak, peak_table

ZETA = 0.004
F_PEAK = np.sqrt(K1 / M1) / np.sqrt(1 - 2 * ZETA**2) / (2 * np.pi)  # accelerance maximum


def _analytic_peak(fun, lo: float, hi: float) -> tuple[float, float]:
    res = scipy.optimize.minimize_scalar(
        lambda f: -frf_db(fun(f)), bounds=(lo, hi), method="bounded", options={"xatol": 1e-9}
    )
    return float(res.x), float(-res.fun)


@pytest.mark.parametrize("step_hz", [0.25, 0.5, 1.0])
def test_sdof_peak_on_uniform_grid(step_hz: float) -> None:
    f = np.arange(10.0, 2000.0, step_hz) + 0.1234  # grid not aligned with the peak
    peaks = find_peaks_db(f, frf_db(sdof_accelerance(f, zeta=ZETA)))
    assert len(peaks) == 1
    assert abs(peaks[0].freq_hz / F_PEAK - 1) < 1e-3
    assert abs(peaks[0].mag_db - frf_db(sdof_accelerance(F_PEAK, zeta=ZETA))) < 0.5 * step_hz


def test_sdof_peak_on_log_grid_with_log_parabola() -> None:
    f = np.geomspace(10.0, 2000.0, 3000)
    peaks = find_peaks_db(f, frf_db(sdof_accelerance(f, zeta=ZETA)), interp="log-parabolic")
    assert len(peaks) == 1 and abs(peaks[0].freq_hz / F_PEAK - 1) < 1e-3


def test_interpolation_beats_grid_point() -> None:
    f = np.arange(100.0, 200.0, 0.5) + 0.2
    m = frf_db(sdof_accelerance(f, zeta=ZETA))
    i = int(np.argmax(m))
    f_interp, _ = interpolate_peak(f, m, i)
    assert abs(f_interp - F_PEAK) < abs(f[i] - F_PEAK)
    assert interpolate_peak(f, m, i, "none") == (f[i], m[i])


def test_two_dof_structure5_peaks() -> None:
    f = np.arange(10.0, 2000.0, 0.5)
    peaks = find_peaks_db(f, frf_db(two_dof_accelerance(f)))
    ref = [
        _analytic_peak(two_dof_accelerance, 140, 170),
        _analytic_peak(two_dof_accelerance, 390, 420),
    ]
    assert [round(p.freq_hz) for p in peaks] == [156, 407]  # section 4.7.1 peaks
    for p, (f_ref, m_ref) in zip(peaks, ref, strict=True):
        assert abs(p.freq_hz / f_ref - 1) < 1e-3
        assert abs(p.mag_db - m_ref) < 0.1


def test_band_and_prominence_filter() -> None:
    f = np.arange(10.0, 2000.0, 0.5)
    m = frf_db(two_dof_accelerance(f))
    assert [round(p.freq_hz) for p in find_peaks_db(f, m, fmin=200.0)] == [407]
    ripple = m + 1.0 * np.sin(2 * np.pi * f / 20.0)  # 2 dB peak-to-peak ripple
    assert len(find_peaks_db(f, ripple, prominence_db=6.0)) == 2
    m_nan = m.copy()
    m_nan[f > 300] = np.nan
    assert [round(p.freq_hz) for p in find_peaks_db(f, m_nan)] == [156]


def test_peak_table_damped_sdof() -> None:
    """Closed loop = same SDOF with 20x damping: reduction = 20 log10(1/20) at the peak."""
    f = np.arange(10.0, 2000.0, 0.25)
    open_db = frf_db(sdof_accelerance(f, zeta=ZETA))
    closed_db = frf_db(sdof_accelerance(f, zeta=20 * ZETA))
    table = peak_table(f, open_db, closed_db)
    assert list(table.columns) == ["peak_hz", "open_db", "closed_db", "reduction_db"]
    assert len(table) == 1
    row = table.iloc[0]
    exact_same_f = frf_db(sdof_accelerance(F_PEAK, zeta=20 * ZETA)) - frf_db(
        sdof_accelerance(F_PEAK, zeta=ZETA)
    )
    assert abs(row.reduction_db - exact_same_f) < 0.05
    assert row.reduction_db == pytest.approx(row.closed_db - row.open_db)
    assert -26.5 < row.reduction_db < -25.5  # ~ 20 log10(1/20) = -26.0 dB


def test_peak_table_peak_height_with_shifted_closed_loop_peak() -> None:
    """Closed-loop peak moved 3 % down: peak_height compares the two maxima."""
    f = np.arange(10.0, 2000.0, 0.25)
    open_db = frf_db(sdof_accelerance(f, zeta=ZETA))
    closed_db = frf_db(sdof_accelerance(f, m=M1 * 1.0609, zeta=10 * ZETA))
    same = peak_table(f, open_db, closed_db).iloc[0]
    height = peak_table(f, open_db, closed_db, method="peak_height").iloc[0]

    def closed(q):
        return sdof_accelerance(q, m=M1 * 1.0609, zeta=10 * ZETA)

    _, closed_max = _analytic_peak(closed, 120, 160)
    assert abs(height.closed_db - closed_max) < 0.05
    shift = closed_max - frf_db(closed(F_PEAK))  # what the shifted peak gives back
    assert shift > 1.0
    assert abs((height.reduction_db - same.reduction_db) - shift) < 0.05
    with pytest.raises(ValueError, match="method"):
        peak_table(f, open_db, closed_db, method="mean")


def test_peak_table_empty_when_no_peaks() -> None:
    f = np.linspace(10, 2000, 100)
    table = peak_table(f, np.zeros_like(f), np.zeros_like(f))
    assert table.empty and list(table.columns)[-1] == "reduction_db"

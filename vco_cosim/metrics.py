"""Signal metrics shared by the master and the analysis: index L (3.57), RMS.

L_i = (1/f_s) * sum_{k=(i-1)n+1}^{i n} y[k]^2, i = 1, 2, ...   (3.57)

The thesis (section 3.4.5) uses n = 1000 points and f_s = 20 kHz. Note that (3.57) is the
energy of y in the interval (units (m/s^2)^2 s), i.e. (n / f_s) times the mean square that
the text calls it; we implement the equation as printed. Only complete intervals count: a
trailing partial interval is dropped. The sum of L over a run is Table 5.3's quantity.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

__all__ = [
    "index_times",
    "performance_index",
    "rms",
    "rms_reduction_db",
    "window_mean",
]

Window = Literal["first third", "last third", "all"]


def _samples(y: Any) -> np.ndarray:
    arr = np.asarray(y, dtype=float).ravel()
    if not np.all(np.isfinite(arr)):
        raise ValueError("signal contains NaN/inf")
    return arr


def performance_index(y: Any, fs: float, n: int = 1000) -> np.ndarray:
    """L_i of (3.57) for every complete interval of ``n`` samples of ``y``."""
    if n < 1 or fs <= 0:
        raise ValueError(f"need n >= 1 and fs > 0 (got n={n}, fs={fs})")
    arr = _samples(y)
    m = arr.size // n
    return np.sum(arr[: m * n].reshape(m, n) ** 2, axis=1) / fs


def index_times(count: int, fs: float, n: int = 1000) -> np.ndarray:
    """End time [s] of each interval i = 1..count: i n / fs (sample k = 1 is at t = 0)."""
    return np.arange(1, count + 1) * n / fs


def window_mean(L: Any, which: Window = "last third") -> float:
    """Mean of L over the first or last third of the intervals (or all of them)."""
    arr = np.asarray(L, dtype=float).ravel()
    if arr.size == 0:
        raise ValueError("empty performance index")
    third = max(arr.size // 3, 1)
    parts = {"first third": arr[:third], "last third": arr[-third:], "all": arr}
    if which not in parts:
        raise ValueError(f"which must be one of {sorted(parts)}, not {which!r}")
    return float(np.mean(parts[which]))


def rms(y: Any) -> float:
    """Root mean square of a signal."""
    arr = _samples(y)
    if arr.size == 0:
        raise ValueError("empty signal")
    return float(np.sqrt(np.mean(arr**2)))


def rms_reduction_db(y_closed: Any, y_open: Any) -> float:
    """20 log10(rms(closed) / rms(open)); negative = attenuation."""
    return float(20.0 * np.log10(rms(y_closed) / rms(y_open)))

"""Resonance peaks of a magnitude response and the peak-reduction table (Tables 2.4, 3.2, 4.4).

Which reduction the thesis reports: its tables label each value by the OPEN-loop resonance
("146 Hz peak", Table 3.2; "156 Hz peak / 407 Hz peak", Table 4.4; Table 2.4 "Vibration
suppression performance at major resonance peaks", rows "Resonance frequency [Hz]" and
"Vibration reduction amount [dB]") and gives no formula; the values are read off the
frequency-response figures (Figs. 3.4, 4.6). Two readings fit that wording:

- ``method="same_frequency"`` (default): the closed-loop level at the open-loop peak
  frequency, reduction = closed(f_peak) - open(f_peak).
- ``method="peak_height"``: the height of the open-loop peak against the highest
  closed-loop level within +-``band`` (relative) of it, i.e. peak against shifted peak.

With active damping the closed-loop maximum stays close to the open-loop resonance, so
the two differ little; ``peak_height`` never reports more reduction than
``same_frequency``. Reductions are negative dB, as in the thesis (-31.3 dB).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pandas as pd

Interp = Literal["parabolic", "log-parabolic", "none"]
Method = Literal["same_frequency", "peak_height"]

__all__ = ["Peak", "find_peaks_db", "interpolate_peak", "peak_table"]


@dataclass(frozen=True)
class Peak:
    """One resonance peak: interpolated frequency and level, grid index, prominence."""

    freq_hz: float
    mag_db: float
    index: int
    prominence_db: float


def _vertex(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Vertex of the parabola through three points (non-uniform spacing allowed)."""
    h0, h2 = x[0] - x[1], x[2] - x[1]
    r0, r2 = y[0] - y[1], y[2] - y[1]
    det = h0 * h2 * (h2 - h0)
    a = (h0 * r2 - h2 * r0) / det
    b = (h2**2 * r0 - h0**2 * r2) / det
    if not a < 0.0:  # not a maximum (flat or convex): keep the grid point
        return float(x[1]), float(y[1])
    t = float(np.clip(-b / (2.0 * a), h0, h2))
    return float(x[1] + t), float(y[1] + b * t + a * t * t)


def interpolate_peak(
    freq_hz: np.ndarray, mag_db: np.ndarray, i: int, interp: Interp = "parabolic"
) -> tuple[float, float]:
    """Refine a grid maximum at index ``i``: parabola in dB vs f (or vs log f)."""
    if interp == "none" or i <= 0 or i >= len(freq_hz) - 1:
        return float(freq_hz[i]), float(mag_db[i])
    f3 = np.asarray(freq_hz[i - 1 : i + 2], float)
    m3 = np.asarray(mag_db[i - 1 : i + 2], float)
    if not np.all(np.isfinite(m3)):
        return float(freq_hz[i]), float(mag_db[i])
    if interp == "log-parabolic":
        q, level = _vertex(np.log(f3), m3)
        return float(np.exp(q)), level
    if interp == "parabolic":
        return _vertex(f3, m3)
    raise ValueError(f"interp must be 'parabolic', 'log-parabolic' or 'none', not {interp!r}")


def find_peaks_db(
    freq_hz: Any,
    mag_db: Any,
    fmin: float = 50.0,
    fmax: float = 1000.0,
    prominence_db: float = 3.0,
    interp: Interp = "parabolic",
) -> list[Peak]:
    """Peaks of ``mag_db`` in [fmin, fmax] standing at least ``prominence_db`` above the
    surrounding response (scipy.signal.find_peaks prominence), sorted by frequency.

    NaN bins (e.g. outside a sweep's band) never form peaks.
    """
    f = np.asarray(freq_hz, float)
    m = np.asarray(mag_db, float)
    if f.shape != m.shape:
        raise ValueError(f"freq_hz ({f.size}) and mag_db ({m.size}) differ in length")
    sel = np.flatnonzero((f >= fmin) & (f <= fmax))
    if sel.size < 3:
        return []
    band = m[sel]
    finite = np.isfinite(band)
    if not finite.any():
        return []
    filled = np.where(finite, band, np.min(band[finite]) - 1e3)
    import scipy.signal  # ~1 s to import: only where peaks are found

    idx, props = scipy.signal.find_peaks(filled, prominence=prominence_db)
    peaks = []
    for j, prom in zip(idx, props["prominences"], strict=True):
        fp, mp = interpolate_peak(f, m, int(sel[j]), interp)
        peaks.append(Peak(fp, mp, int(sel[j]), float(prom)))
    return peaks


def _closed_level(
    f: np.ndarray, closed: np.ndarray, fp: float, method: Method, band: float, interp: Interp
) -> float:
    if method == "same_frequency":
        return float(np.interp(fp, f, closed))
    if method == "peak_height":
        sel = np.flatnonzero((f >= fp * (1 - band)) & (f <= fp * (1 + band)))
        if sel.size == 0:
            return float(np.interp(fp, f, closed))
        i = int(sel[np.nanargmax(closed[sel])])
        at_edge = i in (sel[0], sel[-1])
        level = float(closed[i]) if at_edge else interpolate_peak(f, closed, i, interp)[1]
        return max(level, float(np.interp(fp, f, closed)))
    raise ValueError(f"method must be 'same_frequency' or 'peak_height', not {method!r}")


def peak_table(
    freq_hz: Any,
    open_db: Any,
    closed_db: Any,
    fmin: float = 50.0,
    fmax: float = 1000.0,
    prominence_db: float = 3.0,
    method: Method = "same_frequency",
    band: float = 0.1,
    interp: Interp = "parabolic",
) -> pd.DataFrame:
    """Reduction at each OPEN-loop peak: columns peak_hz, open_db, closed_db, reduction_db.

    ``open_db`` and ``closed_db`` share the grid ``freq_hz``; reduction_db = closed_db -
    open_db (negative = attenuation). See the module docstring for ``method``.
    """
    f = np.asarray(freq_hz, float)
    closed = np.asarray(closed_db, float)
    if closed.shape != f.shape:
        raise ValueError(f"closed_db ({closed.size}) and freq_hz ({f.size}) differ in length")
    rows = []
    for p in find_peaks_db(f, open_db, fmin, fmax, prominence_db, interp):
        level = _closed_level(f, closed, p.freq_hz, method, band, interp)
        rows.append((p.freq_hz, p.mag_db, level, level - p.mag_db))
    return pd.DataFrame(rows, columns=["peak_hz", "open_db", "closed_db", "reduction_db"])

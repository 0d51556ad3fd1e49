"""The tolerance tube around a reference signal, and the check of a result against it.

The reference (t_r, y_r) is read as a piecewise-linear function y_r(t). At each reference
time t_j the result y (linearly interpolated there) must lie in

    [ min y_r(s) - delta,  max y_r(s) + delta ]   over s in [t_j - dt, t_j + dt],

with delta = abs_tol + rel_tol * (max y_r - min y_r) (the range over the whole reference)
and dt the time tolerance: the tube is the reference band widened by +-dt in time (a
result shifted by up to dt passes) and by delta in value. The violation at t_j is the
distance of y(t_j) outside the tube (0 inside); a signal passes when every violation is 0.
Checking at the reference times keeps a decimated reference exact: nothing is judged
between its samples except through the +-dt window. NaN in both reference and result is
equal; NaN in only one of them, or a result that ends before the reference, is an
infinite violation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tolerance:
    """Tube size: absolute [signal unit], relative to the signal's range, time [s]."""

    abs_tol: float = 0.0
    rel_tol: float = 1e-3
    time_tol: float = 0.0

    def delta(self, y_ref: np.ndarray) -> float:
        finite = y_ref[np.isfinite(y_ref)]
        span = float(finite.max() - finite.min()) if finite.size else 0.0
        return self.abs_tol + self.rel_tol * span


@dataclass
class SignalCheck:
    """The outcome for one signal: tube, result on the reference grid, violations."""

    signal: str
    time: np.ndarray
    reference: np.ndarray
    actual: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    violation: np.ndarray
    delta: float

    @property
    def passed(self) -> bool:
        return bool(np.all(self.violation == 0.0))

    @property
    def max_violation(self) -> float:
        return float(self.violation.max()) if self.violation.size else 0.0

    @property
    def worst_time(self) -> float | None:
        if self.passed:
            return None
        return float(self.time[int(np.argmax(self.violation))])

    @property
    def n_violations(self) -> int:
        return int(np.count_nonzero(self.violation))

    @property
    def relative_violation(self) -> float:
        """Max violation in units of delta (the tube's half-width in value)."""
        v = self.max_violation
        if v == 0.0:
            return 0.0
        return v / self.delta if self.delta > 0 else math.inf


def tube(t_ref: np.ndarray, y_ref: np.ndarray, tol: Tolerance) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of the tube at each reference time (NaN where the reference is NaN)."""
    t_ref = np.asarray(t_ref, dtype=float)
    y_ref = np.asarray(y_ref, dtype=float)
    delta = tol.delta(y_ref)
    if tol.time_tol <= 0:
        return y_ref - delta, y_ref + delta
    lo, hi = np.empty_like(y_ref), np.empty_like(y_ref)
    t0, t1 = t_ref[0], t_ref[-1]
    for j, t in enumerate(t_ref):
        a, b = max(t - tol.time_tol, t0), min(t + tol.time_tol, t1)
        i0, i1 = np.searchsorted(t_ref, a, "left"), np.searchsorted(t_ref, b, "right")
        window = np.concatenate((y_ref[i0:i1], np.interp([a, b], t_ref, y_ref)))
        lo[j], hi[j] = window.min(), window.max()
    return lo - delta, hi + delta


def check_signal(
    signal: str,
    t_ref: np.ndarray,
    y_ref: np.ndarray,
    t_act: np.ndarray,
    y_act: np.ndarray,
    tol: Tolerance,
) -> SignalCheck:
    """Check the result (t_act, y_act) against the tube around (t_ref, y_ref)."""
    t_ref, y_ref = np.asarray(t_ref, float), np.asarray(y_ref, float)
    t_act, y_act = np.asarray(t_act, float), np.asarray(y_act, float)
    lower, upper = tube(t_ref, y_ref, tol)
    actual = _on_grid(t_ref, t_act, y_act)
    viol = np.maximum(0.0, np.maximum(actual - upper, lower - actual))
    ref_nan, act_nan = np.isnan(y_ref), np.isnan(actual)
    viol[ref_nan & act_nan] = 0.0
    viol[ref_nan ^ act_nan] = math.inf
    return SignalCheck(signal, t_ref, y_ref, actual, lower, upper, viol, tol.delta(y_ref))


def _on_grid(t_ref: np.ndarray, t_act: np.ndarray, y_act: np.ndarray) -> np.ndarray:
    """The result at the reference times; NaN beyond its end (a run that stopped early)."""
    out = np.full(t_ref.shape, np.nan)
    if t_act.size == 0:
        return out
    eps = 1e-9 * max(1.0, abs(float(t_act[-1])))
    inside = (t_ref >= t_act[0] - eps) & (t_ref <= t_act[-1] + eps)
    exact = np.searchsorted(t_act, t_ref[inside])
    exact = np.clip(exact, 0, t_act.size - 1)
    on = np.abs(t_act[exact] - t_ref[inside]) <= eps
    values = np.interp(t_ref[inside], t_act, y_act)
    values[on] = y_act[exact[on]]  # keep NaN samples and avoid rounding on the grid
    out[inside] = values
    return out

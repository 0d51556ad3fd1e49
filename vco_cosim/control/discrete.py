"""Tustin and ZOH discretisation of a continuous state-space (A, B, C, D).

The same arithmetic as ``scipy.signal.cont2discrete`` ("bilinear", "zoh"), so the results are
bit-identical, without importing scipy.signal (about a second of start-up for every command
that designs a controller).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

Matrices = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def tustin(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, ts: float) -> Matrices:
    """Bilinear transform s = (2/ts)(z - 1)/(z + 1): with M = I - (ts/2) A,
    Ad = M^-1 (I + (ts/2) A), Bd = M^-1 ts B, Cd = C M^-1, Dd = D + C Bd / 2."""
    a, b, c, d = (np.asarray(m, dtype=float) for m in (a, b, c, d))
    half = 0.5 * ts
    eye = np.eye(a.shape[0])
    m = eye - half * a
    bd = sla.solve(m, ts * b)
    cd = sla.solve(m.transpose(), c.transpose()).transpose()
    return sla.solve(m, eye + half * a), bd, cd, d + 0.5 * np.dot(c, bd)


def zoh(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, ts: float) -> Matrices:
    """Zero-order hold: [[Ad, Bd], [0, I]] = expm(ts [[A, B], [0, 0]]); C, D unchanged."""
    a, b, c, d = (np.asarray(m, dtype=float) for m in (a, b, c, d))
    n, m = a.shape[0], b.shape[1]
    block = np.vstack((np.hstack((a, b)), np.zeros((m, n + m))))
    top = sla.expm(ts * block)[:n, :]
    return top[:, :n], top[:, n:], c, d

"""Analytic models shared by the analysis tests (thesis Tables 2.1, 3.1, section 4.7.1)."""

from __future__ import annotations

import numpy as np

FS = 20_000.0
M0, K0, C0 = 0.2031, 3518.0, 1.186  # actuator, Table 2.1
M1, K1 = 1.2, 1.0e6  # SDOF, Table 3.1 (c set from zeta below)


def sdof(m: float = M1, k: float = K1, zeta: float = 0.004) -> tuple[np.ndarray, ...]:
    """SDOF structure, inputs [F_actuator, F_disturbance], outputs [a, x, v]."""
    c = 2.0 * zeta * np.sqrt(k * m)
    a = np.array([[0.0, 1.0], [-k / m, -c / m]])
    b = np.array([[0.0, 0.0], [1.0 / m, 1.0 / m]])
    cm = np.array([[-k / m, -c / m], [1.0, 0.0], [0.0, 1.0]])
    d = np.array([[1.0 / m, 1.0 / m], [0.0, 0.0], [0.0, 0.0]])
    return a, b, cm, d


def sdof_with_actuator(zeta: float = 0.004) -> tuple[np.ndarray, ...]:
    """SDOF + proof-mass actuator (Fig. 2.3 sign convention), states [x1, v1, x0, v0].

    Inputs [u, w]; outputs [a1, x1, v1]. F = k0 (x0 - x1) + c0 (v0 - v1) - u on the host.
    """
    c1 = 2.0 * zeta * np.sqrt(K1 * M1)
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-(K1 + K0) / M1, -(c1 + C0) / M1, K0 / M1, C0 / M1],
            [0.0, 0.0, 0.0, 1.0],
            [K0 / M0, C0 / M0, -K0 / M0, -C0 / M0],
        ]
    )
    b = np.array([[0.0, 0.0], [-1.0 / M1, 1.0 / M1], [0.0, 0.0], [1.0 / M0, 0.0]])
    cm = np.vstack([a[1], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    d = np.vstack([b[1], [0.0, 0.0], [0.0, 0.0]])
    return a, b, cm, d


def sdof_accelerance(f_hz: np.ndarray, m: float = M1, k: float = K1, zeta: float = 0.004):
    """Continuous a/F of the SDOF: -w^2 / (k - m w^2 + j c w)."""
    w = 2.0 * np.pi * np.asarray(f_hz, float)
    c = 2.0 * zeta * np.sqrt(k * m)
    return -(w**2) / (k - m * w**2 + 1j * c * w)


def two_dof_accelerance(f_hz: np.ndarray, m: float = 2.0, k: float = 5.0e6, c: float = 31.0):
    """Structure#5 (section 4.7.1): chain ground-k1-m1-k2-m2, force on m2, accel of m1."""
    w = 2.0 * np.pi * np.asarray(f_hz, float)
    s = 1j * w
    z11 = m * s**2 + 2 * (c * s + k)
    z22 = m * s**2 + (c * s + k)
    z12 = -(c * s + k)
    det = z11 * z22 - z12**2
    return s**2 * (-z12) / det

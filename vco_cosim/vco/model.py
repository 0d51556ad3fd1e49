"""The actuator + VCO design plant (2.8)-(2.12), its measured output (2.31)-(2.37), (2.5)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vco_cosim.vco.params import ActuatorParams, VCOParams

#: State names of x_va (2.9).
STATE_NAMES: tuple[str, ...] = ("xv", "x0", "dxv", "dx0")


@dataclass(frozen=True)
class DesignPlant:
    """x' = A x + B1 w + B2 u (2.8); y = Cy x + Dw w + Du u, y = VCO acceleration (2.31)."""

    A: NDArray[np.float64]
    B1: NDArray[np.float64]
    B2: NDArray[np.float64]
    Cy: NDArray[np.float64]
    Dw: float
    Du: float
    actuator: ActuatorParams
    vco: VCOParams


def design_plant(
    actuator: ActuatorParams | None = None, vco: VCOParams | None = None
) -> DesignPlant:
    """Build A_va (2.10), B_va1 (2.11), B_va2 (2.12), C_Gy (2.31), D_G1y (2.36), D_G2y (2.37)."""
    act = actuator or ActuatorParams()
    v = vco or VCOParams()
    m0, k0, c0 = act.m0, act.k0, act.c0
    mv, kv, cv = v.mv, v.kv, v.cv
    a = np.array(
        [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [-(k0 + kv) / mv, k0 / mv, -(c0 + cv) / mv, c0 / mv],
            [k0 / m0, -k0 / m0, c0 / m0, -c0 / m0],
        ]
    )
    b1 = np.array([[0.0], [0.0], [1.0 / mv], [0.0]])
    b2 = np.array([[0.0], [0.0], [-1.0 / mv], [1.0 / m0]])
    cy = a[2:3, :].copy()
    return DesignPlant(a, b1, b2, cy, 1.0 / mv, -1.0 / mv, act, v)


def txvx1_coefficients(
    actuator: ActuatorParams | None = None, vco: VCOParams | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Numerator and denominator of T_xvx1(s) (2.5), highest power first; den = R(s) (2.13)."""
    act = actuator or ActuatorParams()
    v = vco or VCOParams()
    pa = np.array([act.m0, act.c0, act.k0])
    num = np.polymul([v.cv, v.kv], pa)
    pv = np.array([v.mv, v.cv + act.c0, v.kv + act.k0])
    den = np.polysub(np.polymul(pv, pa), np.polymul([act.c0, act.k0], [act.c0, act.k0]))
    return num, den


def txvx1(
    freq_hz: ArrayLike, actuator: ActuatorParams | None = None, vco: VCOParams | None = None
) -> NDArray[np.complex128]:
    """T_xvx1(j 2 pi f) (2.5) at the given frequencies [Hz]."""
    num, den = txvx1_coefficients(actuator, vco)
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    return np.polyval(num, s) / np.polyval(den, s)


def natural_frequencies(
    actuator: ActuatorParams | None = None, vco: VCOParams | None = None
) -> tuple[float, float]:
    """Undamped natural angular frequencies (Omega_1, Omega_2) [rad/s] from (2.15)-(2.16).

    Both are written as 2 kv k0 / (b -+ sqrt(b^2 - 4 mv m0 kv k0)); the Omega_1 form adds
    the root, so neither suffers cancellation.
    """
    act = actuator or ActuatorParams()
    v = vco or VCOParams()
    b = v.mv * act.k0 + act.m0 * v.kv + act.m0 * act.k0
    disc = math.sqrt(b * b - 4.0 * v.mv * act.m0 * v.kv * act.k0)
    num = 2.0 * v.kv * act.k0
    omega1_sq = num / (b + disc)
    # b - disc cancels; use the product of roots Omega_1^2 Omega_2^2 = kv k0 / (mv m0).
    omega2_sq = (v.kv * act.k0 / (v.mv * act.m0)) / omega1_sq
    return math.sqrt(omega1_sq), math.sqrt(omega2_sq)


def resonance_frequencies_hz(
    actuator: ActuatorParams | None = None, vco: VCOParams | None = None
) -> tuple[float, float]:
    """The two resonance peaks of |T_xvx1| [Hz] (Fig. 2.4), located on a fine log grid."""
    w1, w2 = natural_frequencies(actuator, vco)
    f1 = _peak_near(w1 / (2 * math.pi), actuator, vco)
    f2 = _peak_near(w2 / (2 * math.pi), actuator, vco)
    return f1, f2


def _peak_near(f0: float, actuator: ActuatorParams | None, vco: VCOParams | None) -> float:
    """Frequency of the largest |T_xvx1| within +-20 % of f0, refined to ~1e-6 relative."""
    lo, hi = 0.8 * f0, 1.2 * f0
    for _ in range(4):
        f = np.geomspace(lo, hi, 2001)
        i = int(np.argmax(np.abs(txvx1(f, actuator, vco))))
        lo, hi = f[max(i - 2, 0)], f[min(i + 2, f.size - 1)]
    return float(0.5 * (lo + hi))

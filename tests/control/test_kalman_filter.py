"""Steady-state Kalman filter on (2.8) with the acceleration measurement (2.31)-(2.37)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vco_cosim.control.kalman import DEFAULT_NOISE_RATIO, kalman_gain
from vco_cosim.errors import DesignError
from vco_cosim.vco import VCOParams, design_plant

RATIOS = [1e-8, DEFAULT_NOISE_RATIO, 1.0, 1e6, 1e9, 1e10]


@pytest.mark.parametrize("ratio", RATIOS)
@pytest.mark.parametrize("vco", [VCOParams(), VCOParams(mv=3e-5, kv=2e5, cv=0.5)])
def test_one_minus_l3_identity(ratio: float, vco: VCOParams) -> None:
    """1 - L3 = sqrt(rho / (1 + rho)), rho = mv^2 Rn/Qn (derivation in kalman.py)."""
    plant = design_plant(vco=vco)
    kf = kalman_gain(plant, ratio)
    rho = vco.mv**2 * ratio
    assert kf.rho == pytest.approx(rho, rel=1e-12)
    assert 1.0 - kf.L[2, 0] == pytest.approx(math.sqrt(rho / (1 + rho)), rel=1e-6)


def test_identity_is_not_the_small_rho_approximation() -> None:
    """At rho = 1 the exact value sqrt(1/2) differs from mv sqrt(Rn/Qn) = 1, and L follows
    the exact one: the test above can tell the two definitions apart."""
    kf = kalman_gain(design_plant(), 1e10)
    assert 1.0 - kf.L[2, 0] == pytest.approx(math.sqrt(0.5), rel=1e-9)
    assert abs((1.0 - kf.L[2, 0]) - 1e-5 * math.sqrt(1e10)) > 0.2


@pytest.mark.parametrize("ratio", RATIOS)
@pytest.mark.parametrize("vco", [VCOParams(), VCOParams(mv=3e-5, kv=2e5, cv=0.5)])
def test_spectral_factorisation(ratio: float, vco: VCOParams) -> None:
    """Defining property of the steady-state filter, checked independently of the Riccati:
    Qn |H(jw)|^2 + Rn = R_tot |1 + Cy (jwI - A)^-1 L|^2, H = Cy (jwI - A)^-1 B1 + Dw."""
    plant = design_plant(vco=vco)
    kf = kalman_gain(plant, ratio)
    r_tot = plant.Dw**2 + ratio  # Qn = 1
    for f in (2.0, 10.0, 146.0, 1000.0, 5000.0):
        s = 2j * np.pi * f
        g = np.linalg.solve(s * np.eye(4) - plant.A, np.hstack([plant.B1, kf.L]))
        h = (plant.Cy @ g[:, :1])[0, 0] + plant.Dw
        w = 1.0 + (plant.Cy @ g[:, 1:])[0, 0]
        assert abs(h) ** 2 + ratio == pytest.approx(r_tot * abs(w) ** 2, rel=1e-7)


def test_textbook_form_loses_the_measurement_noise() -> None:
    """Why kalman.py avoids B1 Qn B1' - S R_tot^-1 S': at Rn/Qn = 1e-8 it is pure rounding."""
    plant = design_plant()
    rn, qn, dw = 1e-8, 1.0, plant.Dw
    s = plant.B1[2, 0] * qn * dw
    textbook = plant.B1[2, 0] ** 2 * qn - s * s / (dw * dw * qn + rn)
    exact = rn / (1 + 1e-10 * rn)
    assert abs(textbook - exact) >= 0.5 * exact  # not one correct digit
    kf = kalman_gain(plant, rn / qn)
    assert 1.0 - kf.L[2, 0] == pytest.approx(1e-9, rel=1e-5)


def test_filter_is_stable_and_only_the_ratio_matters() -> None:
    kf = kalman_gain(design_plant(), DEFAULT_NOISE_RATIO)
    assert np.all(kf.poles.real < 0)
    assert kf.residual < 1e-9


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_bad_noise_ratio(bad: float) -> None:
    with pytest.raises(DesignError, match="noise_ratio"):
        kalman_gain(design_plant(), bad)

"""LQR (4.13)-(4.17) solved in scaled coordinates, against an independent 50-digit solution."""

from __future__ import annotations

import numpy as np
import pytest
from kleinman_ref import lqr_kleinman

from vco_cosim.control.lqr import lqr_gain
from vco_cosim.control.riccati import BACKWARD_TOL, riccati_residual
from vco_cosim.vco import VCOParams, design_plant

Q_MANUAL = np.array([1.0, 1.0, 1.5, 1.0])
R_MANUAL = 1e-4


def _reference(plant, q, r):
    """Newton-Kleinman in 50 digits, started from a crude stabilising gain (not ours)."""
    k0 = np.array([[5.0e4, 0.0, 100.0, -100.0]])
    assert np.all(np.linalg.eigvals(plant.A + plant.B2 @ k0).real < 0)
    k, _ = lqr_kleinman(plant.A, plant.B2, np.diag(q), r, k0, iterations=25)
    return np.array(k)


@pytest.mark.parametrize(
    ("q", "r"),
    [
        (Q_MANUAL, R_MANUAL),
        (np.array([3.0521, 4.0298, 13.8072, 4.1332]), 0.0019),
        (np.ones(4), 1.0),
        (np.array([100.0, 1.0, 1.0, 1.0]), 1e-6),
        (np.full(4, 1e-3), 1e-2),
    ],
    ids=["LQR-Manual", "LQR-SPSA (Table 4.3)", "Q0 R0 (4.6.1)", "stiff", "soft"],
)
def test_gain_matches_high_precision_reference(q, r) -> None:
    plant = design_plant()
    sol = lqr_gain(plant, q, r)
    ref = _reference(plant, q, r)
    np.testing.assert_allclose(sol.K[0], ref, rtol=1e-6)


def test_riccati_residual_and_poles_in_original_coordinates() -> None:
    plant = design_plant()
    sol = lqr_gain(plant, Q_MANUAL, R_MANUAL)
    qm, rm = np.diag(Q_MANUAL), np.array([[R_MANUAL]])
    assert riccati_residual(plant.A, plant.B2, qm, rm, sol.P) < BACKWARD_TOL
    assert np.all(np.linalg.eigvalsh(sol.P) > 0)
    np.testing.assert_allclose(sol.K, -plant.B2.T @ sol.P / R_MANUAL, rtol=1e-12)
    ev = np.sort_complex(np.linalg.eigvals(plant.A + plant.B2 @ sol.K))
    np.testing.assert_allclose(ev, np.sort_complex(sol.poles), rtol=1e-7)
    assert np.all(sol.poles.real < 0)


def test_residual_check_detects_a_wrong_small_gain() -> None:
    """A P whose x0 row is off by 1e-4 relative must fail the residual test."""
    plant = design_plant()
    sol = lqr_gain(plant, Q_MANUAL, R_MANUAL)
    bad = sol.P.copy()
    bad[1, :] *= 1 + 1e-4
    bad[:, 1] *= 1 + 1e-4
    res = riccati_residual(plant.A, plant.B2, np.diag(Q_MANUAL), np.array([[R_MANUAL]]), bad)
    assert res > 100 * BACKWARD_TOL


def test_other_vco_also_verified() -> None:
    plant = design_plant(vco=VCOParams(mv=2e-5, kv=1.0e6))
    sol = lqr_gain(plant, Q_MANUAL, R_MANUAL)
    np.testing.assert_allclose(sol.K[0], _reference(plant, Q_MANUAL, R_MANUAL), rtol=1e-6)

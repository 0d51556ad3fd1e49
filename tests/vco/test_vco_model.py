"""Design plant (2.8)-(2.12), measured output (2.31)-(2.37), T_xvx1 (2.5), (2.14)-(2.16)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from vco_cosim.vco import (
    ActuatorParams,
    VCOParams,
    design_plant,
    natural_frequencies,
    resonance_frequencies_hz,
    txvx1,
    txvx1_coefficients,
)

ACT = ActuatorParams()
VCO = VCOParams()
OTHER_VCO = VCOParams(mv=3e-5, kv=2.0e5, cv=0.4)


def _accelerations(x, x1, dx1, u, act, vco):
    """(2.1), (2.2) solved for the accelerations, written out from Newton's law."""
    xv, x0, dxv, dx0 = x
    ddx0 = (u - act.c0 * (dx0 - dxv) - act.k0 * (x0 - xv)) / act.m0
    f_vco = vco.cv * (dxv - dx1) + vco.kv * (xv - x1) + act.c0 * (dxv - dx0) + act.k0 * (xv - x0)
    ddxv = (-u - f_vco) / vco.mv
    return ddxv, ddx0


@pytest.mark.parametrize("vco", [VCO, OTHER_VCO])
def test_state_equation_matches_the_equations_of_motion(vco: VCOParams) -> None:
    p = design_plant(ACT, vco)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.normal(size=4) * [1e-6, 1e-5, 1e-3, 1e-2]
        x1, dx1, u = rng.normal(size=3) * [1e-6, 1e-3, 1.0]
        w = vco.kv * x1 + vco.cv * dx1  # (2.7)
        dx = p.A @ x + p.B1[:, 0] * w + p.B2[:, 0] * u
        ddxv, ddx0 = _accelerations(x, x1, dx1, u, ACT, vco)
        np.testing.assert_allclose(dx[:2], x[2:], rtol=1e-15)
        np.testing.assert_allclose(dx[2:], [ddxv, ddx0], rtol=1e-10)
        y = p.Cy[0] @ x + p.Dw * w + p.Du * u  # (2.24) with (2.31), (2.36), (2.37)
        assert y == pytest.approx(ddxv, rel=1e-9)


def test_feedthrough_terms() -> None:
    p = design_plant()
    assert p.Dw == pytest.approx(1e5)
    assert p.Du == pytest.approx(-1e5)
    np.testing.assert_allclose(p.B1[:, 0], [0, 0, 1e5, 0], rtol=1e-15)
    np.testing.assert_allclose(p.B2[:, 0], [0, 0, -1e5, 1 / 0.2031])


def test_theorem_2_1_controllable() -> None:
    """PBH test: rank [A - lambda I, B_va2] = 4 at every eigenvalue of A_va."""
    p = design_plant()
    for lam in np.linalg.eigvals(p.A):
        m = np.hstack([p.A - lam * np.eye(4), p.B2])
        s = sla.svdvals(m / np.abs(m).max(axis=1, keepdims=True))
        assert s[-1] > 1e-8 * s[0]


@pytest.mark.parametrize("vco", [VCO, OTHER_VCO])
def test_txvx1_matches_a_direct_solution_of_2_3_and_2_4(vco: VCOParams) -> None:
    f = np.array([5.0, 20.0, 146.0, 1000.0, 3.0e4])
    got = txvx1(f, ACT, vco)
    for fi, gi in zip(f, got, strict=True):
        s = 2j * np.pi * fi
        m = np.array(
            [
                [ACT.m0 * s**2 + ACT.c0 * s + ACT.k0, -(ACT.c0 * s + ACT.k0)],
                [-(ACT.c0 * s + ACT.k0), vco.mv * s**2 + (vco.cv + ACT.c0) * s + vco.kv + ACT.k0],
            ]
        )
        x0, xv = np.linalg.solve(m, [0.0, vco.cv * s + vco.kv])  # X1 = 1, U = 0
        assert gi == pytest.approx(xv, rel=1e-9)


def test_txvx1_denominator_is_2_13() -> None:
    num, den = txvx1_coefficients()
    m0, k0, c0, mv, kv, cv = ACT.m0, ACT.k0, ACT.c0, VCO.mv, VCO.kv, VCO.cv
    expected = [
        mv * m0,
        m0 * cv + m0 * c0 + mv * c0,
        m0 * kv + m0 * k0 + cv * c0 + mv * k0,
        cv * k0 + c0 * kv,
        kv * k0,
    ]
    np.testing.assert_allclose(den, expected, rtol=1e-12)


def test_txvx1_is_one_in_the_controlled_band() -> None:
    """(2.6): |T| ~ 1 with negligible phase over 50-1000 Hz (Fig. 2.4)."""
    t = txvx1(np.geomspace(50.0, 1000.0, 50))
    assert np.max(np.abs(np.abs(t) - 1)) < 0.01
    assert np.max(np.abs(np.angle(t, deg=True))) < 1.0


def test_natural_frequencies_solve_2_14() -> None:
    w1, w2 = natural_frequencies()
    k = np.array([[VCO.kv + ACT.k0, -ACT.k0], [-ACT.k0, ACT.k0]])
    m = np.diag([VCO.mv, ACT.m0])
    lam = sla.eigh(k, m, eigvals_only=True)
    np.testing.assert_allclose([w1**2, w2**2], lam, rtol=1e-9)
    assert w1 < w2


def test_resonances_of_txvx1_match_fig_2_4() -> None:
    f1, f2 = resonance_frequencies_hz()
    assert f1 == pytest.approx(20.6, rel=0.05)
    assert f2 == pytest.approx(4.03e4, rel=0.05)
    grid = np.geomspace(1.0, 1e5, 20001)
    mag = np.abs(txvx1(grid))
    # they are the two largest local maxima of |T|
    peaks = np.flatnonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] > mag[2:])) + 1
    top = np.sort(grid[peaks[np.argsort(mag[peaks])[-2:]]])
    np.testing.assert_allclose(top, [f1, f2], rtol=2e-3)
